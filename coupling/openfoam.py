"""DEM states and runs as OpenFOAM (v1912) Lagrangian clouds, and DEM states as solver input.

A cloud is ``<case>/<time>/lagrangian/<cloud>/`` with a Cartesian ``positions`` file and one file per
field, plus ``<time>/uniform/lagrangian/<cloud>/cloudProperties`` saying ``geometry positions;`` (without it
OpenFOAM reads the barycentric ``coordinates`` and sees an empty cloud, silently). Fields written:

    d [m], U [m/s], omega [rad/s], agglomerateId, active (0 = deposited, as OpenFOAM marks stuck parcels),
    typeId (material index), origId (particle index in the DEM run), origProcId (0)

Targets:
- an existing CFD case (``constant/polyMesh`` present): every point must lie inside its mesh, or
  :class:`~agglo.errors.InputError` names the first particle outside (OpenFOAM would stop on it);
- a view-only case: a one-hex-cell bounding-box mesh, minimal ``system/`` and an empty ``case.foam``,
  enough for ParaView and pyvista to show the cloud with no CFD mesh.

:func:`write_injection` writes the per-particle input of ``injectedParticleInjection`` (positions d U soi
tag origProcId origId), so a DEM state can seed a solver. Nothing is half-written: each cloud folder is
assembled beside its target and renamed into place; every check runs before the first file.
"""
from __future__ import annotations

import glob
import os
import re
import shutil
import tempfile
from contextlib import contextmanager

import numpy as np

from agglo.errors import InputError
from agglo.io import LOCK_NAME, SHARED_LOCK_NAME, folder_lock, umask, write_text

from .foamfile import (BANNER, CLASS, MESH_FILES, dict_text, field_text, positions_text, read_poly_mesh, time_name,
                       write_case_file)

FIELDS = {"d": "scalar", "U": "vector", "omega": "vector", "agglomerateId": "label", "active": "label",
          "typeId": "label", "origId": "label", "origProcId": "label", "soi": "scalar", "tag": "label"}


# ---------------------------------------------------------------------- DEM state -> cloud arrays
def frame_fields(fr):
    """Cloud fields of one frame of a run's time series (or any dict with x, v, r and optionally w, id,
    mat, agglomerate, deposited)."""
    n = len(fr["r"])
    z = np.zeros(n, np.int64)
    return np.asarray(fr["x"], float), {
        "d": 2.0 * np.asarray(fr["r"], float), "U": np.asarray(fr["v"], float),
        "omega": np.asarray(fr.get("w", np.zeros((n, 3))), float),
        "agglomerateId": np.asarray(fr.get("agglomerate", np.arange(n)), np.int64),
        "active": 1 - np.asarray(fr.get("deposited", z), np.int64),
        "typeId": np.asarray(fr.get("mat", z), np.int64),
        "origId": np.asarray(fr.get("id", np.arange(n)), np.int64), "origProcId": z}


def system_frame(sysm):
    """The current state of an :class:`agglo.engine.System` as a frame dict, in id order (as a run's frames)."""
    from agglo.analysis import analyse
    _, lab = analyse(sysm)
    a = sysm.live_by_id()
    return dict(time=sysm.time, id=sysm.ids[a], x=sysm.x[a], v=sysm.v[a], w=sysm.w[a], r=sysm.r[a], mat=sysm.mat[a],
                agglomerate=lab["agglomerate"][a], deposited=lab["deposited"][a])


def read_run(run_dir):
    """The frames of ``agglo run``'s ``timeseries.h5``, in time order."""
    from agglo.io import writer_of
    owner = writer_of(run_dir)
    if owner:
        raise InputError(f"{run_dir} is still being written by agglo (pid {owner}); export it when that run has "
                         "ended")
    path = os.path.join(run_dir, "timeseries.h5")
    if not os.path.isfile(path):
        raise InputError(f"{run_dir}: no timeseries.h5 (run the scene with [output] hdf5 = true)")
    from agglo.output import read_h5
    try:
        d = read_h5(path)
    except (OSError, KeyError, ValueError) as e:       # truncated, empty or not HDF5 (h5py raises OSError)
        raise InputError(f"{path}: not a readable agglo time series ({type(e).__name__}); rerun the scene to "
                         "write it again") from None
    frames = []
    for k in sorted(k for k in d if k.startswith("frame_")):
        fr = d[k]
        at = fr.pop("_attrs")
        missing = {"x", "v", "r"} - set(fr)
        if missing or not {"time", "step"} <= set(at):
            missing = sorted(missing) + sorted({"time", "step"} - set(at))
            raise InputError(f"{path}: {k} lacks the field(s) {missing}")
        frames.append(dict(fr, time=float(at["time"]), step=int(at["step"])))
    if not frames:
        raise InputError(f"{path}: no frames")
    return frames


# ---------------------------------------------------------------------- mesh checks
def mesh_cells(case, points):
    """Cell index of every point in the case's mesh (-1 outside), via pyvista's OpenFOAM reader."""
    import pyvista as pv
    try:
        fd, foam = tempfile.mkstemp(suffix=".foam", prefix=".agglo-", dir=case)
    except OSError as e:            # (pyvista's reader opens the case through a .foam file in it)
        raise InputError(f"--case {case}: cannot write into it ({e.strerror}); the export writes its cloud into "
                         "the case, which must be writable") from None
    os.close(fd)
    try:
        rd = pv.OpenFOAMReader(foam)
        rd.disable_all_patch_arrays()
        rd.enable_patch_array("internalMesh")
        mesh = rd.read()["internalMesh"]
    finally:
        os.remove(foam)
    if len(points) == 0:
        return np.zeros(0, np.int64)
    return np.asarray(mesh.find_containing_cell(np.asarray(points, float).reshape(-1, 3)), np.int64)


def check_case(case):
    if not os.path.isdir(case):
        raise InputError(f"--case {case}: no such folder")
    for f in MESH_FILES:
        if not os.path.isfile(os.path.join(case, "constant", "polyMesh", f)):
            raise InputError(f"--case {case}: no mesh (constant/polyMesh/{f} is missing); "
                             "use --view to write a view-only case")
    read_poly_mesh(case)            # a mesh that does not hold together is refused here, not misread


def check_inside(case, x, what="particle"):
    cells = mesh_cells(case, x)
    out = np.nonzero(cells < 0)[0]
    if len(out):
        i = out[0]
        raise InputError(f"{what} {i} at ({x[i, 0]:.6g}, {x[i, 1]:.6g}, {x[i, 2]:.6g}) m lies outside the mesh "
                         f"of {case} ({len(out)} of {len(x)} points outside)")
    return cells


# ---------------------------------------------------------------------- checks before anything is written
WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]{0,199}\Z")
VIEW_MARK = ".agglo-view-case"      # a view case's list of the files agglo wrote into it
STAGE = ".agglo-stage-"
STAGE_MARK = ".agglo-stage"           # inside a staging folder: it is agglo's own


def check_word(flag, name):
    """A cloud or injection name: one OpenFOAM word that is also a plain folder name."""
    if isinstance(name, str) and len(name) > 200 and WORD.match(name[:200]):
        raise InputError(f"{flag}: a name of {len(name)} characters; at most 200")
    if not isinstance(name, str) or not WORD.match(name):
        raise InputError(f"{flag} {name!r}: give one word (a letter or '_', then letters, digits, '_', '.' or '-'; "
                         "no spaces, quotes, ';{}()' or path separators), such as demCloud")
    return name


def check_frames(frames, where):
    """Every frame finite (x, v, r, w), r > 0, and one frame per OpenFOAM time folder."""
    seen = {}
    for k, fr in enumerate(frames):
        t = fr.get("time", 0.0)
        if not np.isfinite(t):
            raise InputError(f"{where}: frame {k} has time {t!r}; a time folder needs a finite time")
        for key in ("x", "v", "r", "w"):
            if key not in fr:
                continue
            a = np.asarray(fr[key], float)
            bad = ~np.isfinite(a.reshape(len(a), -1)).all(axis=1) if len(a) else np.zeros(0, bool)  # (no particle yet)
            if key == "r":
                bad |= ~(a > 0)
            if bad.any():
                i = int(np.nonzero(bad)[0][0])
                orig = int(np.asarray(fr["id"])[i]) if "id" in fr else i
                raise InputError(f"{where}: frame {k} (time {t:.9g} s): particle {i} (origId {orig}) has {key} = "
                                 f"{a[i].tolist()!r}, {'not > 0' if key == 'r' and np.isfinite(a[i]) else 'not finite'}"
                                 f" ({int(bad.sum())} such particles); nothing written")
        name = time_name(t)
        if name in seen:
            raise InputError(f"{where}: frames {seen[name]} and {k} both fall in time folder {name} (time {t!r} s); "
                             "OpenFOAM keeps one cloud per time, so one frame would be lost; nothing written")
        seen[name] = k


def written_by_agglo(path):
    """True if ``path`` is a file that coupling.foamfile wrote (it starts with our banner)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(len(BANNER)) == BANNER.encode()
    except OSError:
        return False


def particle_class(cloud_folder):
    """``passiveParticle`` / ``injectedParticle`` / ... from a cloud's positions header (None if unreadable)."""
    try:
        with open(os.path.join(cloud_folder, "positions"), errors="replace") as fh:
            m = re.search(r"class\s+Cloud<(\w+)>", fh.read(2000))
    except OSError:
        return None
    return m.group(1) if m else None


def check_replaceable(case, time, cloud, cls, flag):
    """The cloud folder (and its cloudProperties) at ``time`` may be replaced only if agglo wrote every file
    in it as a cloud of particle class ``cls``; anything else is the user's or the solver's."""
    folder = os.path.join(case, time, "lagrangian", cloud)
    files = [os.path.join(r, f) for r, _, fs in os.walk(folder) for f in fs]
    props = os.path.join(case, time, "uniform", "lagrangian", cloud, "cloudProperties")
    files += [props] if os.path.lexists(props) else []
    if os.path.lexists(folder) and not os.path.isdir(folder):
        files.append(folder)
    for f in files:
        if not written_by_agglo(f):
            raise InputError(f"{flag} {cloud}: {os.path.relpath(f, case)} in {case} was not written by agglo; "
                             "refusing to replace it (choose another name); nothing written")
    if files and particle_class(folder) not in (None, cls):
        raise InputError(f"{flag} {cloud}: {case}/{time}/lagrangian/{cloud} is a cloud of "
                         f"{particle_class(folder)}, not {cls}; choose another name; nothing written")


def check_injection(case, injection, cloud, time="0"):
    """The injection input cloud may be neither the exported cloud nor any other cloud of the case (the
    solver's own, or a run's), except an injection input agglo wrote there before."""
    check_word("--injection", injection)
    if injection == cloud:
        raise InputError(f"--injection {injection}: the injection input needs its own name, not the cloud's "
                         f"({cloud}); e.g. {cloud}Input")
    if not os.path.isdir(case):
        return
    if os.path.isfile(os.path.join(case, "constant", f"{injection}Properties")):
        raise InputError(f"--injection {injection}: {case}/constant/{injection}Properties makes it the solver's "
                         f"cloud; the injection input needs another name, e.g. {injection}Input")
    for p in glob.glob(os.path.join(glob.escape(case), "*", "lagrangian", injection)):
        if particle_class(p) != "injectedParticle" or os.path.basename(os.path.dirname(os.path.dirname(p))) != time:
            raise InputError(f"--injection {injection}: {os.path.relpath(p, case)} is another cloud of that name in "
                             f"{case}; choose another name; nothing written")
    check_replaceable(case, time, injection, "injectedParticle", "--injection")


# ---------------------------------------------------------------------- writers
def _cloud_files(tmpdir, time, cloud, x, fields, particle_class):
    loc = f"{time}/lagrangian/{cloud}"
    write_case_file(os.path.join(tmpdir, "positions"), f"Cloud<{particle_class}>", loc, "positions",
                    positions_text(x))
    for name, values in fields.items():
        kind = FIELDS.get(name) or ("vector" if np.ndim(values) == 2 else "scalar")
        if len(values) != len(x):
            raise InputError(f"field {name} has {len(values)} values for {len(x)} particles")
        write_case_file(os.path.join(tmpdir, name), CLASS[kind], loc, name, field_text(values, kind))


def _cloud_properties(case, time, cloud, n):
    write_case_file(os.path.join(case, time, "uniform", "lagrangian", cloud, "cloudProperties"), "dictionary",
                    f"{time}/uniform/lagrangian/{cloud}", "cloudProperties",
                    dict_text({"geometry": "positions", "processor0": {"particleCount": int(n)}}))


@contextmanager
def _staged_folder(target):
    """Yield a temporary folder beside ``target``; on success it replaces ``target`` (a cloud folder agglo
    wrote, checked by :func:`check_replaceable`), else it is deleted."""
    parent = os.path.dirname(os.path.abspath(target))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="." + os.path.basename(os.path.abspath(target)) + ".", dir=parent)
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~umask())
        old = None
        if os.path.isdir(target):
            old = tempfile.mkdtemp(prefix=STAGE, dir=parent)
            os.replace(target, os.path.join(old, "cloud"))
        os.replace(tmp, target)
        if old:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def place_cloud(case, time, cloud, x, fields, particle_class="passiveParticle"):
    """Assemble the cloud folder ``case/time/lagrangian/cloud`` beside its target, then swap it in (no
    half-written cloud), and write its cloudProperties. Refuses (:func:`check_replaceable`) to replace a
    cloud agglo did not write."""
    check_replaceable(case, time, cloud, particle_class, "cloud")
    with _staged_folder(os.path.join(case, time, "lagrangian", cloud)) as tmp:
        _cloud_files(tmp, time, cloud, x, fields, particle_class)
    _cloud_properties(case, time, cloud, len(x))


def write_cloud(case, cloud, frames, check_mesh=True):
    """Write frames (dicts as :func:`frame_fields` takes) into an existing case, one time folder each.
    Every check (names, finite values, distinct times, points in the mesh, the targets are agglo's own)
    runs before the first file; the case is locked while written."""
    check_word("--cloud", cloud)
    check_case(case)
    check_frames(frames, case)
    staged = []
    for fr in frames:
        x, f = frame_fields(fr)
        if check_mesh:
            check_inside(case, x)
        staged.append((time_name(fr["time"]), x, f))
    for t, _, _ in staged:
        check_replaceable(case, t, cloud, "passiveParticle", "--cloud")
    with folder_lock(case, shared=True):
        for t, x, f in staged:
            place_cloud(case, t, cloud, x, f)
    return [t for t, _, _ in staged]


def box_mesh_files(case, lo, hi):
    """A one-hex-cell polyMesh spanning [lo, hi] with one wall patch."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pts = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                    [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    faces = ["4(0 4 7 3)", "4(1 2 6 5)", "4(0 1 5 4)", "4(3 7 6 2)", "4(0 3 2 1)", "4(4 5 6 7)"]
    pm = os.path.join(case, "constant", "polyMesh")
    loc = "constant/polyMesh"
    write_case_file(os.path.join(pm, "points"), "vectorField", loc, "points", field_text(pts, "vector"))
    write_case_file(os.path.join(pm, "faces"), "faceList", loc, "faces",
                    "6\n(\n" + "\n".join(faces) + "\n)\n")
    write_case_file(os.path.join(pm, "owner"), "labelList", loc, "owner", field_text(np.zeros(6), "label"))
    write_case_file(os.path.join(pm, "neighbour"), "labelList", loc, "neighbour", "0\n(\n)\n")
    write_case_file(os.path.join(pm, "boundary"), "polyBoundaryMesh", loc, "boundary",
                    "1\n(\n" + dict_text({"walls": {"type": "wall", "nFaces": 6, "startFace": 0}}, 4) + ")\n")
    write_system(case, dict(application="none", startFrom="latestTime", startTime=0, stopAt="endTime",
                            endTime=0, deltaT=1, writeControl="timeStep", writeInterval=1))
    open(os.path.join(case, "case.foam"), "w").close()


def write_system(case, control, libs=None):
    """Minimal system/ files (controlDict from ``control``, empty fvSchemes and fvSolution)."""
    ctl = dict(control, writeFormat="ascii", writePrecision=12, timeFormat="general", timePrecision=9)
    if libs:
        ctl["libs"] = ["\"%s\"" % lib for lib in libs]
    write_case_file(os.path.join(case, "system", "controlDict"), "dictionary", "system", "controlDict",
                    dict_text(ctl))
    write_case_file(os.path.join(case, "system", "fvSchemes"), "dictionary", "system", "fvSchemes",
                    "".join(f"{k} {{ default none; }}\n" for k in ("ddtSchemes", "gradSchemes", "divSchemes",
                                                                  "laplacianSchemes", "snGradSchemes"))
                    + "interpolationSchemes { default linear; }\n")
    write_case_file(os.path.join(case, "system", "fvSolution"), "dictionary", "system", "fvSolution",
                    "solvers {}\n")


def check_view_target(case):
    """A view case goes into a new or empty folder, or one holding only what this command wrote there
    before (listed in its ``.agglo-view-case``); anything else is refused. Returns the listed files."""
    if not os.path.lexists(case):
        return []
    if not os.path.isdir(case):
        raise InputError(f"--case {case} is not a folder")
    entries = {e for e in os.listdir(case) if e not in (LOCK_NAME, SHARED_LOCK_NAME) and not _is_stage(case, e)}
    if not entries:
        return []
    mark = os.path.join(case, VIEW_MARK)
    if VIEW_MARK not in entries:
        raise InputError(f"--case {case} is not empty and is not a view case agglo wrote; --view writes into a "
                         "new or empty folder (nothing written)")
    with open(mark) as fh:
        listed = [ln.rstrip("\n") for ln in fh if ln.strip()]
    ours = set(listed) | {VIEW_MARK, LOCK_NAME, SHARED_LOCK_NAME}
    for root, dirs, files in os.walk(case):
        dirs[:] = [d for d in dirs if not (root == case and _is_stage(case, d))]
        for f in dirs + files:        # agglo writes no links: one here (a folder linked to a user's) is not ours
            if os.path.islink(os.path.join(root, f)):
                raise InputError(f"--case {case}: {os.path.relpath(os.path.join(root, f), case)} is a link, which "
                                 "agglo export did not write; a view case is rewritten only while it holds nothing "
                                 "else (nothing written)")
        for f in files:
            rel = os.path.relpath(os.path.join(root, f), case)
            if rel not in ours:
                raise InputError(f"--case {case}: {rel} was not written by agglo export; a view case is rewritten "
                                 "only while it holds nothing else (nothing written)")
    return listed


def _is_stage(case, name):
    """A staging folder a killed export left (it holds agglo's STAGE_MARK)."""
    return name.startswith(STAGE) and os.path.isfile(os.path.join(case, name, STAGE_MARK))


def write_view_case(case, cloud, frames, margin=0.05, injection=None):
    """A view-only case holding the frames as a cloud, its mesh the padded bounding box of all points (and,
    with ``injection``, the last frame as injection input). Built in a staging folder inside the locked
    case, then moved into place; files of a previous view export are replaced, nothing else is touched."""
    check_word("--cloud", cloud)
    check_frames(frames, "--view")
    if injection is not None:
        check_injection(case, injection, cloud)
    xs = np.concatenate([np.asarray(fr["x"], float).reshape(-1, 3) for fr in frames])
    if len(xs) == 0:
        raise InputError("no particles to export")
    check_view_target(case)
    lo, hi = xs.min(0), xs.max(0)
    pad = np.maximum((hi - lo) * margin, 1e-3 * max(float((hi - lo).max()), 1e-9))
    with folder_lock(case, shared=True):
        for e in os.listdir(case):                  # a staging folder left by a killed export
            if _is_stage(case, e):
                shutil.rmtree(os.path.join(case, e), ignore_errors=True)
        old = check_view_target(case)
        stage = tempfile.mkdtemp(prefix=STAGE, dir=case)
        open(os.path.join(stage, STAGE_MARK), "w").close()
        try:
            box_mesh_files(stage, lo - pad, hi + pad)
            for fr in frames:
                x, f = frame_fields(fr)
                place_cloud(stage, time_name(fr["time"]), cloud, x, f)
            if injection is not None:
                last = frames[-1]
                write_injection(stage, injection, last["x"], 2 * np.asarray(last["r"]), last["v"],
                                check_mesh=False)
            os.remove(os.path.join(stage, STAGE_MARK))
            new = sorted(os.path.relpath(os.path.join(r, f), stage) for r, _, fs in os.walk(stage) for f in fs)
            mark = os.path.join(case, VIEW_MARK)
            write_text(mark, "".join(f"{p}\n" for p in sorted(set(old) | set(new))))   # a kill from here on
            for rel in old:                                                   # leaves only listed files
                if os.path.lexists(os.path.join(case, rel)):
                    os.remove(os.path.join(case, rel))
            for rel in sorted({os.path.dirname(r) for r in old}, key=len, reverse=True):
                while rel:
                    try:
                        os.rmdir(os.path.join(case, rel))
                    except OSError:
                        break
                    rel = os.path.dirname(rel)
            for e in os.listdir(stage):
                os.replace(os.path.join(stage, e), os.path.join(case, e))
            write_text(mark, "".join(f"{p}\n" for p in new))
        finally:
            shutil.rmtree(stage, ignore_errors=True)
    return [time_name(fr["time"]) for fr in frames]


def write_injection(case, cloud, x, d, U, soi=None, time=0.0, check_mesh=True):
    """The ``injectedParticleInjection`` input: a cloud ``cloud`` at ``time`` with positions d U soi tag
    origProcId origId. Returns the injection-model dictionary text to paste into the solver's
    ``<cloud>Properties`` (``subModels/injectionModels``)."""
    x = np.asarray(x, float).reshape(-1, 3)
    n = len(x)
    d = np.asarray(d, float).reshape(n)
    U = np.asarray(U, float).reshape(n, 3)
    soi = np.zeros(n) if soi is None else np.asarray(soi, float).reshape(n)
    check_word("--injection", cloud)
    for name, a in (("x", x), ("d", d), ("U", U), ("soi", soi)):
        bad = ~np.isfinite(a.reshape(n, a.size // n if n else 1)).all(axis=1) | ((a <= 0) if name == "d" else False)
        if bad.any():
            i = int(np.nonzero(bad)[0][0])
            raise InputError(f"injection input: particle {i} has {name} = {a[i].tolist()!r}; "
                             f"{'d must be > 0 m' if name == 'd' else 'values must be finite'}; nothing written")
    t = time_name(time)
    if check_mesh:
        check_case(case)
        check_inside(case, x)
    ids = np.arange(n)
    place_cloud(case, t, cloud, x, {"d": d, "U": U, "soi": soi, "tag": ids, "origProcId": 0 * ids,
                                    "origId": ids}, particle_class="injectedParticle")
    return injection_dict(cloud)


def injection_dict(cloud, name="aggloInjection"):
    return dict_text({name: {"type": "injectedParticleInjection", "SOI": 0, "massTotal": 0,
                             "parcelBasisType": "fixed", "nParticle": 1, "cloud": cloud,
                             "positionOffset": [0, 0, 0]}})


def export_run(run_dir, case, cloud, view=False, injection=None):
    """``agglo export openfoam``: every frame of a run as a time folder of ``cloud`` (in an existing case,
    or a view-only one); with ``injection``, also the last frame as injectedParticleInjection input (a
    cloud of that name at time 0). Every check runs before the first file is written; nothing the command
    did not write is replaced. Returns a one-paragraph report."""
    check_word("--cloud", cloud)
    if injection is not None:
        check_injection(case, injection, cloud)
    frames = read_run(run_dir)
    from .foam_parallel import is_decomposed, plan_injection_decomposed, write_injection_decomposed
    decomposed = not view and os.path.isdir(case) and is_decomposed(case)
    if view:
        times = write_view_case(case, cloud, frames, injection=injection)
    else:
        last = frames[-1]
        check_frames(frames, run_dir)
        if injection is not None:        # everything checked before the first file
            check_case(case)
            check_inside(case, np.asarray(last["x"], float))
            if decomposed:
                plan_injection_decomposed(case, injection, last["x"])
        times = write_cloud(case, cloud, frames)
    msg = [f"wrote cloud '{cloud}' ({len(frames[-1]['r'])} particles in the last of {len(times)} time folders "
           f"{times[0]} .. {times[-1]}) into {'view-only case ' if view else ''}{case}"
           + (" (the whole case: open it in ParaView as the reconstructed case)" if decomposed else "")]
    if injection:
        if not view:
            last = frames[-1]
            with folder_lock(case, shared=True):      # (the mesh was checked above)
                write_injection(case, injection, last["x"], 2 * np.asarray(last["r"]), last["v"], check_mesh=False)
                if decomposed:           # decomposePar carries no injection fields: each processor's share
                    per = write_injection_decomposed(case, injection, last["x"], 2 * np.asarray(last["r"]),
                                                     last["v"])
                    msg.append(f"decomposed case: wrote each processor's share of '{injection}' into "
                               f"processor0 .. processor{len(per) - 1} ({', '.join(map(str, per.tolist()))} "
                               "particles); run mpirun -np N SOLVER -parallel (if you decompose again, re-run "
                               "this export: decomposePar drops the injection fields)")
        msg.append(f"wrote injectedParticleInjection input '{injection}' at time 0; add to "
                   f"subModels/injectionModels:\n{injection_dict(injection)}")
    if view:
        msg.append(f"open {os.path.join(case, 'case.foam')} in ParaView")
    return "\n".join(msg)
