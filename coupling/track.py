"""One-way Lagrangian tracking through an OpenFOAM case, OpenFOAM style, with our criterion at the walls.

    agglo track CASE --particles P.npz --time-end T [--dt DT] [--out DIR] [--cloud NAME]

The mesh (``constant/polyMesh``, ASCII) and the carrier velocity (``<time>/U``, cell values) are read by
our own reader. Cells must be convex (hexes, prisms, tets: what blockMesh and most meshers give). A particle
is located once (nearest cell centre, then a walk across faces), then tracked face to face like OpenFOAM's
particle tracking: each step it moves along a straight chord; crossing an internal face changes its cell,
crossing a boundary face applies the patch's interaction:

- ``wall``: the fitted criterion (:func:`criteria.kernel.outcome_scalar`, the kernel of criteria.sticks;
  the OpenFOAM plugin includes the same arithmetic in C, criteria/c/agglo_criterion.h) with the wall normal
  and tangential speeds: stick (deposited in place on that patch, its recorded velocity the rolling velocity
  kStick vt the bonded particle keeps along the wall, 5/7 of the tangential speed) or rebound with the fitted
  e_n, e_t; no approach (vn <= 0, the criterion's policy): no contact, the particle goes on untouched;
- ``patch`` (inlet/outlet): the particle escapes through it;
- ``symmetry``/``symmetryPlane``/``empty``: specular reflection.

Per step, with the cell's gas velocity u, Stokes drag with Cunningham slip and gravity,
``tau = rho d^2 Cc/(18 mu)``, the exact solution for constant u is used:
``v(t) = u_T + (v0 - u_T) exp(-t/tau)``, ``u_T = u + tau g`` (OpenFOAM's ``analytical`` integration).
Particles are independent (prange over particles; each writes only its own slots: no race).

Results: per-patch stick/rebound/escape counts (``summary.json``), the final particles as an OpenFOAM
cloud in ``<case>/<time>/lagrangian/<cloud>`` (``active`` 0 = deposited, as OpenFOAM marks stuck parcels)
and as VTK (``particles.vtu``). :func:`sample_grid` turns the same field into the gridded flow that
``agglo`` scenes take (``[fluid] flow = "grid"``).
"""
from __future__ import annotations

import math
import os
import re
import sys
import zipfile
from time import perf_counter

import numpy as np
from agglo.jit import njit, prange

from agglo.errors import InputError, check_range
from agglo.io import check_new_file, physical_memory
from agglo.scene import MAX_GRAVITY
from criteria.kernel import FIBRE, G_KSTICK, WALL, outcome_scalar

from .foamfile import read_poly_mesh, strip

PATCH_KIND = {"wall": 0, "patch": 1, "symmetry": 2, "symmetryPlane": 2, "empty": 2, "wedge": 2}
ACTIVE, DEPOSITED, ESCAPED = 0, 1, 2


# ---------------------------------------------------------------------- reading the case
class Mesh:
    """A polyMesh as flat arrays: face centres and unit normals (owner -> neighbour), cell-face CSR."""

    def __init__(self, case):
        pts, faces, owner, nbr, self.patches = read_poly_mesh(case)
        for name, typ, n, start in self.patches:
            if typ not in PATCH_KIND:
                raise InputError(f"{case}: patch {name} is of type {typ}, which the tracker does not handle (it "
                                 f"handles {', '.join(PATCH_KIND)}; a cyclic pair would be taken as an outlet)")
        self.lo, self.hi = pts.min(0), pts.max(0)          # the mesh's bounding box
        nf, nc = len(faces), int(owner.max()) + 1
        self.ncells = nc
        Cf, Sf = np.zeros((nf, 3)), np.zeros((nf, 3))
        for f, idx in enumerate(faces):
            p = pts[idx]
            c = p.mean(0)
            s = 0.5 * np.cross(p - c, np.roll(p, -1, axis=0) - c).sum(0)       # area vector (right-hand rule)
            Cf[f], Sf[f] = c, s
        self.area = np.linalg.norm(Sf, axis=1)
        self.Cf, self.nf = Cf, Sf / self.area[:, None]
        other = np.full((nf, 2), -1, np.int64)          # [cell across from owner, cell across from neighbour]
        other[:len(nbr), 0] = nbr
        other[:len(nbr), 1] = owner[:len(nbr)]
        self.kind = np.zeros(len(self.patches), np.int64)
        for k, (name, typ, n, start) in enumerate(self.patches):
            other[start:start + n, 0] = -1 - k
            self.kind[k] = PATCH_KIND[typ]
        self.other = other
        cells = np.concatenate([owner, nbr])
        fidx = np.concatenate([np.arange(nf), np.arange(len(nbr))])
        sign = np.concatenate([np.ones(nf, np.int64), -np.ones(len(nbr), np.int64)])
        o = np.argsort(cells, kind="stable")
        self.cf_ptr = np.concatenate([[0], np.cumsum(np.bincount(cells, minlength=nc))]).astype(np.int64)
        self.cf_face, self.cf_sign = fidx[o].astype(np.int64), sign[o]
        cc = np.zeros((nc, 3))
        np.add.at(cc, owner, Cf)
        np.add.at(cc, nbr, Cf[:len(nbr)])
        self.C = cc / np.diff(self.cf_ptr)[:, None]
        self.h = np.zeros(nc)                       # a cell size: min distance centre -> face plane
        d = np.abs(np.einsum("ij,ij->i", self.C[cells] - Cf[fidx], self.nf[fidx]))
        self.h[:] = np.inf
        np.minimum.at(self.h, cells, d)
        self.h *= 2.0

    def locate(self, x):
        """Cell of each point (-1 outside the mesh). A point outside the mesh's bounding box is -1 at once: no
        walk starts from it (a walk toward a point far out, 1e308 m say, would step across the faces' planes
        with overflowing arithmetic)."""
        from scipy.spatial import cKDTree
        x = np.asarray(x, float).reshape(-1, 3)
        out = np.full(len(x), -1, np.int64)
        inside = np.nonzero(np.all((x >= self.lo) & (x <= self.hi), axis=1))[0]
        if len(inside):
            xi = x[inside]
            start = cKDTree(self.C).query(xi)[1].astype(np.int64)
            out[inside] = _walk(xi, start, self.C, self.cf_ptr, self.cf_face, self.cf_sign, self.Cf, self.nf,
                                self.other)
        return out


def read_cell_vectors(path, ncells):
    """internalField of a volVectorField: uniform or nonuniform List<vector>."""
    if not os.path.isfile(path):
        raise InputError(f"{path}: missing (the carrier velocity field)")
    text = strip(open(path).read())
    m = re.search(r"internalField\s+uniform\s*\(([^)]*)\)", text)
    if m:
        rows = [m.group(1).split()]
    else:
        m = re.search(r"internalField\s+nonuniform\s+List<vector>\s*(\d+)\s*\((.*?)\)\s*;", text, re.S)
        if not m:
            raise InputError(f"{path}: internalField is neither uniform nor an ASCII nonuniform List<vector>")
        rows = [r.split() for r in re.findall(r"\(([^()]*)\)", m.group(2))]
        if len(rows) != ncells or int(m.group(1)) != ncells:
            raise InputError(f"{path}: {m.group(1)} ({len(rows)} listed) values for {ncells} cells")
    bad = next((k for k, r in enumerate(rows) if len(r) != 3), None)
    if bad is not None:
        raise InputError(f"{path}: internalField value {bad} has {len(rows[bad])} components; a vector has 3")
    try:
        u = np.array(rows, float)
    except ValueError:
        raise InputError(f"{path}: internalField holds a value that is not a number") from None
    if not np.isfinite(u).all():
        raise InputError(f"{path}: internalField value {int(np.argmax(~np.isfinite(u).all(axis=1)))} is NaN or inf")
    return np.tile(u, (ncells, 1)) if len(u) == 1 and ncells != 1 else u


def first_time(case):
    """The earliest time folder (where a frozen carrier field usually lives)."""
    ts = []
    for d in os.listdir(case):
        try:
            ts.append((float(d), d))
        except ValueError:
            pass
    if not ts:
        raise InputError(f"{case}: no time folder with a U field")
    return min(ts)[1]


# ---------------------------------------------------------------------- kernels
@njit(cache=True)
def _exit_face(x, d, c, cf_ptr, cf_face, cf_sign, Cf, nf):
    """(face, fraction, sign) of the first face the chord x -> x + d leaves cell c through (fraction > 1:
    none)."""
    best, bf, bs = 2.0, -1, 0
    for k in range(cf_ptr[c], cf_ptr[c + 1]):
        f = cf_face[k]
        s = cf_sign[k]
        den = s * (nf[f, 0] * d[0] + nf[f, 1] * d[1] + nf[f, 2] * d[2])
        if den <= 0.0:
            continue
        num = s * (nf[f, 0] * (Cf[f, 0] - x[0]) + nf[f, 1] * (Cf[f, 1] - x[1]) + nf[f, 2] * (Cf[f, 2] - x[2]))
        lam = max(num / den, 0.0)
        if lam < best:
            best, bf, bs = lam, f, s
    return bf, best, bs


@njit(cache=True, parallel=True)
def _walk(x, start, C, cf_ptr, cf_face, cf_sign, Cf, nf, other):
    """Cell containing each point: from the start cell, follow the chord centre -> point across faces."""
    out = np.empty(x.shape[0], np.int64)
    for i in prange(x.shape[0]):
        c = start[i]
        for _ in range(1000000):
            f, lam, s = _exit_face(C[c], x[i] - C[c], c, cf_ptr, cf_face, cf_sign, Cf, nf)
            if lam >= 1.0:
                break
            c = other[f, 0] if s > 0 else other[f, 1]
            if c < 0:
                break
        out[i] = max(c, -1)
    return out


@njit(cache=True)
def _advance(i, x, v, cell, t_end, dt, tau, r, U, g, cf_ptr, cf_face, cf_sign, Cf, nf, other, kind, wall_groups,
             wall_rc, coef, state, patch, n_stick, n_rebound, max_cross):
    """Particle i to t_end (or until it sticks or escapes); writes only row i of the outputs."""
    c = cell[i]
    xi = np.empty(3)
    vi = np.empty(3)
    uT = np.empty(3)
    disp = np.empty(3)
    for k in range(3):
        xi[k], vi[k] = x[i, k], v[i, k]
    t = 0.0
    while t < t_end * (1.0 - 1e-12) and state[i] == ACTIVE:
        h = min(dt, t_end - t)
        left = h                             # time left in this step
        for _ in range(max_cross):
            E = math.exp(-left / tau)
            F = -tau * math.expm1(-left / tau)  # tau (1 - E) without cancellation when tau >> the step
            for k in range(3):
                uT[k] = U[c, k] + tau * g[k]
                disp[k] = uT[k] * left + (vi[k] - uT[k]) * F
            f, lam, s = _exit_face(xi, disp, c, cf_ptr, cf_face, cf_sign, Cf, nf)
            if lam >= 1.0:
                for k in range(3):
                    xi[k] += disp[k]
                    vi[k] = uT[k] + (vi[k] - uT[k]) * E
                break
            Eh = math.exp(-lam * left / tau)     # chord fraction taken as time fraction (first order)
            for k in range(3):
                xi[k] += lam * disp[k]
                vi[k] = uT[k] + (vi[k] - uT[k]) * Eh
            left -= lam * left
            nxt = other[f, 0] if s > 0 else other[f, 1]
            if nxt >= 0:
                c = nxt
                continue
            p = -1 - nxt
            n0, n1, n2 = s * nf[f, 0], s * nf[f, 1], s * nf[f, 2]          # outward normal
            vn = vi[0] * n0 + vi[1] * n1 + vi[2] * n2
            t0, t1, t2 = vi[0] - vn * n0, vi[1] - vn * n1, vi[2] - vn * n2
            if kind[p] == 1:                     # open patch: escape
                state[i], patch[i] = ESCAPED, p
                break
            if kind[p] == 2:                     # symmetry/empty: specular
                vi[0], vi[1], vi[2] = t0 - vn * n0, t1 - vn * n1, t2 - vn * n2
                continue
            vt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            rc = wall_rc[p]                  # inf: a flat wall; else a fibre of radius rc
            if vn > 0.0:
                stick, vn_out, vt_out = outcome_scalar(vn, vt, r, rc, WALL if rc == math.inf else FIBRE,
                                                       wall_groups[p], coef)
            else:
                # the chord reached the wall but the particle's velocity there no longer approaches it (drag
                # turned it along the wall): a contact with no normal speed, below every V_CN, so it adheres
                # and rolls on with the wall stick's rolling speed. (The criterion itself answers "no
                # contact" for vn <= 0; here the contact has happened, and leaving the particle on the face
                # would make it meet the same face again at once.)
                stick, vn_out, vt_out = True, 0.0, wall_groups[p][G_KSTICK] * vt
            et = vt_out / vt if vt > 0 else (0.0 if stick else 1.0)
            if stick:           # deposited in place; its velocity is the rolling velocity it keeps on the wall
                state[i], patch[i] = DEPOSITED, p
                n_stick[i, p] += 1
                vi[0], vi[1], vi[2] = et * t0, et * t1, et * t2
                break
            n_rebound[i, p] += 1
            vi[0], vi[1], vi[2] = et * t0 - vn_out * n0, et * t1 - vn_out * n1, et * t2 - vn_out * n2
        t += h
    for k in range(3):
        x[i, k], v[i, k] = xi[k], vi[k]
    cell[i] = c


@njit(cache=True, parallel=True)
def _track(x, v, cell, d, tau, t_end, dt, U, g, cf_ptr, cf_face, cf_sign, Cf, nf, other, kind,
           wall_groups, wall_rc, coef, state, patch, n_stick, n_rebound, max_cross):
    """All particles (independent: prange, each writes its own rows)."""
    for i in prange(x.shape[0]):
        _advance(i, x, v, cell, t_end, dt, tau[i], 0.5 * d[i], U, g, cf_ptr, cf_face, cf_sign, Cf, nf, other, kind,
                 wall_groups, wall_rc, coef, state, patch, n_stick, n_rebound, max_cross)


# ---------------------------------------------------------------------- API
MAX_STEPS = 1e12         # more steps than this is a typing error (over a day a particle at 1e7 steps/s)


def particle_arrays(x, v, d):
    """x (n, 3) [m], v (n, 3) [m/s] and d (n,) or one diameter [m] as float arrays, n >= 1; refused (InputError
    naming the array and what it must be) otherwise: other shapes, non-numbers, NaN or inf, diameters outside
    twice agglo's radius range, speeds above the contact model's 1000 m/s."""
    from agglo.materials import RANGES
    from agglo.scene import SPEED_MAX, magnitudes
    from agglo.errors import real_array
    out = []
    for name, a, shape in (("x", x, "(n, 3)"), ("v", v, "(n, 3)"), ("d", d, "(n,) or one number")):
        a = real_array(a, f"particles: {name} must be (real) numbers of shape {shape}")
        if name == "d" and a.ndim == 0 and len(out[0]):
            a = np.full(len(out[0]), float(a))
        n = len(out[0]) if out else (len(a) if a.ndim == 2 else 0)
        want = (n, 3) if name != "d" else (n,)
        if a.shape != want or n == 0:
            raise InputError(f"particles: {name} has shape {a.shape}; it must be {shape} with n >= 1 particles"
                             + (f" (x gives n = {n})" if out else ""))
        bad = ~np.isfinite(a).reshape(n, -1).all(axis=1)
        if bad.any():
            raise InputError(f"particles: {name} of particle {int(np.argmax(bad))} holds NaN or inf")
        out.append(a)
    x, v, d = out
    lo, hi = 2.0 * RANGES["radius"][0], 2.0 * RANGES["radius"][1]
    bad = (d < lo) | (d > hi)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"particle {i}: diameter {float(d[i])!r} is outside the allowed range [{lo:g}, {hi:g}] m")
    speed = magnitudes(v)
    if (speed > SPEED_MAX).any():
        i = int(np.argmax(speed > SPEED_MAX))
        raise InputError(f"particle {i}: speed {speed[i]:.6g} m/s is above the allowed {SPEED_MAX:g} m/s")
    return x, v, d


def track(case, x, v, d, t_end, dt=None, material=None, wall_materials=None, gravity=(0.0, 0.0, 0.0),
          viscosity=1.81e-5, mean_free_path=66e-9, time=None, max_crossings=10000, fibre_radii=None):
    """Track particles (positions x, velocities v, diameters d) for t_end seconds. ``wall_materials``:
    {patch: Material} (default: the particle material); ``fibre_radii``: {wall patch: RC} for patches that
    are fibres of radius RC (the criterion's fibre form, criteria.Fibre). Returns a dict of per-particle results and
    per-patch counts, with the wall time and dt."""
    from agglo import Material
    from agglo.errors import check_whole, real_array
    from agglo.materials import check_material
    from criteria.formula import check_fibre_radius, coefficients, groups_of
    wall0 = perf_counter()
    mesh = Mesh(case)
    tname = time or first_time(case)
    U = read_cell_vectors(os.path.join(case, tname, "U"), mesh.ncells)
    x, v, d = particle_arrays(x, v, d)
    n = len(x)
    t_end = check_range("--time-end", t_end, 0.0, None, unit="s")
    viscosity = check_range("--viscosity", viscosity, 0.0, None, unit="Pa s")
    mean_free_path = check_range("--mean-free-path", mean_free_path, 0.0, None, lo_open=False, unit="m")
    gravity = real_array(gravity, f"--gravity {gravity!r}: give three finite numbers in m/s^2")
    if gravity.shape != (3,) or not np.isfinite(gravity).all() or np.abs(gravity).max() > MAX_GRAVITY:
        raise InputError(f"--gravity {gravity.tolist()}: give three finite numbers of at most {MAX_GRAVITY:g} m/s^2 "
                         "in size")
    cell = mesh.locate(x)
    if (cell < 0).any():
        i = int(np.nonzero(cell < 0)[0][0])
        raise InputError(f"particle {i} at {x[i].tolist()} m lies outside the mesh of {case}")
    material = check_material("material", Material() if material is None else material)
    max_crossings = check_whole("max_crossings", max_crossings, 1)   # cell faces a particle may cross in a step
    from agglo.fluid import cunningham
    tau = np.array([material.rho * di * di * cunningham(0.5 * di, mean_free_path) / (18.0 * viscosity) for di in d])
    if dt is None:                  # a quarter of the smallest cell per step at the fastest gas/particle speed
        vmax = max(float(np.abs(U).max()), float(np.abs(v).max()), 1e-12)
        dt = 0.25 * float(mesh.h.min()) / vmax
    dt = check_range("--dt", dt, 0.0, None, unit="s")
    if t_end / dt > MAX_STEPS:
        raise InputError(f"--time-end {t_end:g} s at dt {dt:.3g} s is {t_end / dt:.3g} steps, more than {MAX_STEPS:g}: "
                         "give a shorter --time-end or a longer --dt")
    names = [p[0] for p in mesh.patches]
    wm = wall_materials or {}
    if not (isinstance(wm, dict) and all(isinstance(m, Material) for m in wm.values())):
        raise InputError(f"wall_materials = {wall_materials!r}: give a dict of patch name -> agglo.Material")
    unknown = set(wm) - set(names)
    if unknown:
        raise InputError(f"wall material for unknown patch(es) {sorted(unknown)}; patches: {names}")
    fr = fibre_radii or {}
    unknown = set(fr) - {q[0] for q in mesh.patches if q[1] == "wall"}
    if unknown:
        raise InputError(f"--fibre-radius for {sorted(unknown)}, which are not wall patches; patches: {names}")
    for nm, rc in fr.items():
        check_fibre_radius(f"--fibre-radius {nm}={rc!r}", rc)
    wall_rc = np.array([float(fr.get(nm, math.inf)) for nm in names])
    wall_groups = np.array([groups_of(material, wm.get(nm, material), WALL if wall_rc[k] == math.inf else FIBRE)
                            for k, nm in enumerate(names)])
    coef = coefficients()[0]
    state = np.zeros(n, np.int64)
    patch = np.full(n, -1, np.int64)
    ns = np.zeros((n, len(names)), np.int64)
    nr = np.zeros((n, len(names)), np.int64)
    t_setup = perf_counter() - wall0
    t0 = perf_counter()
    from agglo.kernels import load_module
    kernels = load_module(__name__)          # _track compiles in criteria.kernel: see load_module
    kernels._track(x, v, cell, d, tau, float(t_end), float(dt), U, gravity, mesh.cf_ptr, mesh.cf_face, mesh.cf_sign, mesh.Cf, mesh.nf, mesh.other,
           mesh.kind, wall_groups, wall_rc, coef, state, patch, ns, nr,
           int(max_crossings))
    t_track = perf_counter() - t0
    per = {nm: dict(type=mesh.patches[k][1], stick=int(ns[:, k].sum()), rebound=int(nr[:, k].sum()),
                    escape=int(((state == ESCAPED) & (patch == k)).sum())) for k, nm in enumerate(names)}
    return dict(x=x, v=v, d=d, state=state, patch=patch, cell=cell, patches=per, n=n, dt=dt,
                steps=int(math.ceil(t_end / dt)), t_end=t_end, field_time=tname, wall_time_s=t_track,
                setup_time_s=t_setup, deposited=int((state == DEPOSITED).sum()),
                escaped=int((state == ESCAPED).sum()), active=int((state == ACTIVE).sum()))


def write_results(res, case, out, cloud="aggloTracked"):
    """summary.json and particles.vtu in ``out``; the final particles as an OpenFOAM cloud in the case."""
    from agglo.io import folder_lock, write_json
    from agglo.output import write_vtu
    from .foamfile import time_name
    from .openfoam import check_replaceable, place_cloud
    t = time_name(res["t_end"])
    check_replaceable(case, t, cloud, "passiveParticle", "--cloud")     # before --out is made (nothing written)
    with folder_lock(out), folder_lock(case, shared=True):
        n = res["n"]
        fields = {"d": res["d"], "U": res["v"], "active": (res["state"] == ACTIVE).astype(np.int64),
                  "state": res["state"], "patchId": res["patch"], "origId": np.arange(n), "origProcId": np.zeros(n, int)}
        keep = res["state"] != ESCAPED
        place_cloud(case, t, cloud, res["x"][keep], {k: np.asarray(f)[keep] for k, f in fields.items()})
        write_vtu(os.path.join(out, "particles.vtu"), res["x"], dict(diameter=res["d"], velocity=res["v"],
                                                                     state=res["state"], patch=res["patch"]))
        summ = {k: res[k] for k in ("n", "dt", "steps", "t_end", "field_time", "wall_time_s", "setup_time_s",
                                    "deposited", "escaped", "active", "patches")}
        summ["deposited_fraction"] = res["deposited"] / max(n, 1)
        summ["cloud"] = f"{case}/{t}/lagrangian/{cloud}"
        write_json(os.path.join(out, "summary.json"), summ)
    return summ


def sample_grid(case, lo, hi, shape, time=None, out=None):
    """The case's cell velocity on a regular grid (nearest containing cell; 0 outside the mesh) as the npz
    that ``[fluid] flow = "grid"`` takes (origin, spacing, u). Returns the dict; writes ``out`` if given."""
    lo, hi, shape = np.asarray(lo, float), np.asarray(hi, float), np.asarray(shape, int)
    check_grid(lo, hi, shape)
    if out:
        check_new_file(out, "--sample-grid")
    mesh = Mesh(case)
    U = read_cell_vectors(os.path.join(case, time or first_time(case), "U"), mesh.ncells)
    axes = [np.linspace(lo[k], hi[k], shape[k]) for k in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    c = mesh.locate(X)
    u = np.where((c >= 0)[:, None], U[np.maximum(c, 0)], 0.0).reshape(*shape, 3)
    res = dict(origin=lo, spacing=(hi - lo) / (shape - 1), u=u)
    if out:
        from agglo.io import atomic_path
        with atomic_path(out) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **res)
    return res


GRID_POINT_BYTES = 160      # what sampling holds per grid point at once: its position, the cell search's
                            # start and result, the velocity, and numpy's temporaries (an estimate)


def check_grid(lo, hi, shape):
    """Refuse (one line) a grid that is not finite, has fewer than 2 points on an axis or hi <= lo, or would
    not fit in half this machine's memory (GRID_POINT_BYTES a point)."""
    for name, v in (("--lo", lo), ("--hi", hi)):
        if not np.isfinite(v).all():
            raise InputError(f"{name} {','.join(f'{t:g}' for t in v)}: each coordinate must be a finite number [m]")
    with np.errstate(over="ignore"):
        span = hi - lo
    if not np.isfinite(span).all():
        raise InputError("--hi - --lo overflows: give a grid of finite extent [m]")
    if (shape < 2).any() or (hi <= lo).any():
        raise InputError(f"grid shape {shape.tolist()} needs >= 2 points per axis and hi > lo")
    n = math.prod(int(k) for k in shape)
    avail = physical_memory()
    if n * GRID_POINT_BYTES > avail / 2:
        raise InputError(f"--shape {','.join(str(int(k)) for k in shape)}: {n:.3g} points need about "
                         f"{n * GRID_POINT_BYTES / 1e9:.3g} GB; this machine has {avail / 1e9:.3g} GB, at most half "
                         "of it may go to the grid")


# ---------------------------------------------------------------------- CLI
def add_track_args(p):
    from agglo.cliargs import quantity, real_in
    p.add_argument("case", help="OpenFOAM case (constant/polyMesh and <time>/U, ASCII)")
    p.add_argument("--particles", help="npz with x (n,3), v (n,3), d (n,) [m, m/s, m]")
    p.add_argument("--time-end", type=real_in("(0, inf) s"), help="tracking time [s]")
    p.add_argument("--dt", type=real_in("(0, inf) s"),
                   help="time step [s] (default: a quarter cell at the fastest speed)")
    p.add_argument("--time", help="time folder of the U field (default: the earliest)")
    p.add_argument("--gravity", default="0,0,0", help="gx,gy,gz [m/s^2] (default 0,0,0)")
    p.add_argument("--viscosity", type=real_in("(0, inf) Pa s"), default=1.81e-5, help="gas dynamic viscosity [Pa s]")
    p.add_argument("--mean-free-path", type=real_in("[0, inf) m"), default=66e-9,
                   help="gas mean free path [m] (0: no slip)")
    p.add_argument("--rho", type=quantity("rho"), help="particle density [kg/m^3] (default: the case's rho0)")
    p.add_argument("--fibre-radius", action="append", metavar="PATCH=RC",
                   help="the wall patch PATCH is a fibre of radius RC [m] for the criterion (repeatable)")
    p.add_argument("--out", default="track_out", help="folder for summary.json and particles.vtu")
    p.add_argument("--cloud", default="aggloTracked", help="cloud name for the result in the case")
    p.add_argument("--sample-grid", metavar="NPZ", help="instead of tracking: write the U field on a grid "
                   "for an agglo scene ([fluid] flow = 'grid'); with --lo, --hi, --shape")
    p.add_argument("--lo")
    p.add_argument("--hi")
    p.add_argument("--shape")


def _vec(s, name, n=3, typ=float):
    try:
        v = [typ(t) for t in s.split(",")]
    except (AttributeError, ValueError):
        v = []
    if len(v) != n:
        raise InputError(f"{name} {s!r}: give {n} comma-separated numbers")
    return v


def _case_density(case):
    """(rho, note): the parcels' density of the case (the rho0 of its cloud properties) and the line that says
    where it came from; the reference material's when the case sets none. Refused when its clouds disagree
    (then --rho chooses)."""
    from agglo import Material
    from .plugin import case_densities
    rho = case_densities(case)
    if len(set(rho.values())) > 1:
        raise InputError(f"{case}: the clouds set different rho0 ({', '.join(f'{k} {v:g}' for k, v in rho.items())}); "
                         "give --rho")
    if rho:
        name, value = next(iter(rho.items()))
        return value, f"particle density rho0 = {value:g} kg/m^3 from constant/{name} (--rho overrides)"
    return Material().rho, f"{case} sets no rho0; particle density {Material().rho:g} kg/m^3 (--rho to choose)"


def track_cli(a):
    from agglo import Material
    if a.sample_grid:
        sample_grid(a.case, _vec(a.lo, "--lo"), _vec(a.hi, "--hi"), _vec(a.shape, "--shape", typ=int), a.time,
                    a.sample_grid)
        print(f"wrote {a.sample_grid}: use it as [fluid] flow = \"grid\", file = \"{a.sample_grid}\"")
        return
    if not a.particles or a.time_end is None:
        raise InputError("track needs --particles P.npz and --time-end T")
    if not os.path.isfile(a.particles):
        raise InputError(f"--particles {a.particles!r} not found")
    from agglo.io import check_new_or_own
    from .openfoam import check_word
    check_word("--cloud", a.cloud)
    check_new_or_own(a.out)
    try:
        z = np.load(a.particles)          # (no pickles: allow_pickle is off)
        if not hasattr(z, "files"):
            raise ValueError("an .npy array, not an npz archive")
        z = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise InputError(f"--particles {a.particles}: not a readable npz file ({type(e).__name__})") from None
    missing = {"x", "v", "d"} - set(z)
    if missing:
        raise InputError(f"--particles {a.particles}: missing array(s) {sorted(missing)} (need x, v, d)")
    rho, note = (a.rho, None) if a.rho is not None else _case_density(a.case)
    mat = Material().with_(rho=rho)
    from criteria.formula import parse_fibre_radii
    res = track(a.case, z["x"], z["v"], z["d"], a.time_end, a.dt, material=mat, time=a.time,
                fibre_radii=parse_fibre_radii(a.fibre_radius),
                gravity=_vec(a.gravity, "--gravity"), viscosity=a.viscosity, mean_free_path=a.mean_free_path)
    s = write_results(res, a.case, a.out, a.cloud)
    print(f"tracked {s['n']} particles for {s['t_end']:g} s (dt {s['dt']:.3g} s, {s['steps']} steps) in "
          f"{s['wall_time_s']:.3f} s (+{s['setup_time_s']:.2f} s reading the case)")
    for nm, c in s["patches"].items():
        print(f"  patch {nm:12s} ({c['type']}): stick {c['stick']}, rebound {c['rebound']}, escape {c['escape']}")
    print(f"deposited fraction {s['deposited_fraction']:.4f}; cloud {s['cloud']}; {a.out}/summary.json")
    if note:
        print(f"agglo: note: {note}", file=sys.stderr)
