"""The criterion collision model (criteria.collisions): contact events against expectations computed here.

Geometry (touch points, normals, times) is solved in the tests with numpy; the outcome and outgoing
speeds are the public criterion (criteria.outcome), which the model must reproduce exactly.
"""
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import criteria
from agglo import Material
from agglo.scene import Scene
from criteria.collisions import CriterionModel, run

ROOT = pathlib.Path(__file__).resolve().parents[1]
R = 1e-6
MAT = dict(name="ash", E=1e10, gamma=0.015)
WALL = dict(name="steel", E=2e11, nu=0.29, rho=7800.0, gamma=0.03)
ash, steel = Material(E=1e10, gamma=0.015), Material(E=2e11, nu=0.29, rho=7800.0, gamma=0.03)


def scene(walls, particles, lo=(-20e-6, -20e-6, -20e-6), hi=(20e-6, 20e-6, 20e-6), periodic=(False,) * 3,
          **extra):
    d = {"domain": {"lo": list(lo), "hi": list(hi), "periodic": list(periodic)},
         "materials": [MAT, WALL], "walls": walls, "particles": particles,
         "stop": {"time": 1e-3}, "output": {"vtk": False, "hdf5": False, "png": False}}
    d.update(extra)
    return Scene(d)


def fly(model, t):
    """Advance the model by time t (in whole steps); returns the time actually advanced."""
    n = int(np.ceil(t / model.h))
    model.advance(n)
    return n * model.h


def v0_wall():
    return criteria.pair_groups(R, "wall", ash, steel)["v_cn0"]


@pytest.mark.parametrize("factor", [0.5, 3.0])
@pytest.mark.parametrize("theta", [0.0, 50.0])
def test_plane_wall_gives_the_criterion_outcome_and_speeds(factor, theta):
    vn = factor * v0_wall()
    vt = vn * np.tan(np.radians(theta))
    y0 = 5e-6
    sc = scene([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel"}],
               [{"positions": [[0.0, y0, 0.0]], "radius": R, "velocity": [vt, -vn, 0.0], "material": "ash"}])
    m = CriterionModel(sc)
    T = fly(m, 2 * (y0 - R) / vn)
    stick, vn_out, vt_out = criteria.outcome(vn, vt, R, "wall", ash, steel)
    t_touch = (y0 - R) / vn
    if stick:
        assert m.state[0] == 2
        np.testing.assert_allclose(m.x[0], [vt * t_touch, R, 0.0], rtol=1e-12, atol=1e-18)
    else:
        assert m.state[0] == 1
        np.testing.assert_allclose(m.v[0], [vt_out, vn_out, 0.0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(m.x[0], [vt * t_touch + vt_out * (T - t_touch), R + vn_out * (T - t_touch), 0],
                                   rtol=1e-9, atol=1e-15)
    assert bool(stick) == (factor < 1)        # the two speeds straddle the head-on V_CN0


@pytest.mark.parametrize("factor", [0.5, 3.0])
def test_fibre_gives_the_criterion_outcome_and_speeds(factor):
    Rc, b = 5e-6, 3e-6                            # fibre radius, impact parameter (oblique impact)
    vx = factor * v0_wall() * 2
    x0 = np.array([-15e-6, b, 1e-6])
    sc = scene([{"type": "cylinder", "point": [0, 0, 0], "axis": [0, 0, 1], "radius": Rc, "material": "steel"}],
               [{"positions": [x0.tolist()], "radius": R, "velocity": [vx, 0.0, 0.0], "material": "ash"}])
    m = CriterionModel(sc)
    # touch: (x0 + v t)_xy at distance Rc + R from the axis (solved here)
    t_touch = min(np.roots([vx ** 2, 2 * x0[0] * vx, x0[0] ** 2 + b ** 2 - (Rc + R) ** 2]).real)
    p = x0 + np.array([vx, 0, 0]) * t_touch
    n = -np.array([p[0], p[1], 0.0]) / np.hypot(p[0], p[1])
    v = np.array([vx, 0.0, 0.0])
    vn = v @ n
    tdir = (v - vn * n) / np.linalg.norm(v - vn * n)
    vt = np.linalg.norm(v - vn * n)
    T = fly(m, 1.5 * t_touch)
    stick, vn_out, vt_out = criteria.outcome(vn, vt, R, criteria.Fibre(Rc), ash, steel)
    if stick:
        assert m.state[0] == 2
        np.testing.assert_allclose(m.x[0], p, rtol=1e-10, atol=1e-17)
    else:
        vout = -vn_out * n + vt_out * tdir
        np.testing.assert_allclose(m.v[0], vout, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(m.x[0], p + vout * (T - t_touch), rtol=1e-8, atol=1e-15)
    assert bool(stick) == (factor < 1)


@pytest.mark.parametrize("speed", [0.05, 1.0])
def test_resting_deposited_particle_gives_the_pair_criterion(speed):
    """A sphere A sticks to the plate first; B then hits A obliquely and gets the pair criterion's outcome."""
    rA, rB = 1.2e-6, 0.8e-6
    vA = 0.2 * criteria.pair_groups(rA, "wall", ash, steel)["v_cn0"]
    xA = np.array([0.0, rA + 0.1e-6, 0.0])
    xB = np.array([0.7e-6, 15e-6, 0.3e-6])
    sc = scene([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel"}],
               [{"positions": [xA.tolist()], "radius": rA, "velocity": [0, -vA, 0], "material": "ash"},
                {"positions": [xB.tolist()], "radius": rB, "velocity": [0, -speed, 0], "material": "ash"}])
    m = CriterionModel(sc)
    rest = np.array([0.0, rA, 0.0])              # A at touch with the plate
    e = np.array([0.0, -1.0, 0.0])
    d = xB - rest
    t_touch = min(np.roots([speed ** 2, 2 * speed * (d @ e), d @ d - (rA + rB) ** 2]).real)
    assert 0.1e-6 / vA < t_touch                # A lands before B arrives
    T = fly(m, 1.3 * t_touch)
    assert m.state[0] == 2
    np.testing.assert_allclose(m.x[0], rest, atol=1e-18)
    p = xB + speed * e * t_touch
    n = (rest - p) / np.linalg.norm(rest - p)
    v = speed * e
    vn = v @ n
    vt_vec = v - vn * n
    vt = np.linalg.norm(vt_vec)
    stick, vn_out, vt_out = criteria.outcome(vn, vt, rB, rA, ash, ash)
    if stick:
        assert m.state[1] == 2
        np.testing.assert_allclose(m.x[1], p, rtol=1e-10, atol=1e-17)
        np.testing.assert_allclose(np.linalg.norm(m.x[1] - m.x[0]), rA + rB, rtol=1e-12)
    else:
        vout = -vn_out * n + vt_out * vt_vec / vt
        np.testing.assert_allclose(m.v[1], vout, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(m.x[1], p + vout * (T - t_touch), rtol=1e-8, atol=1e-15)
    assert bool(stick) == (speed < 0.1)


def test_no_tunnelling_and_touch_for_steps_far_longer_than_the_approach():
    """A fast sphere aimed at a deposited one, with a step 1000x its approach time: it stops at touch."""
    rA = 1e-6
    sc = scene([{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel"}],
               [{"positions": [[0.0, rA, 0.0]], "radius": rA, "velocity": [0, -1e-3, 0], "material": "ash"},
                {"positions": [[-6e-6, 1.5e-6, 0.4e-6]], "radius": rA, "velocity": [5.0, 0, 0], "material": "ash"}])
    m = CriterionModel(sc, always_stick=True)
    m.advance(1)                                     # A sticks (it starts at touch, approaching)
    assert m.state[0] == 2
    approach = (6e-6 - 2 * rA) / 5.0
    m.h = 1000 * approach                            # the whole path crosses A within one step
    m.advance(1)
    assert m.state[1] == 2
    gap = np.linalg.norm(m.x[1] - m.x[0]) - 2 * rA
    assert abs(gap) <= 1e-12 * rA
    # expected touch point, solved here
    d = np.array([-6e-6, 1.5e-6 - rA, 0.4e-6])
    t = min(np.roots([25.0, 2 * 5.0 * d[0], d @ d - 4 * rA ** 2]).real)
    np.testing.assert_allclose(m.x[1], [-6e-6 + 5.0 * t, 1.5e-6, 0.4e-6], rtol=1e-10)


def ballistic_scene(n, L_d=24, H_d=240, seed=3):
    """One sphere in flight at a time (each falls for H/v = half the injection interval)."""
    d = 2 * R
    L, H = L_d * d, H_d * d
    return Scene({"scene": {"seed": seed},
                  "domain": {"lo": [0, -d, 0], "hi": [L, H + d, L], "periodic": [True, False, True]},
                  "materials": [MAT, WALL],
                  "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel"}],
                  "sources": [{"region": {"lo": [0, H, 0], "hi": [L, H, L]}, "rate": 0.5 / H, "count": n,
                               "size": {"dist": "mono", "radius": R}, "velocity": [0, -1.0, 0], "material": "ash"}],
                  "stop": {"time": 1.0, "injected": True},
                  "output": {"vtk": False, "hdf5": False, "png": False}})


def slab_fraction(y, r, a, b, area):
    """Solid fraction of equal spheres in the slab a < y < b (exact spherical-cap volumes)."""
    def below(h):            # volume of a sphere of radius r below the plane at height h from its centre
        h = np.clip(h, -r, r)
        return np.pi * (r + h) ** 2 * (2 * r - h) / 3
    vol = below(b - y) - below(a - y)
    return vol.sum() / (area * (b - a))


def test_ballistic_deposition_bulk_solid_fraction():
    """Hit-and-stick of equal spheres on straight vertical paths: off-lattice 3-D ballistic deposition.
    Lubachevsky, Privman & Roy, Phys. Rev. E 47 (1993) 48 (arXiv cond-mat/9207014): bulk space-filling
    fraction about 15 % (the value usually quoted for this model is 0.146-0.150), approached from the
    substrate with a power law. Measured here in the bulk (8 diameters above the plate to 10 below the
    mean top), with the error from 8 slabs."""
    n = 30000
    sc = ballistic_scene(n)
    m = CriterionModel(sc, always_stick=True)
    m.h = 10 * 2 * R / 1.0                    # straight paths are exact for any step: 10 diameters per step
    while not m.exhausted():
        m.advance(50)
    dep = m.state == 2
    assert dep.sum() == n
    y = m.x[dep, 1]
    d = 2 * R
    # no overlaps anywhere (sorted by height; neighbours within 2r)
    from scipy.spatial import cKDTree
    Lb = sc.hi - sc.lo
    pts = m.x[dep] - sc.lo
    pts[:, 0] %= Lb[0]
    pts[:, 2] %= Lb[2]
    tree = cKDTree(pts, boxsize=[Lb[0], 1e9, Lb[2]])
    dd, _ = tree.query(pts, k=2)
    assert dd[:, 1].min() >= 2 * R * (1 - 1e-9)
    top = np.sort(y)[-int(0.05 * n):].mean()
    a, b = 8 * d, top - 10 * d
    assert b - a > 40 * d
    edges = np.linspace(a, b, 9)
    area = Lb[0] * Lb[2]
    phis = np.array([slab_fraction(y, R, lo, hi, area) for lo, hi in zip(edges[:-1], edges[1:])])
    phi, err = phis.mean(), phis.std(ddof=1) / np.sqrt(len(phis))
    print(f"ballistic deposition bulk solid fraction {phi:.4f} +- {err:.4f} ({n} spheres)")
    assert abs(phi - 0.148) < 0.002 + 2 * err


def test_deterministic_and_fibre_scene_runs(tmp_path):
    sc = Scene.load(str(ROOT / "agglo/scenes/fibre_deposition.toml"))
    a = run(sc, str(tmp_path / "a"), progress=False)
    b = run(sc, str(tmp_path / "b"), progress=False)
    for k in ("deposited", "capture_efficiency", "events", "agglomerate_size_distribution", "porosity"):
        assert a[k] == b[k]
    assert a["deposited"] > 0 and a["events"]["rebounds"] > 0
    # the deposited spheres never overlap the fibre or each other
    import h5py
    with h5py.File(tmp_path / "a" / "timeseries.h5") as f:
        last = sorted(f)[-1]
        x, r, dep = f[last]["x"][()], f[last]["r"][()], f[last]["deposited"][()]
    x, r = x[dep], r[dep]
    assert (np.hypot(x[:, 0], x[:, 1]) - r - 5e-6).min() > -1e-12
    d = x[:, None] - x[None]
    d[..., 2] -= 10e-6 * np.round(d[..., 2] / 10e-6)            # z is periodic (10 um)
    dd = np.linalg.norm(d, axis=2) - r[:, None] - r[None]
    np.fill_diagonal(dd, np.inf)
    # spheres met along their paths are placed at touch; a member of a rotating agglomerate whose chord cut
    # into a deposited sphere is pushed out, leaving at most a small residual overlap
    assert dd.min() > -0.05 * r.min()
    assert (dd < -1e-12 * r.min()).sum() <= 2 * a["events"]["stuck_out_of_overlap"]
    for name in ("deposit.png", "frames.pvd", "summary.json"):
        assert (tmp_path / "a" / name).exists()


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "agglo", *args], capture_output=True, text=True, timeout=900)


@pytest.mark.parametrize("patch,needle", [
    ({"models": {"damping": "none"}}, "models.damping = 'none'"),
    ({"models": {"sliding": "none"}}, "models.sliding = 'none'"),
    ({"models": {"region_walls": "lammps2025"}}, "models.region_walls = 'lammps2025'"),
    ({"models": {"collisions": "lattice"}}, "models.collisions"),
])
def test_bad_scene_for_the_criterion_model_one_line_exit_2(tmp_path, patch, needle):
    import tomllib
    import tomli_w
    with open(ROOT / "examples/plate_deposition.toml", "rb") as f:
        d = tomllib.load(f)
    d.setdefault("models", {}).update(patch["models"])
    d["models"].setdefault("collisions", "criterion")
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(d))
    out = tmp_path / "o"
    p = run_cli("run", str(path), "--out", str(out))
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "bad.toml" in lines[0], p.stderr
    assert not out.exists()


def test_cli_flag_runs_the_plate_example_with_the_criterion(tmp_path):
    import json
    out = tmp_path / "o"
    p = run_cli("run", str(ROOT / "examples/plate_deposition.toml"), "--collisions", "criterion", "--out", str(out),
                "--quiet", "--json")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["collisions"] == "criterion" and s["particles_injected"] == 60
    # impacts at several m/s, far above V_CN0 = 0.30 m/s on steel: they bounce, many leave through the top
    assert s["events"]["rebounds"] > 0 and s["deposited"] + s["escaped"] == 60
    for name in ("deposit.png", "frames.pvd", "timeseries.h5", "summary.json"):
        assert (out / name).exists()


CACHE_PROBE = """
import sys
from agglo.scene import Scene
from criteria.collisions import CriterionModel, kernels
CriterionModel(Scene.load(sys.argv[1])).advance(5)
st = kernels().advance.stats
print(sum(st.cache_hits.values()), sum(st.cache_misses.values()))
"""


def test_a_second_process_loads_the_criterion_kernel_from_the_cache():
    """The criterion model's step in a new process comes from numba's on-disk cache: the fibre scene (a
    cylinder flow) stepped in two processes one after the other, the second reports one cache hit and no
    miss of the kernel's entry point. (It took the flow as a function argument, which numba types by the
    function object, new in each process: every process compiled the kernel again, 15-45 s, and added an
    entry to the cache.)"""
    scene_file = str(ROOT / "agglo/scenes/fibre_deposition.toml")
    counts = []
    for _ in range(2):
        p = subprocess.run([sys.executable, "-c", CACHE_PROBE, scene_file], capture_output=True, text=True,
                           timeout=900)
        assert p.returncode == 0, p.stderr
        counts.append(tuple(int(w) for w in p.stdout.split()))
    assert counts[1] == (1, 0), counts


@pytest.mark.parametrize("name", ["fibre_loading.toml", "plate_loading.toml"])
def test_loading_examples_run_scaled_down(tmp_path, name):
    """The two examples at scale, with their sources cut to 400 particles (the full runs are timed in
    the README)."""
    import tomllib
    with open(ROOT / "examples" / name, "rb") as f:
        d = tomllib.load(f)
    d["sources"][0]["count"] = 400
    d["output"] = {"vtk": False, "hdf5": False, "png": False, "every": 10 ** 9}
    s = run(Scene(d, source=str(ROOT / "examples" / name)), str(tmp_path / "o"), progress=False)
    assert s["particles_injected"] == 400 and s["deposited"] > 0
    assert s["stopped_by"] == "injected and settled"
    assert s["deposited"] + s["escaped"] == 400


# ----------------------------------------------------------------------------------- free bodies
def free_scene(xs, vs, rs, periodic=False, L=20e-6, **extra):
    """Free spheres of ash in a box without walls, flow or gravity (ballistic flight)."""
    return scene([], [{"positions": [list(x)], "radius": r, "velocity": list(v), "material": "ash"}
                      for x, v, r in zip(xs, vs, rs)], lo=(-L,) * 3, hi=(L,) * 3, periodic=(periodic,) * 3,
                 **extra)


def touch_time(x0, x1, v0, v1, reach):
    """Earliest t with |x1 - x0 + (v1 - v0) t| = reach (solved here with numpy)."""
    d, w = np.subtract(x1, x0), np.subtract(v1, v0)
    return min(t for t in np.roots([w @ w, 2 * d @ w, d @ d - reach ** 2]).real if t > 0)


def rot(wvec, t):
    """Rotation matrix by |w| t about w (scipy)."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_rotvec(np.asarray(wvec) * t).as_matrix()


def sphere_inertia(m, r):
    return 0.4 * m * r ** 2


def test_two_free_spheres_meet_at_touch_and_merge_for_a_step_far_longer_than_the_approach():
    """Two free spheres on an off-centre collision course, a step 1000x their approach time, hit-and-stick:
    they merge at the touch point solved here, then fly as one rigid doublet whose centre of mass moves
    uniformly and which spins at I^-1 L (I, L computed here from the touch geometry)."""
    r0, r1 = 1.0e-6, 0.7e-6
    x0, x1 = np.array([-4e-6, 0.5e-6, 0.1e-6]), np.array([3e-6, -0.4e-6, -0.2e-6])
    v0, v1 = np.array([0.8, 0.0, 0.05]), np.array([-0.6, 0.1, 0.0])
    m = CriterionModel(free_scene([x0, x1], [v0, v1], [r0, r1], L=1e-2), always_stick=True)
    t = touch_time(x0, x1, v0, v1, r0 + r1)
    m.h = 1000 * t
    m.advance(1)
    assert m.bid[0] == m.bid[1] and m.state[0] == m.state[1] == 1
    assert m.event_counts()["merges"] == 1
    np.testing.assert_allclose(np.linalg.norm(m.x[1] - m.x[0]), r0 + r1, rtol=1e-12)
    ms = m.m
    M = ms.sum()
    p0, p1 = x0 + v0 * t, x1 + v1 * t                    # at touch
    com = (ms[0] * p0 + ms[1] * p1) / M
    V = (ms[0] * v0 + ms[1] * v1) / M
    Lrel = sum(mk * np.cross(pk - com, vk - V) for mk, pk, vk in zip(ms, (p0, p1), (v0, v1)))
    I = sum(mk * ((pk - com) @ (pk - com) * np.eye(3) - np.outer(pk - com, pk - com)) + sphere_inertia(mk, rk)
            * np.eye(3) for mk, pk, rk in zip(ms, (p0, p1), (r0, r1)))
    W = np.linalg.solve(I, Lrel)
    R = rot(W, m.h - t)
    com_end = com + V * (m.h - t)
    np.testing.assert_allclose(m.x[0], com_end + R @ (p0 - com), rtol=1e-9, atol=1e-9 * r0)
    np.testing.assert_allclose(m.x[1], com_end + R @ (p1 - com), rtol=1e-9, atol=1e-9 * r0)
    np.testing.assert_allclose(m.W[0], W, rtol=1e-9)


def test_merge_conserves_momentum_exactly_and_loses_the_rigid_merge_energy():
    """Linear and angular momentum (orbital + spins, from the member spheres' positions, velocities and
    spin, summed here) are conserved to round-off by the merge and by the free rotation of the doublet
    afterwards; the kinetic energy just after the merge is that of a perfectly inelastic rigid merge,
    1/2 P^2/M + 1/2 L_c I_c^-1 L_c about the centre of mass, computed here from the touch geometry."""
    r0, r1 = 1.2e-6, 0.9e-6
    x0, x1 = np.array([-3e-6, 0.8e-6, 0.0]), np.array([2e-6, -0.6e-6, 0.3e-6])
    v0, v1 = np.array([1.0, 0.0, 0.0]), np.array([-0.5, 0.2, 0.0])
    m = CriterionModel(free_scene([x0, x1], [v0, v1], [r0, r1], L=1e-2), always_stick=True)
    ms, rs = m.m, m.r

    def momenta():
        P = (ms[:, None] * m.v).sum(0)
        L = (ms[:, None] * np.cross(m.x, m.v)).sum(0) + ((0.4 * ms * rs ** 2)[:, None] * m.W[m.bid]).sum(0)
        ke = 0.5 * (ms * (m.v ** 2).sum(1)).sum() + 0.5 * (0.4 * ms * rs ** 2 * (m.W[m.bid] ** 2).sum(1)).sum()
        return P, L, ke

    P0, L0, ke0 = momenta()
    t = touch_time(x0, x1, v0, v1, r0 + r1)
    m.h = t / 7.3
    m.advance(8)                                       # the merge happens in the 8th step
    assert m.bid[0] == m.bid[1]
    P1, L1, ke1 = momenta()
    np.testing.assert_allclose(P1, P0, rtol=1e-13, atol=1e-15 * np.abs(P0).max())
    np.testing.assert_allclose(L1, L0, rtol=1e-12, atol=1e-12 * np.abs(L0).max())
    p0, p1 = x0 + v0 * t, x1 + v1 * t
    M = ms.sum()
    com = (ms[0] * p0 + ms[1] * p1) / M
    V = (ms[0] * v0 + ms[1] * v1) / M
    Lc = sum(mk * np.cross(pk - com, vk - V) for mk, pk, vk in zip(ms, (p0, p1), (v0, v1)))
    Ic = sum(mk * ((pk - com) @ (pk - com) * np.eye(3) - np.outer(pk - com, pk - com)) + sphere_inertia(mk, rk)
             * np.eye(3) for mk, pk, rk in zip(ms, (p0, p1), rs))
    ke_merge = 0.5 * M * V @ V + 0.5 * Lc @ np.linalg.solve(Ic, Lc)
    assert ke1 < 0.9 * ke0
    np.testing.assert_allclose(ke1, ke_merge, rtol=1e-9)
    m.advance(200)                                     # free rotation of the doublet: L stays
    P2, L2, _ = momenta()
    np.testing.assert_allclose(P2, P0, rtol=1e-13, atol=1e-15 * np.abs(P0).max())
    np.testing.assert_allclose(L2, L0, rtol=1e-12, atol=1e-12 * np.abs(L0).max())
    np.testing.assert_allclose(np.linalg.norm(m.x[1] - m.x[0]), r0 + r1, rtol=1e-12)


def test_rebound_between_free_spheres_gives_the_criterion_speeds():
    """Two free spheres meet obliquely well above the pair's sticking velocity: the relative velocity of
    their centres leaves with the criterion's outgoing speeds (criteria.outcome), the impulse J = mu dg
    (mu the reduced mass, dg the change of the relative velocity) acts at the contact point, so each
    sphere's velocity changes by +-J/m_k and its spin by (r_k n x J)/(2/5 m_k r_k^2); all worked out here."""
    r0, r1 = 1.0e-6, 0.8e-6
    vc = criteria.pair_groups(r0, r1, ash, ash)["v_cn0"]
    x0, x1 = np.array([-4e-6, 0.6e-6, 0.0]), np.array([4e-6, -0.3e-6, 0.2e-6])
    v0, v1 = np.array([3 * vc, 0.0, 0.0]), np.array([-2 * vc, 0.1 * vc, 0.0])
    m = CriterionModel(free_scene([x0, x1], [v0, v1], [r0, r1], L=1e-2))
    t = touch_time(x0, x1, v0, v1, r0 + r1)
    m.h = 1.5 * t
    m.advance(1)
    p0, p1 = x0 + v0 * t, x1 + v1 * t
    n = (p1 - p0) / np.linalg.norm(p1 - p0)
    g = v0 - v1
    vn = g @ n
    gt = g - vn * n
    stick, vn_out, vt_out = criteria.outcome(vn, np.linalg.norm(gt), r0, r1, ash, ash)
    assert not stick and m.event_counts()["rebounds"] == 1 and m.bid[1] == 1
    dg = -vn_out * n + vt_out * gt / np.linalg.norm(gt) - g
    ms = m.m
    J = ms[0] * ms[1] / ms.sum() * dg
    u0, u1 = v0 + J / ms[0], v1 - J / ms[1]
    np.testing.assert_allclose(m.v[0], u0, rtol=1e-10, atol=1e-12 * vc)
    np.testing.assert_allclose(m.v[1], u1, rtol=1e-10, atol=1e-12 * vc)
    np.testing.assert_allclose(m.W[0], np.cross(r0 * n, J) / sphere_inertia(ms[0], r0), rtol=1e-9)
    np.testing.assert_allclose(m.W[1], np.cross(r1 * n, J) / sphere_inertia(ms[1], r1), rtol=1e-9)
    np.testing.assert_allclose(m.x[0], p0 + u0 * (m.h - t), rtol=1e-9, atol=1e-9 * r0)
    np.testing.assert_allclose(m.x[1], p1 + u1 * (m.h - t), rtol=1e-9, atol=1e-9 * r0)
    assert np.linalg.norm(m.x[1] - m.x[0]) > r0 + r1


def coag_scene(steps=60000, **output):
    import tomllib
    with open(ROOT / "examples/coagulation_box.toml", "rb") as f:
        d = tomllib.load(f)
    d["stop"] = {"steps": steps}
    d["output"] = dict(dict(vtk=False, png=False, contacts=False), **output)
    return d


def test_coagulation_box_runs_and_its_agglomerates_are_rigid_and_never_overlap(tmp_path):
    """The example's periodic box: free spheres collide, merge into rigid agglomerates seen by the size
    analysis (through the bonds the merges record), bonded spheres stay exactly at touch while their
    agglomerates rotate, no two bodies overlap; the same seed gives the same run."""
    sc = Scene(coag_scene(), source=str(ROOT / "examples/coagulation_box.toml"))
    a = run(sc, str(tmp_path / "a"), progress=False)
    b = run(sc, str(tmp_path / "b"), progress=False)
    for k in ("agglomerate_size_distribution", "events", "contacts", "time_s", "coordination_number_distribution"):
        assert a[k] == b[k]
    assert a["time_s"] == pytest.approx(60000 * 1e-9, rel=1e-12)
    ev = a["events"]
    assert ev["merges"] > 20 and ev["rebounds"] > 0 and a["contacts"] == ev["merges"]
    sizes = {int(k): v for k, v in a["agglomerate_size_distribution"].items()}
    assert sum(k * v for k, v in sizes.items()) == 400 and max(sizes) > 2
    assert sum(sizes.values()) == 400 - ev["merges"]           # each merge joins two agglomerates
    import h5py
    with h5py.File(tmp_path / "a" / "timeseries.h5") as f:
        last = f[sorted(f)[-1]]
        x, r, agg = last["x"][()], last["r"][()], last["agglomerate"][()]
    with h5py.File(tmp_path / "b" / "timeseries.h5") as f:
        np.testing.assert_array_equal(f[sorted(f)[-1]]["x"][()], x)
    Lb = sc.hi - sc.lo
    d = x[:, None] - x[None]
    d -= Lb * np.round(d / Lb)
    gap = np.linalg.norm(d, axis=2) / (r[:, None] + r[None]) - 1
    np.fill_diagonal(gap, np.inf)
    other = agg[:, None] != agg[None]
    assert gap[other].min() > -1e-9
    # the bonds: one touching pair per merge, at touch to round-off
    m = CriterionModel(sc)
    m.h = a["dt"]
    m.advance(a["steps"])                  # the same steps in one call: the same state
    np.testing.assert_array_equal(m.x, x)
    nc = int(m.ncon[0])
    i, j = m.ci[:nc], m.cj[:nc]
    dd = m.x[i] - m.x[j]
    dd -= Lb * np.round(dd / Lb)
    np.testing.assert_allclose(np.linalg.norm(dd, axis=1), m.r[i] + m.r[j], rtol=1e-9)


def test_coagulation_box_cli_kill_and_resume_is_bit_for_bit(tmp_path):
    """A criterion run killed (SIGKILL) between checkpoints and resumed with --resume ends with the state
    of the uninterrupted run, bit for bit; a damaged checkpoint is refused with one line."""
    import json
    import shutil
    import tomli_w
    shutil.copy(ROOT / "examples/coag_init.npz", tmp_path / "coag_init.npz")
    path = tmp_path / "coag.toml"
    path.write_text(tomli_w.dumps(coag_scene(steps=120000, checkpoint_every=20000, every=10000)))
    full = run_cli("run", str(path), "--collisions", "criterion", "--out", str(tmp_path / "full"), "--quiet")
    assert full.returncode == 0, full.stderr
    # no collector: the summary line says what grew (as the DEM's does), not a capture efficiency of None
    assert re.search(r"particles in \d+ clusters: .*; merges \d+", full.stdout) and "None" not in full.stdout, \
        full.stdout
    killer = tmp_path / "killer.py"
    killer.write_text(
        "import os, signal, sys\n"
        "import criteria.collisions as C\n"
        "from agglo.cli import main\n"
        "adv = C.CriterionModel.advance\n"
        "def advance(self, n):\n"
        "    adv(self, n)\n"
        "    if self.step > 40:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "C.CriterionModel.advance = advance\n"
        "sys.argv = ['agglo'] + sys.argv[1:]\n"
        "main()\n")
    out = tmp_path / "cut"
    p = subprocess.run([sys.executable, str(killer), "run", str(path), "--collisions", "criterion", "--out",
                        str(out), "--quiet"], capture_output=True, text=True, timeout=900)
    assert p.returncode == -9, p.stderr
    assert (out / "checkpoint.h5").exists() and not (out / "summary.json").exists()
    res = run_cli("run", str(path), "--collisions", "criterion", "--out", str(out), "--quiet", "--resume")
    assert res.returncode == 0, res.stderr
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (tmp_path / "full", out))
    for s in (sa, sb):
        s.pop("wall_time_s")
    assert sa == sb and sa["events"]["merges"] > 0
    import h5py
    with h5py.File(tmp_path / "full" / "timeseries.h5") as fa, h5py.File(out / "timeseries.h5") as fb:
        assert sorted(fa) == sorted(fb)
        for fr in fa:
            for k in ("x", "v", "w", "agglomerate"):
                np.testing.assert_array_equal(fa[fr][k][()], fb[fr][k][()])
    # a flipped byte in the checkpoint: one line, exit 2
    raw = bytearray((out / "checkpoint.h5").read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (out / "checkpoint.h5").write_bytes(bytes(raw))
    bad = run_cli("run", str(path), "--collisions", "criterion", "--out", str(out), "--resume", "--quiet")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "checkpoint" in bad.stderr


def test_agglomerate_rebounds_from_a_wall_as_a_rigid_body():
    """Two spheres merge gently into a doublet, which then hits a tilted plate above the sticking velocity
    with one sphere: the touching sphere's centre leaves with the criterion's outgoing speeds and the
    impulse J at the contact point (K J = dg, K = 1/M - [q]x I^-1 [q + r n]x, worked out here with the
    doublet's inertia computed here) gives the body's velocity V + J/M and angular momentum (q + r n) x J
    about its centre of mass."""
    r0 = 1e-6
    a = 0.2
    nrm = np.array([np.sin(a), np.cos(a), 0.0])
    v = 3 * v0_wall()
    eps = 1e-8
    xs = [np.array([-r0 - eps, 6e-6, 0.0]), np.array([r0 + eps, 6e-6, 0.0])]
    vs = [np.array([0.005, -v, 0.0]), np.array([-0.005, -v, 0.0])]
    sc = scene([{"type": "plane", "point": [0, 0, 0], "normal": nrm.tolist(), "material": "steel"}],
               [{"positions": [x.tolist()], "radius": r0, "velocity": u.tolist(), "material": "ash"}
                for x, u in zip(xs, vs)])
    m = CriterionModel(sc)
    m.h = 4 * eps / 0.01
    m.advance(1)
    assert m.bid[1] == 0 and m.event_counts()["merges"] == 1
    V = m.V[0].copy()
    np.testing.assert_allclose(V, [0, -v, 0], rtol=1e-12, atol=1e-12 * v)
    assert np.abs(m.W[0]).max() * m.h < 1e-9
    dist = m.x @ nrm - r0
    k = int(np.argmin(dist))
    m.h = 1.05 * dist[k] / (-(V @ nrm))
    m.advance(1)
    assert m.event_counts()["rebounds"] == 1 and m.state[0] == 1
    n = -nrm
    vn = V @ n
    stick, vn_out, vt_out = criteria.outcome(vn, np.linalg.norm(V - vn * n), r0, "wall", ash, steel)
    assert not stick
    g1 = -vn_out * n + vt_out * (V - vn * n) / np.linalg.norm(V - vn * n)
    X = m.x.mean(0)                                 # two equal spheres: the centre of mass
    q = m.x[k] - X
    mk = m.m[0]
    M = 2 * mk
    # the doublet's inertia, and the arm, at the touch (the body turned by W dt after it: small)
    t_after = m.h - dist[k] / (-(V @ nrm))
    Wm = m.W[0]
    from scipy.spatial.transform import Rotation
    back = Rotation.from_rotvec(-Wm * t_after).as_matrix()     # undo the (tiny) rotation after the touch
    qt = back @ q
    I = sum(mk * (qq @ qq * np.eye(3) - np.outer(qq, qq)) + sphere_inertia(mk, r0) * np.eye(3) for qq in (qt, -qt))
    arm = qt + r0 * n
    cx = lambda u: np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    K = np.eye(3) / M - cx(qt) @ np.linalg.solve(I, cx(arm))
    J = np.linalg.solve(K, g1 - V)
    np.testing.assert_allclose(m.V[0], V + J / M, rtol=1e-9, atol=1e-9 * v)
    Lm = sum(mk * np.cross(xk - X, vk - m.V[0]) for xk, vk in zip(m.x, m.v)) + 2 * sphere_inertia(mk, r0) * Wm
    np.testing.assert_allclose(Lm, np.cross(arm, J), rtol=1e-6, atol=1e-9 * np.abs(np.cross(arm, J)).max())


@pytest.fixture(scope="module")
def criterion_checkpoint(tmp_path_factory):
    """A short criterion run of the coagulation box with its checkpoint: (scene path, run folder)."""
    import shutil
    import tomli_w
    from agglo.cli import main
    tmp = tmp_path_factory.mktemp("ck")
    shutil.copy(ROOT / "examples/coag_init.npz", tmp / "coag_init.npz")
    path = tmp / "coag.toml"
    path.write_text(tomli_w.dumps(coag_scene(steps=20000, checkpoint_every=10000, every=10000)))
    assert main(["run", str(path), "--collisions", "criterion", "--out", str(tmp / "run"), "--quiet"]) == 0
    return path, tmp / "run"


@pytest.mark.parametrize("edit,needle", [
    (lambda st: st["x"].__setitem__((0, 0), 1e300), "farther outside the domain than 1000 m/s"),
    (lambda st: st["v"].__setitem__((0, 1), 1e300), "a particle moves at 1e+300 m/s, above the 1000 m/s"),
    (lambda st: st["x"].__setitem__((0, 2), np.nan), "x holds NaN or inf"),
    (lambda st: st["head"].__setitem__(0, 10 ** 9), "head holds an index outside [-1, "),
    (lambda st: st["bid"].__setitem__(3, -1), "bid holds an index outside [0, "),
    (lambda st: st["state"].__setitem__(0, 7), "none of the model's five"),
    (lambda st: st["nfree"].__setitem__(0, -1), "counters nfree -1"),
    (lambda st: st["M"].__setitem__(0, 0.0), "no mass"),
    (lambda st: st["_attrs"].update(step=10 ** 9), "step 1000000000 is outside [0, "),
    (lambda st: st["nmem"].__setitem__(0, 5), "a body's member count or mass is not its members'"),
    (lambda st: st["M"].__setitem__(0, st["M"][0] * 1e6), "a body's member count or mass is not its members'"),
    (lambda st: st["counts"].__setitem__(7, st["counts"][7] + 24), "injected, blocked and waiting counts"),
    (lambda st: st["rdep"].__setitem__(0, 1.0), "rdep 1.0 is not the largest deposited radius"),
    (lambda st: st["_attrs"].update(frames="[[0.0]]"), "frame 0 is [0.0], not [time,"),
    (lambda st: st["_attrs"].update(frames="[[0.0"), "frames or frame_sha256 is missing or not JSON"),
    (lambda st: st["_attrs"].update(frames='[[0.0, "../x.vtu"]]'), "frame 0 is [0.0, '../x.vtu']"),
])
def test_a_re_signed_checkpoint_with_an_impossible_state_is_refused(criterion_checkpoint, tmp_path, capsys, edit,
                                                                   needle):
    """The kernel reads the checkpointed arrays unchecked: a checkpoint edited and given a valid checksum must
    still be refused (one line, exit 2) when its state is impossible, before anything runs."""
    import shutil
    from agglo.cli import main
    from agglo.output import read_h5, write_h5
    from agglo.run import checksum
    path, done = criterion_checkpoint
    out = tmp_path / "run"
    shutil.copytree(done, out)
    ck = str(out / "checkpoint.h5")
    d = read_h5(ck)
    edit(d["state"])
    d["state"]["_attrs"].pop("checksum")
    d["state"]["_attrs"]["checksum"] = checksum(d)
    write_h5(ck, d)
    capsys.readouterr()
    assert main(["run", str(path), "--collisions", "criterion", "--out", str(out), "--quiet", "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "state fails its invariants" in err and needle in err, err
