"""Many-body engine: conservation, energy budget, Stokes settling, wall collision against the pair engine,
determinism (on all threads), scenes, VTK read back, bad input, the fractal-dimension fit. Resume after a
kill: tests/test_checkpoint.py."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import agglo
from agglo import walls as W
from agglo.engine import System

REF = agglo.Material()


@pytest.fixture(scope="module")
def coag():
    path = os.path.join(os.path.dirname(__file__), "..", "examples", "coag_init.npz")
    d = np.load(path)
    return d


def box_system(d, dt=1e-9, **kw):
    L = float(d["L"])
    s = System(len(d["radius"]), [REF], [0, 0, 0], [L] * 3, [True] * 3, dt=dt, break_at="pulloff_force", **kw)
    s.add(d["x"], d["v"], d["radius"], d["density"])
    return s


def test_momentum_conserved_and_energy_budget_closes(coag):
    s = box_system(coag)
    p0 = s.momentum()
    s.run(3000)
    assert s.contacts() > 0
    scale = (np.abs(s.v[s.alive]).sum(1) / s.invm[s.alive]).sum()
    assert np.abs(s.momentum() - p0).max() <= 1e-12 * scale
    E = s.energy()
    assert abs(E["closure_error"]) < 6e-4          # 2.5e-4 measured (README: 2.7e-4 on COAG2K at 1 ns)
    s2 = box_system(coag, dt=2.5e-10)
    s2.run(12000)
    E2 = s2.energy()
    assert abs(E2["closure_error"]) < 0.3 * abs(E["closure_error"])      # first order: 1/4 (1/3.84 measured)


def test_busy_flag_is_exactly_the_particles_with_force(coag):
    """The particle pass sends a particle with no bonded pair now and no force before down the drift-only
    path by a one-byte flag (Tallies.busy) instead of its F and T rows: after every advance call the flag must
    be exactly 'F or T is not zero', with both kinds present once contacts formed. A flag left down where F is
    not zero would leave a stale force for the next call's opening kick (this test fails then); one left up
    costs only time (the full path with no force gives the same numbers)."""
    s = box_system(coag)
    for _ in range(6):
        s.run(500)
        a = s.alive
        forced = ((s.F != 0.0) | (s.T != 0.0)).any(1) & a
        assert np.array_equal(s.busy, forced)
    assert s.contacts() > 0 and 0 < int(s.busy.sum()) < int(a.sum())
    # a rebound: the bond breaks, F = T = 0 after it, and the flag must fall with them
    r = 1e-6
    s = System(2, [REF], [-1e-5] * 3, [2e-5] * 3, [False] * 3, dt=1e-11)
    s.add([[-1.05 * r, 0.0, 0.0], [1.05 * r, 0.0, 0.0]], [[10.0, 0.0, 0.0], [-10.0, 0.0, 0.0]], [r, r], 2500.0)
    seen = False
    for _ in range(40):
        s.run(500)
        seen = seen or bool(s.busy.any())
        assert np.array_equal(s.busy, ((s.F != 0.0) | (s.T != 0.0)).any(1))
    assert seen and s.contacts() == 0 and s.v[0, 0] < 0.0 < s.v[1, 0] and not s.busy.any()


def threaded_box(seed=3):
    """More live particles than engine.SERIAL_BELOW (so the kernels really run on all threads): a periodic
    cubic lattice of 2.5 um spheres 20 nm apart with random velocities (sd 0.05 m/s), contacts within
    a few hundred steps."""
    import agglo.engine
    n = int(np.ceil((agglo.engine.SERIAL_BELOW + 1) ** (1 / 3)))
    r, gap = 2.5e-6, 20e-9
    h = 2 * r + gap
    g = (np.arange(n) + 0.5) * h
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    v = np.random.default_rng(seed).normal(0, 0.05, x.shape)
    s = System(len(x), [REF], [0, 0, 0], [n * h] * 3, [True] * 3, dt=1e-9, break_at="pulloff_force")
    s.add(x, v, np.full(len(x), r), REF.rho)
    assert int(s.alive.sum()) > agglo.engine.SERIAL_BELOW
    return s


def max_threads():
    import numba
    n = numba.config.NUMBA_NUM_THREADS
    if n < 2:
        pytest.skip(f"SKIPPED LOUDLY: numba has {n} thread (NUMBA_NUM_THREADS={n}); the thread-count tests need "
                    ">= 2 threads to test anything")
    return n


def test_deterministic_on_all_threads():
    """Two runs on all threads give bit-identical states (no race decides a sum's order)."""
    import numba
    n = max_threads()
    before = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        a, b = threaded_box(), threaded_box()
        a.run(1500)
        b.run(1500)
    finally:
        numba.set_num_threads(before)
    assert a.contacts() > 0
    for k in ("x", "v", "w", "F", "T", "ph", "pg", "work", "totals"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_same_result_for_any_thread_count():
    """Pairs and particles go in fixed blocks and every sum is taken in block order, so one thread and
    all threads give bit-identical states and energy tallies (on a system above the serial threshold)."""
    import numba
    n = max_threads()
    before = numba.get_num_threads()
    runs = []
    try:
        for t in (1, n):
            numba.set_num_threads(t)
            s = threaded_box()
            s.run(1500)
            runs.append(s)
    finally:
        numba.set_num_threads(before)
    a, b = runs
    assert a.contacts() > 0
    for k in ("x", "v", "w", "F", "T", "ph", "pg", "work", "totals"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_settling_at_stokes_cunningham_terminal_velocity():
    r, rho, mu, lam = 1e-6, 2500.0, 1.81e-5, 66e-9
    s = System(1, [REF], [-1e-2] * 3, [1e-2] * 3, [False] * 3, flow="uniform", flow_params=(0, 0, 0),
               gravity=(0, 0, -9.81), gas=(mu, lam, 0.0, 293.15), dt=2e-7)
    s.add([0, 0, 0], [0, 0, 0], r, rho)
    s.run(4000)           # 0.8 ms = 24 relaxation times (transient e^-24)
    kn = lam / r
    cc = 1 + kn * (1.257 + 0.4 * math.exp(-1.1 / kn))
    m = 4 / 3 * math.pi * r ** 3 * rho
    vt = m * 9.81 * cc / (6 * math.pi * mu * r)
    assert -s.v[0, 2] == pytest.approx(vt, rel=1e-6)


@pytest.mark.parametrize("damping_mass", ["effective", "particle"])
def test_particle_on_a_wall_matches_the_pair_engine(damping_mass):
    """The many-body engine's wall rebound equals the pair engine's e_n, under either damping-mass convention
    (in the many-body engine a value of the field's rules, the same kernel for both; the pair engine's own
    parameters: agglo.contact.contact_params). The two conventions give e_n apart by more than the tolerance."""
    r, v = 2.5e-6, 0.3
    pair = agglo.collide(r1=r, r2="wall", v=v, rolling=False, steps_per_period=400, damping_mass=damping_mass)
    s = System(1, [REF], [-1e-4] * 3, [1e-4] * 3, [False] * 3, walls=[W.plane([0, 0, 0], [1, 0, 0])],
               wall_materials=[0], sel=dict(agglo.contact.DEFAULT_SELECTION, rolling="none"), dt=pair.dt / 4,
               damping_mass=damping_mass)
    s.add([r, 0, 0], [-v, 0, 0], r, REF.rho)
    s.run(int(3 * pair.contact_duration_s / s.dt))
    assert s.wh[0, 0, 0] == 0                          # released
    assert s.v[0, 0] / v == pytest.approx(pair.e_n, abs=5e-3)
    other = agglo.collide(r1=r, r2="wall", v=v, rolling=False, steps_per_period=400,
                          damping_mass="particle" if damping_mass == "effective" else "effective")
    assert abs(other.e_n - pair.e_n) > 0.02, (other.e_n, pair.e_n)


def run_cli(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "agglo", *args], capture_output=True, text=True, timeout=timeout)


def small_scene(tmp_path, name, **patch):
    import tomllib
    d = tomllib.load(open(os.path.join("examples", name), "rb"))
    for k, v in patch.items():
        d[k] = v
    import tomli_w
    p = tmp_path / name
    p.write_bytes(tomli_w.dumps(d).encode())
    if "particles" in d and "file" in d["particles"][0]:
        import shutil
        shutil.copy(os.path.join("examples", d["particles"][0]["file"]), tmp_path)
    return str(p)


@pytest.mark.parametrize("name", ["coagulation_box.toml", "plate_deposition.toml", "fibre_deposition.toml"])
def test_example_scenes_run_a_few_steps(tmp_path, name):
    path = small_scene(tmp_path, name, stop={"steps": 400}, output={"every": 200, "contacts": True})
    p = run_cli("run", path, "--out", str(tmp_path / "o"), "--quiet", "--json")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    # no contact forms in these 400 steps: the budget closes to round-off (<= 4e-15 measured)
    assert s["steps"] == 400 and abs(s["energy"]["closure_error"]) < 1e-12
    assert (tmp_path / "o" / "frames.pvd").exists() and (tmp_path / "o" / "summary.json").exists()


def test_vtk_reads_back_with_pyvista(tmp_path):
    from conftest import require_module
    pv = require_module("pyvista", "pip install pyvista")
    path = small_scene(tmp_path, "coagulation_box.toml", stop={"steps": 600}, output={"every": 300, "contacts": True})
    assert run_cli("run", path, "--out", str(tmp_path / "o"), "--quiet").returncode == 0
    m = pv.read(str(tmp_path / "o" / "frame_00002.vtu"))
    assert m.n_points == 400
    for f in ("radius", "velocity", "spin", "agglomerate_id", "coordination", "deposited"):
        assert f in m.point_data
    assert np.allclose(m.point_data["radius"], 2.5e-6)
    series = pv.get_reader(str(tmp_path / "o" / "frames.pvd"))
    assert len(series.time_values) == 3


@pytest.mark.parametrize("patch,needle", [
    ({"scene": {"name": "x", "colour": "red"}}, "scene.colour"),
    ({"domain": {"lo": [0, 0, 0], "hi": [1e-5, 1e-5], "periodic": [True] * 3}}, "domain.hi"),
    ({"particles": [{"positions": [[1e-5, 1e-5, 1e-5]], "radius": -1e-6}]}, "radius"),
    ({"particles": [{"positions": [[1e-5, 1e-5, 1e-5], [1.1e-5, 1e-5, 1e-5]], "radius": 2e-6}]}, "overlaps"),
    ({"particles": [{"positions": [[1.0, 0, 0]], "radius": 1e-6}]}, "outside the domain"),
    ({"stop": {}}, "stop"),
    ({"models": {"rolling": "sticky"}}, "models.rolling"),
])
def test_bad_scene_is_one_line_exit_2_nothing_written(tmp_path, patch, needle):
    path = small_scene(tmp_path, "coagulation_box.toml", **patch)
    out = tmp_path / "o"
    p = run_cli("run", path, "--out", str(out))
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert not out.exists()


def test_box_too_small_for_cutoff(tmp_path):
    path = small_scene(tmp_path, "coagulation_box.toml",
                       domain={"lo": [0, 0, 0], "hi": [8e-6] * 3, "periodic": [True] * 3},
                       particles=[{"positions": [[4e-6, 4e-6, 4e-6]], "radius": 2.5e-6}])
    p = run_cli("run", path, "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "cutoff" in p.stderr


def test_grid_flow_interpolates_linear_fields_exactly():
    from agglo.fluid import flow_grid
    xs = np.linspace(0, 1e-5, 5)
    X, Y, Z = np.meshgrid(xs, xs, xs, indexing="ij")
    u = np.stack([2 * X + 3 * Y, -Z, X - Y + Z], axis=-1)
    fp = np.array([0, 0, 0, xs[1], xs[1], xs[1]])
    out = np.zeros(3)
    for p in ([1.3e-6, 7.1e-6, 4.4e-6], [9.9e-6, 0.1e-6, 5e-6]):
        flow_grid(np.array(p), fp, u, out)
        assert np.allclose(out, [2 * p[0] + 3 * p[1], -p[2], p[0] - p[1] + p[2]], rtol=1e-12, atol=1e-20)


def test_brownian_equipartition():
    """Free sub-micron spheres in still gas reach <m v^2/2> = 3/2 kT per particle (fluctuation-dissipation)."""
    from agglo.fluid import K_B
    n, r, T = 300, 0.1e-6, 300.0
    s = System(n, [REF], [0, 0, 0], [1e-2] * 3, [False] * 3, flow="uniform", flow_params=(0, 0, 0),
               brownian=True, gas=(1.81e-5, 66e-9, 0.0, T), dt=2e-8, seed=5)
    rng = np.random.default_rng(0)
    s.add(rng.uniform(1e-3, 9e-3, (n, 3)), np.zeros((n, 3)), np.full(n, r), 2500.0)
    s.run(400)                              # about 9 relaxation times
    ke = []
    for _ in range(20):
        s.run(100)
        ke.append(0.5 * ((s.v[:n] ** 2).sum(1) / s.invm[:n]).mean())
    assert np.mean(ke) / (1.5 * K_B * T) == pytest.approx(1.0, abs=0.06)


def test_fractal_dimension_recovers_a_known_exponent_with_its_interval():
    """Synthetic ensemble N = 1.3 (R_g/r)^1.8 with 5 % scatter in R_g: the fit's 95 % interval holds 1.8."""
    from agglo.analysis import fractal_dimension
    rng = np.random.default_rng(4)
    N = np.unique(np.geomspace(3, 300, 25).round())
    rg = (N / 1.3) ** (1 / 1.8) * np.exp(rng.normal(0, 0.05, len(N)))
    fd = fractal_dimension(N, rg)
    assert fd["ci95"][0] < 1.8 < fd["ci95"][1] and fd["value"] == pytest.approx(1.8, abs=0.1)
    assert fd["ci95"][1] - fd["ci95"][0] < 0.3


@pytest.mark.parametrize("N,rg,why", [
    ([3, 5, 9], [1.5, 2.0, 3.0], "needs >= 10"),
    ([3, 4, 5, 3, 4, 5, 3, 4, 5, 6], np.linspace(1.5, 2.5, 10), "span less than"),
    (np.geomspace(3, 300, 12).round(), np.geomspace(3, 300, 12).round() ** (1 / 4.5), "outside [1, 3]"),
])
def test_fractal_dimension_not_determined(N, rg, why):
    """Too few agglomerates, too narrow a size range, or an impossible (> 3) exponent: no value, a reason."""
    from agglo.analysis import fractal_dimension
    fd = fractal_dimension(N, rg)
    assert fd["value"] is None and fd["ci95"] is None and why in fd["reason"]


def test_agglomerate_across_a_periodic_face_is_made_whole():
    """A straight chain of 5 touching spheres across the periodic x face has the radius of gyration of the
    same chain in the middle of the box: sqrt(2) x the spacing."""
    from types import SimpleNamespace

    from agglo.analysis import unwrapped
    L, h = 1e-4, 5e-6
    xs = (np.arange(5) - 2) * h
    x = np.zeros((5, 3))
    x[:, 0] = xs % L
    ph = np.zeros((4, 10))
    ph[:, 0] = 1
    s = SimpleNamespace(x=x, periodic=np.array([True, True, True]), pairs=np.array([[0, 1], [1, 2], [2, 3], [3, 4]]),
                        ph=ph, Lb=np.full(3, L), N=5)
    u = unwrapped(s, np.zeros(5, int), [0])
    rg = np.sqrt(((u - u.mean(0)) ** 2).sum(1).mean())
    assert rg == pytest.approx(np.sqrt(2) * h, rel=1e-12)


def test_progress_line_eta_from_the_measured_rate_and_contacts_as_in_the_summary():
    """No ETA before ETA_AFTER_S seconds of measured stepping (the first interval holds the compile); then
    ETA = steps left / measured rate, an upper bound ('<=') when settled/injected may stop earlier; the
    step shown against the run's bound; contacts particle-particle with the wall bonds apart."""
    from types import SimpleNamespace

    from agglo.contact import layout as L
    from agglo.run import ETA_AFTER_S, Runner
    ph = np.zeros((3, L.NH))
    ph[:2, L.H_BOND] = 1
    wh = np.zeros((4, 1, L.NH))
    wh[0, 0, L.H_BOND] = 1
    sysm = SimpleNamespace(step=1000, time=1e-6, alive=np.ones(4, bool), ph=ph, wh=wh)
    scene = SimpleNamespace(stop_settled=False, stop_injected=False)
    me = SimpleNamespace(sysm=sysm, scene=scene, rate_ref=None, total=101000, injected=lambda: 4)
    line = Runner.progress_line(me, 100.0)
    assert "ETA estimating" in line and "step 1000/101000" in line and "contacts 2 (+1 wall)" in line
    sysm.step = 2000
    assert "ETA estimating" in Runner.progress_line(me, 100.0 + 0.5 * ETA_AFTER_S)
    sysm.step = 11000                       # 10000 steps in 10 s: 90000 left -> 90 s
    assert Runner.progress_line(me, 110.0).endswith("ETA 90 s")
    scene.stop_settled = True
    assert Runner.progress_line(me, 110.0).endswith("ETA <= 90 s")
    assert Runner.progress_line(me, 110.0, reason="settled").endswith("stopped by settled")
