"""Deposit and agglomerate statistics from a many-body state.

- agglomerates: connected components of the bonded-contact graph (union-find); a component that holds a
  particle bonded to a wall is a deposit, and all its particles are flagged deposited;
- coordination number: bonded particle-particle contacts of each particle (wall contacts apart);
- capture efficiency: deposited / injected (or / all particles when the scene has no source);
- deposit height: the largest distance of a deposited particle's surface from the wall it grows on
  (plane: along the normal; cylinder: radially, minus the cylinder radius);
- porosity: 1 - (volume of the deposited spheres) / (volume of the convex hull of their centres, grown by
  the mean radius) -- defined for 4 or more deposited particles (scipy ConvexHull);
- fractal dimension (:func:`fractal_dimension`): the ensemble mass-radius relation N = k_f (R_g/r)^D_f
  (Sorensen, Aerosol Sci. Technol. 35 (2001) 648, Eq. 3), D_f the least-squares slope of log N against
  log(R_g/r_mean) over the agglomerates of FRACTAL_MIN_SIZE or more particles, with R_g the radius of
  gyration of the centres (unwrapped across periodic faces along the bonds), and its 95 % confidence
  interval from the slope's standard error (Student t, n - 2 degrees of freedom). Reported only from at
  least FRACTAL_MIN_AGGLOMERATES agglomerates whose sizes span a factor FRACTAL_MIN_SPAN, and only when
  the value lies in [1, 3] (a 3-D agglomerate cannot exceed 3); else ``value`` is null and ``reason``
  says why.
"""
import numpy as np

from .contact import layout as L
from .walls import wall_gaps

FRACTAL_MIN_SIZE = 3            # particles in an agglomerate that enters the fit
FRACTAL_MIN_AGGLOMERATES = 10
FRACTAL_MIN_SPAN = 10.0         # largest / smallest agglomerate size in the fit


def components(N, alive, pairs, bonded):
    """Agglomerate id of each live particle (-1 for dead), numbered in order of first particle."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    e = pairs[bonded]
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(N, N)) if len(e) else coo_matrix((N, N))
    _, lab = connected_components(g, directed=False)
    ids = np.full(N, -1)
    live = np.nonzero(alive)[0]
    _, first, inv = np.unique(lab[live], return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    ids[live] = order[inv]
    return ids


def deposited_mask(sysm):
    """Live particles belonging to an agglomerate that is bonded to a wall."""
    N, alive = sysm.N, sysm.alive
    if not sysm.wh.shape[1]:
        return np.zeros(N, bool)
    bonded = sysm.ph[:, L.H_BOND] > 0 if len(sysm.pairs) else np.zeros(0, bool)
    ids = components(N, alive, sysm.pairs, bonded)
    on_wall = (sysm.wh[..., L.H_BOND].sum(1) > 0) & alive
    return alive & np.isin(ids, ids[on_wall])


def analyse(sysm, injected=None):
    N, alive = sysm.N, sysm.alive
    bonded = sysm.ph[:, L.H_BOND] > 0 if len(sysm.pairs) else np.zeros(0, bool)
    ids = components(N, alive, sysm.pairs, bonded)
    coord = np.zeros(N, int)
    for (i, j) in sysm.pairs[bonded]:
        coord[i] += 1
        coord[j] += 1
    on_wall = sysm.wh[..., L.H_BOND].sum(1) > 0 if sysm.wh.shape[1] else np.zeros(N, bool)
    deposited = alive & np.isin(ids, ids[on_wall & alive])
    sizes = np.bincount(ids[alive]) if alive.any() else np.zeros(0, int)
    mass = 1 / sysm.invm
    n_inj = int(injected if injected is not None else sysm.count)
    out = dict(particles_alive=int(alive.sum()), particles_injected=n_inj,
               deposited=int(deposited.sum()),
               capture_efficiency=float(deposited.sum() / n_inj) if n_inj and len(sysm.wgeom) else None,
               deposit_mass_kg=float(mass[deposited].sum()), contacts=int(bonded.sum()),
               wall_contacts=int(sysm.wh[..., L.H_BOND].sum()) if sysm.wh.shape[1] else 0)
    out["deposit_height_m"] = _height(sysm, deposited)
    out["porosity"] = _porosity(sysm, deposited)
    hs = np.bincount(sizes) if sizes.size else np.zeros(1, int)
    out["agglomerate_size_distribution"] = {int(k): int(v) for k, v in enumerate(hs) if v}
    hc = np.bincount(coord[alive]) if alive.any() else np.zeros(1, int)
    out["coordination_number_distribution"] = {int(k): int(v) for k, v in enumerate(hc) if v}
    out["mean_coordination"] = float(coord[alive].mean()) if alive.any() else 0.0
    out["fractal_dimension"] = _fractal(sysm, ids, sizes)
    return out, dict(agglomerate=ids, coordination=coord, deposited=deposited)


def _height(sysm, dep):
    if not dep.any() or not len(sysm.wgeom):
        return None
    best = 0.0
    x, r = sysm.x[dep], sysm.r[dep]
    for wg in sysm.wgeom:
        h = wall_gaps(wg, x, -r)                    # the far side of each sphere from the wall
        near = h < 50 * r.max()
        if near.any():
            best = max(best, float(h[near].max()))
    return best


def _porosity(sysm, dep):
    if dep.sum() < 4:
        return None
    from scipy.spatial import ConvexHull, QhullError
    x, r = sysm.x[dep], sysm.r[dep]
    try:
        hull = ConvexHull(x)
    except (QhullError, ValueError):
        return None
    rm = r.mean()
    vol = hull.volume + hull.area * rm + _hull_mean_curvature(hull, x) * rm ** 2 + 4 / 3 * np.pi * rm ** 3
    return float(1 - (4 / 3 * np.pi * r ** 3).sum() / vol)


def _hull_mean_curvature(hull, x):
    """Integrated mean curvature M = 1/2 sum_edges L_e theta_e of a convex polytope (theta_e the exterior
    dihedral angle, the angle between the outward normals of the two facets meeting at edge e; zero inside
    a face split into coplanar triangles). With it Steiner's formula gives the volume of the polytope grown
    by rho exactly: V + S rho + M rho^2 + (4/3) pi rho^3 (Steiner's formula for convex polytopes; Schneider, Convex Bodies, ch. 4)."""
    n = hull.equations[:, :3]
    M = 0.0
    for f, tri in enumerate(hull.simplices):
        for j, g in enumerate(hull.neighbors[f]):
            if g > f:                                   # each edge once, from its lower-numbered facet
                a, b = np.delete(tri, j)                # the edge is the facet's side opposite vertex j
                cos = min(1.0, max(-1.0, float(n[f] @ n[g])))
                M += 0.5 * float(np.linalg.norm(x[a] - x[b])) * np.arccos(cos)
    return M


def _fractal(sysm, ids, sizes):
    big = [a for a, n in enumerate(sizes) if n >= FRACTAL_MIN_SIZE]
    if not big:
        return fractal_dimension([], [])
    x = unwrapped(sysm, ids, big)
    Ns, Rg = [], []
    for a in big:
        m = ids == a
        xa = x[m]
        Rg.append(np.sqrt(((xa - xa.mean(0)) ** 2).sum(1).mean()) / sysm.r[m].mean())
        Ns.append(int(m.sum()))
    return fractal_dimension(Ns, Rg)


def fractal_dimension(N, rg):
    """D_f from agglomerate sizes N and radii of gyration rg (in units of the primary radius), with its 95 %
    confidence interval, or value None and the reason (too few agglomerates, too narrow a size range, or a
    fitted value outside [1, 3])."""
    from scipy import stats
    N, rg = np.asarray(N, float), np.asarray(rg, float)
    out = dict(value=None, ci95=None, agglomerates=int(len(N)),
               size_range=[int(N.min()), int(N.max())] if len(N) else None, reason=None,
               method=f"ensemble fit of log N against log(R_g/r) over agglomerates of >= {FRACTAL_MIN_SIZE} "
                      f"particles; needs >= {FRACTAL_MIN_AGGLOMERATES} agglomerates spanning a factor "
                      f"{FRACTAL_MIN_SPAN:g} in size")
    if len(N) < FRACTAL_MIN_AGGLOMERATES:
        out["reason"] = (f"not determined: {len(N)} agglomerate(s) of >= {FRACTAL_MIN_SIZE} particles, "
                         f"the fit needs >= {FRACTAL_MIN_AGGLOMERATES}")
        return out
    if N.max() < FRACTAL_MIN_SPAN * N.min():
        out["reason"] = (f"not determined: sizes {N.min():g} .. {N.max():g} span less than the factor "
                         f"{FRACTAL_MIN_SPAN:g} the fit needs")
        return out
    fit = stats.linregress(np.log(rg), np.log(N))
    half = float(stats.t.ppf(0.975, len(N) - 2) * fit.stderr)
    d, ci = float(fit.slope), [float(fit.slope - half), float(fit.slope + half)]
    if not 1.0 <= d <= 3.0:
        out["reason"] = (f"not determined: the fit gives {d:.2f} (95 % CI {ci[0]:.2f} .. {ci[1]:.2f}), outside "
                         "[1, 3], the range of a 3-D agglomerate")
        return out
    out.update(value=d, ci95=ci)
    return out


def unwrapped(sysm, ids, which):
    """Positions with each agglomerate in ``which`` made whole across periodic faces: walked along its bonds
    from its first particle, each step by the minimum image."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order
    x = sysm.x.copy()
    if not np.any(sysm.periodic) or not len(sysm.pairs):
        return x
    e = sysm.pairs[sysm.ph[:, L.H_BOND] > 0]
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(sysm.N, sysm.N)).tocsr()
    Lb = sysm.Lb
    for a in which:
        root = int(np.argmax(ids == a))
        order, pred = breadth_first_order(g, root, directed=False, return_predecessors=True)
        for j in order[1:]:
            d = sysm.x[j] - sysm.x[pred[j]]
            d -= np.where(sysm.periodic, Lb * np.round(d / Lb), 0.0)
            x[j] = x[pred[j]] + d
    return x
