"""Output files, all written atomically (temporary file + rename).

- VTK XML UnstructuredGrid (.vtu) per frame, one vertex per particle (point data: radius, velocity,
  spin, agglomerate_id, coordination, deposited) and optionally the contact network as lines, plus a
  ParaView .pvd collection of the frames -- readable by ParaView and pyvista.
- HDF5 time series (h5py) and checkpoints.
- PNG plots (matplotlib): the deposit and the distributions.
"""
import os

import numpy as np

from .io import atomic_path, write_text


def _arr(name, a, ncomp=1):
    a = np.asarray(a)
    typ = "Int64" if a.dtype.kind in "iub" else "Float64"
    body = " ".join(map(str, a.astype(np.int64 if typ == "Int64" else np.float64).ravel().tolist()))
    return (f'<DataArray type="{typ}" Name="{name}" NumberOfComponents="{ncomp}" format="ascii">'
            f"{body}</DataArray>")


def write_vtu(path, x, fields, lines=None):
    n = len(x)
    lines = np.zeros((0, 2), np.int64) if lines is None else np.asarray(lines, np.int64)
    conn = np.concatenate([np.arange(n), lines.ravel()])
    offs = np.concatenate([np.arange(1, n + 1), n + 2 * np.arange(1, len(lines) + 1)])
    types = np.concatenate([np.ones(n, np.int64), np.full(len(lines), 3, np.int64)])
    pd = "".join(_arr(k, v, 1 if np.ndim(v) == 1 else np.shape(v)[1]) for k, v in fields.items())
    xml = (f'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">'
           f'<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="{n + len(lines)}">'
           f"<Points>{_arr('Points', x, 3)}</Points><PointData>{pd}</PointData>"
           f"<Cells>{_arr('connectivity', conn)}{_arr('offsets', offs)}{_arr('types', types)}</Cells>"
           f"</Piece></UnstructuredGrid></VTKFile>\n")
    write_text(path, xml)


def write_pvd(path, frames):
    items = "".join(f'<DataSet timestep="{t:.9g}" part="0" file="{f}"/>' for t, f in frames)
    write_text(path, f'<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1"><Collection>{items}'
                     f"</Collection></VTKFile>\n")


def write_h5(path, groups):
    """groups: {name: {dataset: array}} (plus attrs under the key '_attrs').

    The HDF5 image is built in memory and written with one plain write: a full disk or any other write
    error is then a single OSError from Python (not an HDF5 error stack from inside the library), and the
    temporary file is removed."""
    import io

    import h5py
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        for g, data in groups.items():
            grp = f.require_group(g)
            for k, v in data.items():
                if k == "_attrs":
                    for a, b in v.items():
                        grp.attrs[a] = b
                else:
                    grp.create_dataset(k, data=np.asarray(v))
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(buf.getbuffer())
            fh.flush()
            os.fsync(fh.fileno())


def read_h5(path):
    """{group: {dataset: array, "_attrs": {attribute: value}}} of an HDF5 file agglo wrote (a run's
    timeseries.h5, a checkpoint). A path that is not such a readable file (missing, a folder, truncated,
    damaged, not HDF5, not groups of datasets) raises InputError naming it, not h5py's exception."""
    import h5py
    from .errors import InputError
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise InputError(f"read_h5: path {path!r} is not a file path")
    if not os.path.isfile(path):
        raise InputError(f"{os.fspath(path)!r}: no such file" + (" (a folder)" if os.path.isdir(path) else ""))
    out = {}
    try:
        with h5py.File(path, "r") as f:
            for g in f:
                out[g] = {k: f[g][k][()] for k in f[g]}
                out[g]["_attrs"] = dict(f[g].attrs)
    except (OSError, KeyError, ValueError, TypeError, AttributeError, RuntimeError) as e:   # h5py's "damaged"
        raise InputError(f"{os.fspath(path)}: not a readable HDF5 file of agglo's ({type(e).__name__}: "
                         f"{' '.join(str(e).split())[:80]})") from None
    return out


def cluster_stats(size_distribution):
    """(clusters, agglomerates, mean agglomerate size, largest) from {size: count}: clusters are all
    connected components (single particles included), agglomerates those of 2 or more particles."""
    sizes = {int(k): int(v) for k, v in size_distribution.items()}
    n_agg = sum(v for k, v in sizes.items() if k >= 2)
    mean = sum(k * v for k, v in sizes.items() if k >= 2) / n_agg if n_agg else None
    return sum(sizes.values()), n_agg, mean, max(sizes, default=0)


def outcome_phrase(summary):
    """What a run made, as its console summary says it: the deposit and capture efficiency when the scene has a
    collector, else (coagulation: capture_efficiency None) the clusters and agglomerates that grew."""
    s = summary
    if s["capture_efficiency"] is not None:
        return f"deposited {s['deposited']} (capture efficiency {round(s['capture_efficiency'], 4)})"
    clusters, n_agg, mean, largest = cluster_stats(s["agglomerate_size_distribution"])
    grown = f"{n_agg} agglomerates of >= 2 (mean size {mean:.2f}, largest {largest})" if n_agg else "none of >= 2"
    return f"{s['particles_alive']} particles in {clusters} clusters: {grown}"


def caption(stats, collector):
    """Title of the particle panel: the capture when the scene has a collector (a wall), else what a
    coagulation scene makes: how many agglomerates, their mean and largest size."""
    if collector:
        return f"deposit: {stats['deposited']} of {stats['particles_injected']} captured (x-y projection, true size)"
    clusters, n_agg, mean, largest = cluster_stats(stats["agglomerate_size_distribution"])
    n = stats["particles_alive"]
    grown = (f"{n_agg} agglomerate(s) of >= 2 particles: mean size {mean:.2f}, largest {largest}" if n_agg
             else "no agglomerate of >= 2 particles")
    return f"{n} particles in {clusters} clusters (x-y projection, true size)\n{grown}"


def particle_groups(alive, labels, collector, palette):
    """[(mask, face colours, legend label)] of the particles, drawn in this order (coloured ones on top).
    With a collector: free grey, deposited coloured by agglomerate. Without one (coagulation): single
    particles grey, members of an agglomerate of >= 2 coloured by agglomerate (its rank among them, so the
    first len(palette) agglomerates have distinct colours)."""
    ids = labels["agglomerate"]
    if collector:
        member = labels["deposited"] & alive
        label = "deposited (colour: agglomerate)"
        rank = ids
    else:
        sizes = np.bincount(ids[alive], minlength=1)
        member = alive & (sizes[np.maximum(ids, 0)] >= 2)
        label = "in an agglomerate (colour: agglomerate)"
        rank = np.cumsum(sizes >= 2)[np.maximum(ids, 0)] - 1
    other = alive & ~member
    return [(other, "0.85", "free particle" if collector else "single particle"),
            (member, palette[rank[member] % len(palette)], label)]


def plots(path, sysm, stats, labels):
    """deposit.png: (1) the particles projected on the x-y plane at their true size (discs of their radius in
    data units), walls drawn (a cylinder along z as its disc, a plane whose normal lies in the x-y plane as its
    line); with a wall to deposit on, free particles grey and deposited ones coloured by agglomerate, titled
    with the capture; without walls (coagulation), single particles grey and agglomerates coloured, titled
    with the agglomerate count and sizes (:func:`caption`); the legend lists only what is drawn.
    (2) agglomerate-size and (3) coordination-number distributions, on a linear count axis unless the counts
    span more than a factor 100."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .walls import CYLINDER, PLANE
    collector = len(sysm.wgeom) > 0
    um = 1e6
    fig, ax = plt.subplots(1, 3, figsize=(15, 5.0), gridspec_kw=dict(width_ratios=[1.6, 1, 1]))
    tab = plt.get_cmap("tab10").colors
    palette = np.array([c for k, c in enumerate(tab) if k != 7])        # no grey: grey means free / single
    handles = []
    lo, hi = sysm.lo * um, sysm.hi * um
    for wg in sysm.wgeom:
        if wg[0] == CYLINDER and abs(wg[6]) > 0.99:
            ax[0].add_patch(plt.Circle((wg[1] * um, wg[2] * um), wg[7] * um, color="0.3", lw=0))
            if not any(h.get_label() == "fibre (cylinder wall)" for h in handles):
                handles.append(Patch(color="0.3", label="fibre (cylinder wall)"))
        elif wg[0] == PLANE and abs(wg[6]) < 1e-12:
            n, p = wg[4:6], wg[1:3] * um                 # the plane's trace: p + s (-n_y, n_x)
            t = np.array([-n[1], n[0]])
            span = np.linalg.norm(hi - lo)
            q = np.array([p - span * t, p + span * t])
            ax[0].plot(q[:, 0], q[:, 1], color="k", lw=2.5)
            if not any(h.get_label() == "plane wall" for h in handles):
                handles.append(Line2D([], [], color="k", lw=2.5, label="plane wall"))
    for mask, colours, label in particle_groups(sysm.alive, labels, collector, palette):
        if not mask.any():
            continue
        d = 2 * sysm.r[mask] * um
        ax[0].add_collection(EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=sysm.x[mask, :2] * um,
                                               offset_transform=ax[0].transData, facecolors=colours,
                                               edgecolors="k", linewidths=0.2))
        handles.append(Patch(facecolor=colours if isinstance(colours, str) else palette[0], edgecolor="k",
                             label=label))
    ax[0].set_xlim(lo[0], hi[0])
    ax[0].set_ylim(lo[1], hi[1])
    ax[0].set_aspect("equal")
    ax[0].set_xlabel("x (um)")
    ax[0].set_ylabel("y (um)")
    ax[0].set_title(caption(stats, collector), fontsize=9)
    if handles:
        ax[0].legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2,
                     frameon=False)                 # below the axes: it hides no particle
    for axis, dist, xlabel, ylabel in ((ax[1], stats["agglomerate_size_distribution"], "agglomerate size (particles)",
                                        "agglomerates"),
                                       (ax[2], stats["coordination_number_distribution"], "coordination number",
                                        "particles")):
        k, v = list(dist), list(dist.values())
        axis.bar(k, v, width=max(0.8, 0.015 * max(k, default=1)))
        axis.set_xlabel(xlabel)
        axis.set_ylabel(ylabel)
        if v and max(v) > 100 * min(v):
            axis.set_yscale("log")
        else:
            axis.yaxis.get_major_locator().set_params(integer=True)
        axis.xaxis.get_major_locator().set_params(integer=True)
    fd = stats.get("fractal_dimension") or {}
    ax[1].set_title(f"fractal dimension {fd['value']:.2f} (95 % CI {fd['ci95'][0]:.2f} .. {fd['ci95'][1]:.2f})"
                    if fd.get("value") is not None else "fractal dimension " + (fd.get("reason") or "not determined")
                    .replace(": ", "\n", 1), fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
