"""The LAMMPS export run by the real programs, both generations, 1 and 2 MPI ranks, and imported back.

Peers: LAMMPS 29 Sep 2021 (Debian's ``lammps``: /usr/bin/lmp with Open MPI's mpiexec beside it) and the
current stable (PyPI ``lammps`` + ``mpich``: ``lmp`` and ``mpiexec`` in the Python environment's scripts
folder, user scheme included). Found by their banners, searched beside the Python running the tests, in
its scripts folders and on PATH; ``AGGLO_LMP_2021`` / ``AGGLO_LMP_2025`` name other binaries (the ``mpiexec`` in
the same folder runs them on 2 ranks). A missing peer skips, or fails with ``AGGLO_REQUIRE_PEERS=1``.
"""
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from agglo.cli import main

COAG2K = os.path.join(os.path.dirname(__file__), "data", "scene_coag2k.npz")   # shared/bench's COAG2K
GENS = ("2021", "2025")
DUMP = "dump.agglo"


def _find(gen):
    from coupling.lammps import lammps_version
    import sysconfig
    dirs = [os.path.dirname(sys.executable), sysconfig.get_path("scripts"),
            sysconfig.get_path("scripts", f"{os.name}_user")] + os.environ.get("PATH", "").split(os.pathsep)
    cands = [os.environ.get(f"AGGLO_LMP_{gen}")] + [os.path.join(d, "lmp") for d in dirs if d] + ["/usr/bin/lmp"]
    for c in dict.fromkeys(os.path.realpath(c) for c in cands if c):      # each binary once
        if os.path.isfile(c):
            v = lammps_version(c)
            if v and v[0] == gen:
                return c
    return None


LMP = {g: _find(g) for g in GENS}


def need(gen, ranks=1):
    """(lmp path, launcher argv prefix) of generation gen, or skip/fail."""
    lmp = LMP[gen]
    mpi = os.path.join(os.path.dirname(lmp), "mpiexec") if lmp else None
    missing = None if lmp else f"LAMMPS {gen} (see tests/test_lammps.py)"
    if not missing and ranks > 1 and not os.path.isfile(mpi):
        missing = f"mpiexec beside {lmp}"
    if missing:
        if os.environ.get("AGGLO_REQUIRE_PEERS") == "1":
            pytest.fail(f"peer missing: {missing}")
        pytest.skip(f"peer missing: {missing}")
    return [mpi, "-n", str(ranks), lmp] if ranks > 1 else [lmp]


def run_deck(folder, gen, ranks=1):
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_NUM_THREADS="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    p = subprocess.run(need(gen, ranks) + ["-in", "in.agglo", "-log", "none"], cwd=folder, capture_output=True,
                       text=True, env=env)
    assert p.returncode == 0 and "NATOMS_END" in p.stdout, (p.stdout + p.stderr)[-2500:]
    return p.stdout


def thermo(out):
    """{step: (atoms, ke, contacts)} from the deck's thermo lines (step time atoms ke ncontacts cpu)."""
    rows = {}
    for m in re.finditer(r"(?m)^\s*(\d+)\s+\S+\s+(\d+)\s+(\S+)\s+(\S+)\s+\S+\s*$", out):
        rows[int(m.group(1))] = (int(m.group(2)), float(m.group(3)), float(m.group(4)))
    return rows


def coag_scene(tmp_path, steps=2000):
    from agglo.scene import Scene
    L = float(np.load(COAG2K)["L"])
    return Scene({"scene": {"name": "coag2k", "dt": 1e-9},
                  "domain": {"lo": [0, 0, 0], "hi": [L] * 3, "periodic": [True] * 3},
                  "models": {"rolling": "none", "break_at": "pulloff_force"},
                  "particles": [{"file": os.path.abspath(COAG2K)}], "output": {"every": 100},
                  "stop": {"steps": steps}}, source=str(tmp_path / "coag2k.toml"))


# ---------------------------------------------------------------------- COAG2K against agglo
@pytest.fixture(scope="module")
def agglo_coag(tmp_path_factory):
    """agglo's own run of COAG2K in the LAMMPS-compatible mode: translational KE every 100 steps, contacts."""
    s, _ = coag_scene(tmp_path_factory.mktemp("c")).build()
    ke = []
    for k in range(21):
        if k:
            s.run(100)
        ke.append(0.5 * np.sum(np.sum(s.v ** 2, 1) / s.invm))
    return np.array(ke), s.contacts()


@pytest.fixture(scope="module")
def lmp_coag(tmp_path_factory):
    return {}


@pytest.mark.parametrize("gen,ranks", [("2021", 1), ("2021", 2), ("2025", 1), ("2025", 2)])
def test_coag2k_agrees_with_agglo(gen, ranks, agglo_coag, lmp_coag, tmp_path, capsys):
    """Tolerance: 2021 is agglo's law (tsuji = alpha sqrt(m* k_N)): the KE history agrees to 1e-4
    (measured 2.1e-5: contacts that form a step apart), the KE lost to contacts to 0.3 % of itself (measured
    0.06 %). 2025's viscoelastic damping equals it only at a = a_ref, so the dissipated energy differs: 5e-4
    on the KE history (measured 2.0e-4; COAG2K loses 2 % of its KE to contacts, LAMMPS 2025 1.0 % of that
    less; tolerance 2 %). Ranks: the same run on 1 and 2 ranks agrees to 1e-9 (sum order only)."""
    from coupling.lammps import export
    need(gen, ranks)
    sc = coag_scene(tmp_path)
    out = str(tmp_path / "lmp")
    rep = export(sc, out, version=gen)
    deck = open(os.path.join(out, "in.agglo")).read()
    if gen == "2021":
        assert "jkr 10000000000 0.59999999999999998 0.29999999999999999 0.014999999999999999 damping tsuji" in deck
    else:
        assert "damping viscoelastic" in deck and "damping tsuji" not in deck and "viscoelastic" in rep
    rows = thermo(run_deck(out, gen, ranks))
    ke_l = np.array([rows[k][1] for k in sorted(rows)])
    n_l = int(rows[max(rows)][2])
    ke, n = agglo_coag
    assert len(ke_l) == 21
    rel = np.abs(ke / ke_l - 1).max()
    loss_l, loss = 1 - ke_l[-1] / ke_l[0], 1 - ke[-1] / ke[0]
    with capsys.disabled():
        print(f"\n  COAG2K 2000 steps, LAMMPS {gen} on {ranks} rank(s): KE history max rel. diff {rel:.2e}; KE lost "
              f"{loss:.4%} (agglo) vs {loss_l:.4%} (LAMMPS); contacts {n} vs {n_l}")
    assert rel < (1e-4 if gen == "2021" else 5e-4)
    assert abs(loss - loss_l) < (3e-3 if gen == "2021" else 0.02) * loss_l
    assert abs(n - n_l) <= max(2, 0.1 * n_l)
    prev = lmp_coag.get(gen)
    if prev is not None:
        assert np.abs(ke_l / prev - 1).max() < 1e-9
    lmp_coag[gen] = ke_l


# ---------------------------------------------------------------------- the damping mapping
def test_damping_mapping_restitution_table(tmp_path, capsys):
    """Head-on reference pair (REF, break at the force minimum, no rolling/twisting): e_n of agglo's pair
    engine, LAMMPS 2021 (tsuji: the same law; measured within 2e-4) and LAMMPS 2025 (viscoelastic, eta matched
    at a_ref = max(a0, 0.7 a_Hertz(v)) for the scene's impact speed v; measured within 0.024)."""
    import agglo
    from agglo.scene import Scene
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    for g in GENS:
        need(g)
    r = 2.5e-6
    table = []
    for v in (0.2, 0.5, 1.0, 2.0):
        en = {"agglo": agglo.collide(v=v, theta=0, break_at="pulloff_force", rolling=False, twisting=False).e_n}
        for g in GENS:
            gap = 2e-9
            sc = Scene({"scene": {"name": "pair", "dt": 2e-11},
                        "domain": {"lo": [-1e-5] * 3, "hi": [1e-5] * 3, "outflow": False},
                        "models": {"rolling": "none", "twisting": "none", "break_at": "pulloff_force"},
                        "particles": [{"positions": [[-r - gap / 2, 0, 0], [r + gap / 2, 0, 0]], "radius": r,
                                       "velocity": [[v / 2, 0, 0], [-v / 2, 0, 0]]}],
                        "output": {"every": 20000}, "stop": {"steps": 20000}}, source=str(tmp_path / "p.toml"))
            out = str(tmp_path / f"{g}_{v}")
            export(sc, out, version=g)
            run_deck(out, g)
            last = read_dump(os.path.join(out, "dump.agglo"))[-1][1]
            en[g] = float(last["vx"][1] - last["vx"][0]) / v
        table.append((v, en))
    with capsys.disabled():
        print("\n  head-on e_n (REF pair):  v   agglo   LAMMPS 2021 (tsuji)   LAMMPS 2025 (viscoelastic at a_ref(v))")
        for v, en in table:
            print(f"    {v:4.1f}  {en['agglo']:.4f}  {en['2021']:.4f}  {en['2025']:.4f}")
    for v, en in table:
        assert abs(en["2021"] - en["agglo"]) < 5e-3          # the same law, different integrators
        assert abs(en["2025"] - en["agglo"]) < 0.03          # the mapping's error (printed above)


# ---------------------------------------------------------------------- drag in the analytic flows
MU, MFP, RP, RHO = 1.81e-5, 66e-9, 1e-6, 2500.0


def tau():
    """Stokes-Cunningham relaxation time m C_c/(6 pi mu r), written out here (Davies constants)."""
    kn = MFP / RP
    cc = 1 + kn * (1.257 + 0.4 * math.exp(-1.1 / kn))
    return 4 / 3 * math.pi * RP ** 3 * RHO * cc / (6 * math.pi * MU * RP)


FLOWS = {   # fluid table, release point, u(x) written independently of agglo.fluid
    "uniform": ({"flow": "uniform", "velocity": [0.3, -0.1, 0.05]}, [0, 0, 0], lambda x: np.array([0.3, -0.1, 0.05])),
    "shear": ({"flow": "shear", "rate": 2e4, "gradient_axis": "y", "flow_axis": "x"}, [0, 1e-5, 0],
              lambda x: np.array([2e4 * x[1], 0, 0])),
    "stagnation": ({"flow": "stagnation", "strain_rate": 2e4, "normal_axis": "y", "tangential_axis": "x",
                    "wall_position": 0.0, "origin": 0.0}, [5e-6, 2e-5, 0],
                   lambda x: np.array([2e4 * x[0], -2e4 * x[1], 0])),
    "cylinder": ({"flow": "cylinder", "velocity": 0.5, "radius": 5e-6, "center": [0.0, 0.0]}, [-1.2e-5, 3e-6, 0],
                 lambda x: 0.5 * np.array([1 - 25e-12 * (x[0] ** 2 - x[1] ** 2) / (x[0] ** 2 + x[1] ** 2) ** 2,
                                           -2 * 25e-12 * x[0] * x[1] / (x[0] ** 2 + x[1] ** 2) ** 2, 0])),
}


def reference_velocity(kind, t):
    """Closed form where the ODE is linear (uniform, shear at fixed y: v = u (1 - exp(-t/tau)); stagnation:
    the matrix exponential of the linear system), else a DOP853 integration of dv/dt = (u(x) - v)/tau."""
    fl, x0, u = FLOWS[kind]
    T = tau()
    if kind in ("uniform", "shear"):
        return u(np.array(x0, float)) * (1 - math.exp(-t / T))
    if kind == "stagnation":
        from scipy.linalg import expm
        out = np.zeros(3)
        for ax, a in ((0, 2e4), (1, -2e4)):     # x'' = (a x - x')/tau, x(0) = x0, x'(0) = 0
            out[ax] = (expm(np.array([[0, 1], [a / T, -1 / T]]) * t) @ [x0[ax], 0.0])[1]
        return out
    from scipy.integrate import solve_ivp
    sol = solve_ivp(lambda _, s: np.concatenate([s[3:], (u(s[:3]) - s[3:]) / T]), (0, t),
                    np.concatenate([x0, np.zeros(3)]), method="DOP853", rtol=1e-11, atol=1e-16)
    return sol.y[3:, -1]


def drag_scene(kind, tmp_path, steps, dt):
    from agglo.scene import Scene
    fl = dict(FLOWS[kind][0], viscosity=MU, mean_free_path=MFP)
    return Scene({"scene": {"name": f"drag_{kind}", "dt": dt},
                  "domain": {"lo": [-4e-5] * 3, "hi": [4e-5] * 3, "outflow": False},
                  "materials": [{"name": "p", "rho": RHO}],
                  "models": {"damping": "none", "sliding": "none", "rolling": "none", "twisting": "none"},
                  "particles": [{"positions": [FLOWS[kind][1]], "radius": RP}], "fluid": fl,
                  "output": {"every": steps}, "stop": {"steps": steps}}, source=str(tmp_path / "d.toml"))


@pytest.mark.parametrize("kind", list(FLOWS))
def test_drag_relaxation_in_each_flow(kind, tmp_path, capsys):
    """One particle released at rest relaxes to the flow at the Stokes-Cunningham rate, in agglo and in
    LAMMPS (each generation), against the closed form (dt = tau/400, one relaxation time). LAMMPS applies the
    drag with its half-step velocity, an O(dt/tau) error: measured 6-8e-4 of the velocity, tolerance 2e-3;
    agglo's drag: measured 2e-6, tolerance 1e-4. (No contact models: one particle, and a small kernel.)"""
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    T = tau()
    dt = T / 400
    steps = 400
    ref = reference_velocity(kind, steps * dt)
    scale = np.linalg.norm(ref)
    sc = drag_scene(kind, tmp_path, steps, dt)
    s, _ = sc.build()
    s.run(steps)
    got = {"agglo": s.v[0].copy()}
    for g in GENS:
        if LMP[g] is None:
            continue
        out = str(tmp_path / g)
        export(sc, out, version=g)
        run_deck(out, g)
        d = read_dump(os.path.join(out, "dump.agglo"))[-1][1]
        got[g] = np.array([d["vx"][0], d["vy"][0], d["vz"][0]])
    with capsys.disabled():
        print(f"\n  drag, {kind} flow, t = tau = {T:.3e} s: closed form {ref}; " +
              "; ".join(f"{k} rel. err {np.linalg.norm(v - ref) / scale:.2e}" for k, v in got.items()))
    for k, v in got.items():
        assert np.linalg.norm(v - ref) < (1e-4 if k == "agglo" else 2e-3) * scale, k
    for g in GENS:
        need(g)


# ---------------------------------------------------------------------- variants that used to fail
@pytest.mark.parametrize("gen", GENS)
def test_damping_none_and_outflow_variants_run(gen, tmp_path):
    from agglo.scene import Scene
    from coupling.lammps import export
    need(gen)
    base = {"scene": {"name": "v", "dt": 1e-9}, "domain": {"lo": [0, 0, 0], "hi": [2e-5] * 3},
            "particles": [{"positions": [[1e-5, 1e-5, 1e-5], [1.23e-5, 1e-5, 1e-5], [1.9e-5, 5e-6, 5e-6]],
                           "radius": 1e-6, "velocity": [[0, 0, 0], [-0.2, 0, 0], [5.0, 0, 0]]}],
            "output": {"every": 1000}, "stop": {"steps": 3000}}
    for name, models, dom, atoms in (("none", {"damping": "none"}, {}, 2), ("outflow_false", {}, {"outflow": False}, 3)):
        d = dict(base, models=models, domain=dict(base["domain"], **dom))
        out = str(tmp_path / name)
        rep = export(Scene(d, source=str(tmp_path / "v.toml")), out, version=gen)
        assert "none" in rep.split("not exported:")[1]
        deck = open(os.path.join(out, "in.agglo")).read()
        if name == "none":
            assert "jkr 10000000000 0 0.29999999999999999" in deck and "damping tsuji" not in deck
        txt = run_deck(out, gen)
        # the fast particle leaves through x = 2e-5 by step 1000: dropped with outflow, kept without
        assert int(re.search(r"NATOMS_END (\d+)", txt).group(1)) == atoms, name
        assert "m m m" in deck if name == "outflow_false" else "boundary        f f f" in deck


# ---------------------------------------------------------------------- back into agglo
def test_import_round_trip(tmp_path, capsys):
    """COAG2K (400 steps) run by LAMMPS 2025 on 2 ranks, imported: frames, timeseries and summary as an agglo
    run; the contact count equals LAMMPS's own compute contact/atom; agglo export openfoam takes it."""
    from agglo.output import read_h5
    from coupling.lammps import export
    need("2025", 2)
    out = str(tmp_path / "lmp")
    export(coag_scene(tmp_path, steps=400), out, version="2025")
    rows = thermo(run_deck(out, "2025", 2))
    run = str(tmp_path / "run")
    assert main(["import", "lammps", out, "--out", run]) == 0
    import json
    s = json.load(open(os.path.join(run, "summary.json")))
    assert s["contacts"] == int(rows[400][2])
    sizes = s["agglomerate_size_distribution"]
    assert sum(int(k) * v for k, v in sizes.items()) == s["particles_alive"] == 2000
    assert sum((int(k) - 1) * v for k, v in sizes.items()) <= s["contacts"]      # a tree needs n-1 bonds
    h = read_h5(os.path.join(run, "timeseries.h5"))
    assert len(h) == 5 and os.path.isfile(os.path.join(run, "frames.pvd"))
    last = h["frame_00004"]
    z = np.load(COAG2K)
    assert last["_attrs"]["step"] == 400
    np.testing.assert_allclose(np.sort(last["r"]), np.sort(z["radius"]), rtol=1e-15)
    ke = 0.5 * np.sum(np.sum(last["v"] ** 2, 1) * 4 / 3 * np.pi * last["r"] ** 3 * last["rho"])
    np.testing.assert_allclose(ke, rows[400][1], rtol=1e-9)
    assert os.path.getsize(os.path.join(run, "deposit.png")) > 0
    assert main(["export", "openfoam", run, "--case", str(tmp_path / "view"), "--cloud", "demCloud", "--view"]) == 0
    capsys.readouterr()
    _bad(["import", "lammps", out, "--out", run], capsys, "already holds a run")


def test_import_takes_only_the_complete_last_run_of_the_deck_exported_there(tmp_path, capsys):
    """The dump is appended to: a deck run twice imports its last run; a folder exported again after the run
    (another scene), or a run stopped early, is refused in one line instead of being read as this deck's run
    (which gave negative escaped counts and the old scene's steps)."""
    import json
    from coupling.lammps import export
    need("2021")
    out = str(tmp_path / "lmp")
    export(coag_scene(tmp_path, steps=200), out, version="2021")
    run_deck(out, "2021")
    run_deck(out, "2021")                         # the same deck again: its dump now holds two runs
    assert main(["import", "lammps", out, "--out", str(tmp_path / "twice")]) == 0
    s = json.load(open(tmp_path / "twice" / "summary.json"))
    assert s["steps"] == 200 and s["escaped"] == 0 and s["particles_alive"] == 2000
    export(coag_scene(tmp_path, steps=100), out, version="2021")     # exported again, not run
    capsys.readouterr()
    _bad(["import", "lammps", out, "--out", str(tmp_path / "r1")], capsys, "from another deck than the one exported")
    with open(os.path.join(out, DUMP)) as f:          # a run that stopped early: the last frame is not step 100
        text = f.read()
    run_deck(out, "2021")
    with open(os.path.join(out, DUMP), "w") as f:
        f.write(text + text[:text.index("ITEM: TIMESTEP", 10)])
    _bad(["import", "lammps", out, "--out", str(tmp_path / "r2")], capsys,
         r"holds the steps 0\.\.0 \(1 frames\), the deck writes 0\.\.100 every 100 \(2 frames\); step 100 is missing")
    run_deck(out, "2021")                         # whole again; then a NaN radius, or a frame cut out of the middle
    with open(os.path.join(out, DUMP)) as f:
        text = f.read()
    last = text.rindex("ITEM: TIMESTEP\n0\n")
    head, body = text[:last], text[last:]
    rows = body.split("\n")
    k = next(i for i, ln in enumerate(rows) if ln.startswith("ITEM: ATOMS")) + 1
    cols = rows[k].split()
    cols[2] = "nan"
    with open(os.path.join(out, DUMP), "w") as f:
        f.write(head + "\n".join(rows[:k] + [" ".join(cols)] + rows[k + 1:]))
    _bad(["import", "lammps", out, "--out", str(tmp_path / "r3")], capsys, r"at step 0 holds NaN or inf: damaged")
    with open(os.path.join(out, "agglo_export.json"), "w") as f:
        f.write("{}")
    _bad(["import", "lammps", out, "--out", str(tmp_path / "r4")], capsys,
         r"agglo_export.json or dump.agglo is damaged")
    with open(os.path.join(out, "agglo_export.json"), "w") as f:
        f.write("[1, 2]")                           # JSON, but not the export's object
    _bad(["import", "lammps", out, "--out", str(tmp_path / "r5")], capsys,
         r"agglo_export.json or dump.agglo is damaged \(KeyError")
    assert not any((tmp_path / f"r{k}").exists() for k in range(1, 6))


def _without_last_column(text):
    """A dump with its last column (omegaz) left out of every frame: of the ATOMS header and the atom rows."""
    out, atoms = [], False
    for ln in text.split("\n"):
        atoms = ln.startswith("ITEM: ATOMS") or (atoms and not ln.startswith("ITEM:"))
        out.append(ln.rsplit(" ", 1)[0] if atoms and ln else ln)
    return "\n".join(out)


def test_import_refuses_a_dump_that_is_not_this_decks(tmp_path, capsys):
    """A dump whose NUMBER OF ATOMS is below its rows (the rows beyond were skipped: atoms dropped silently),
    one with an atom type the deck does not have (type 0 took the last material), one without a column
    (a KeyError), and the dump of another scene copied in without its deck id (read as this deck's run) are
    each refused in one line, with nothing written."""
    from agglo.scene import Scene
    from coupling.lammps import export
    need("2021")
    base = {"scene": {"name": "a", "dt": 1e-9}, "domain": {"lo": [0, 0, 0], "hi": [2e-5] * 3},
            "particles": [{"positions": [[1e-5, 1e-5, 1e-5], [1.3e-5, 1e-5, 1e-5]], "radius": 1e-6,
                           "velocity": [[0, 0, 0], [-0.2, 0, 0]]}],
            "output": {"every": 100}, "stop": {"steps": 200}}
    other = dict(base, particles=[{"positions": [[5e-6, 5e-6, 5e-6], [1.5e-5, 5e-6, 5e-6]], "radius": 2e-6}])
    decks = {}
    for name, d in (("a", base), ("b", other)):
        decks[name] = str(tmp_path / name)
        export(Scene(d, source=str(tmp_path / f"{name}.toml")), decks[name], version="2021")
        run_deck(decks[name], "2021")
    dump = os.path.join(decks["a"], DUMP)
    good = open(dump).read()
    assert main(["import", "lammps", decks["a"], "--out", str(tmp_path / "ok")]) == 0
    rows = good.split("\n")
    atoms = [i for i, ln in enumerate(rows) if ln.startswith("ITEM: ATOMS")]
    typed = list(rows)
    t = typed[atoms[0] + 1].split()
    t[1] = "0"
    typed[atoms[0] + 1] = " ".join(t)
    cases = [(good.replace("ITEM: NUMBER OF ATOMS\n2\n", "ITEM: NUMBER OF ATOMS\n1\n"),
              r"line \d+ is not the start of a frame"),
             ("\n".join(typed), r"atom types outside the deck's 1\.\.1"),
             (_without_last_column(good), r"missing column\(s\) \['omegaz'\]"),
             (open(os.path.join(decks["b"], DUMP)).read(), r"atom 1 of scene.data differs in type, radius or position")]
    capsys.readouterr()
    for k, (text, pattern) in enumerate(cases):
        with open(dump, "w") as f:
            f.write(text)
        _bad(["import", "lammps", decks["a"], "--out", str(tmp_path / f"r{k}")], capsys, pattern)
        assert not (tmp_path / f"r{k}").exists()


def test_plate_scene_on_two_ranks_imported(tmp_path, capsys):
    """The plate scene (stagnation flow, gravity, source, adhesive steel wall), shortened, on 2 ranks of the
    current LAMMPS, imported: particles enter from the source at its rate, none escapes in this short run
    (the flow carries them about 4 um towards the plate), and none moves faster than the flow anywhere in the
    domain (0.78 m/s at its corners): sources that placed spheres into each other shot them out at up to
    11 m/s and lost half of them through the sides."""
    import tomllib
    from agglo.scene import Scene
    from coupling.lammps import export
    need("2025", 2)
    with open("examples/plate_deposition.toml", "rb") as f:
        d = tomllib.load(f)
    d["stop"] = {"time": 1e-5, "injected": True}
    d["output"] = {"every": 10000}
    out = str(tmp_path / "plate")
    rep = export(Scene(d, source=os.path.abspath("examples/plate_deposition.toml")), out, version="2025")
    assert "stop.settled / stop.injected" in rep and "source" in rep
    run_deck(out, "2025", 2)
    run = str(tmp_path / "run")
    assert main(["import", "lammps", out, "--out", run]) == 0
    import json
    s = json.load(open(os.path.join(run, "summary.json")))
    src = d["sources"][0]
    n_in = min(src["count"], int(src["rate"] * 1e-5))    # rate x time, entering at the 200-step checks
    assert abs(s["particles_injected"] - n_in) <= 1
    # the plate is open along x (outflow): every injected particle is alive or counted as escaped
    assert s["particles_alive"] + s["escaped"] == s["particles_injected"]
    from agglo.output import read_h5
    h = read_h5(os.path.join(run, "timeseries.h5"))
    assert s["escaped"] == 0
    assert max(float(np.linalg.norm(fr["v"], axis=1).max()) for fr in h.values()) < 0.8
    assert os.path.getsize(os.path.join(run, "deposit.png")) > 0
    capsys.readouterr()


# ---------------------------------------------------------------------- refusals
def _bad(argv, capsys, pattern):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agglo: error:"), err
    assert re.search(pattern, err[0]), err[0]


def test_refusals(tmp_path, capsys):
    z = tmp_path / "grid.npz"
    np.savez(z, origin=[0, 0, 0], spacing=[1e-6] * 3, u=np.zeros((2, 2, 2, 3)))
    text = open("examples/plate_deposition.toml").read()
    (tmp_path / "plate.toml").write_text(text)
    grid = text.replace('flow = "stagnation"', 'flow = "grid"\nfile = "grid.npz"')
    grid = re.sub(r"(?m)^(strain_rate|normal_axis|tangential_axis|wall_position|origin) =.*$", "", grid)
    (tmp_path / "grid.toml").write_text(grid)
    _bad(["export", "lammps", str(tmp_path / "grid.toml"), "--out", str(tmp_path / "g")], capsys, "gridded flow")
    _bad(["export", "lammps", str(tmp_path / "plate.toml"), "--out", str(tmp_path / "p"), "--lammps-version", "2021"],
         capsys, r"walls with adhesion \(gamma > 0\) on LAMMPS 2021")
    assert not (tmp_path / "g").exists() and not (tmp_path / "p").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    _bad(["import", "lammps", str(empty), "--out", str(tmp_path / "r")], capsys, "not a folder written by")
    _bad(["import", "lammps", str(empty)], capsys, "needs --out")
    assert not (tmp_path / "r").exists() and os.listdir(empty) == []


def test_lammps_2021_jkr_wall_gives_nan(tmp_path):
    """Why 2021 adhesive walls are refused: one sphere at 1 m/s onto fix wall/gran jkr gives NaN in 2021
    (and a rebound in 2025)."""
    from agglo.scene import Scene
    from coupling.lammps import export
    need("2021")
    sc = Scene({"scene": {"name": "w", "dt": 1e-10}, "domain": {"lo": [-1e-5, -1e-6, -1e-5], "hi": [1e-5, 2e-5, 1e-5],
                                                             "periodic": [True, False, True]},
                "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]}],
                "particles": [{"positions": [[0, 2e-6, 0]], "radius": 1e-6, "velocity": [0, -1.0, 0]}],
                "output": {"every": 20000}, "stop": {"steps": 40000}}, source=str(tmp_path / "w.toml"))
    out = str(tmp_path / "w")
    export(sc, out, version="2025")
    deck = open(os.path.join(out, "in.agglo")).read()
    jkr = re.search(r"wall/gran granular (jkr \S+) \S+ (.*) yplane 0 NULL", deck)
    tsuji = deck.replace(jkr.group(0), f"wall/gran granular {jkr.group(1)} 0.6 {jkr.group(2)} yplane 0 NULL")
    open(os.path.join(out, "in.agglo"), "w").write(tsuji.replace("damping viscoelastic", "damping tsuji"))
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([LMP["2021"], "-in", "in.agglo", "-log", "none"], cwd=out, capture_output=True, text=True,
                       env=env)
    assert "Non-numeric atom coords" in p.stdout + p.stderr or "nan" in p.stdout.lower()


# ---------------------------------------------------------------------- Brownian force
@pytest.mark.parametrize("gen,ranks", [("2021", 1), ("2025", 2)])
def test_brownian_equipartition_in_lammps(gen, ranks, tmp_path, capsys):
    """The exported Brownian force (fix addforce of sqrt(2 k T zeta/dt) normal(0,1)) with the exported drag
    gives free 0.1 um spheres <m v^2/2> = 3/2 k T, as agglo's (tests/test_many.py::test_brownian_equipartition,
    the same scene): 300 spheres x 20 frames, statistical error 1 %, O(dt/tau) = 3 % bias; tolerance 6 %."""
    from agglo.fluid import K_B
    from agglo.scene import Scene
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    need(gen, ranks)
    n, r, T = 300, 0.1e-6, 300.0
    x = np.random.default_rng(0).uniform(1e-3, 9e-3, (n, 3))
    sc = Scene({"scene": {"name": "brown", "dt": 2e-8, "seed": 5},
                "domain": {"lo": [0, 0, 0], "hi": [1e-2] * 3, "outflow": False},
                "particles": [{"positions": x.tolist(), "radius": r}],
                "fluid": {"flow": "uniform", "velocity": [0, 0, 0], "brownian": True, "temperature": T,
                          "density": 0.0},
                "output": {"every": 100}, "stop": {"steps": 2400}}, source=str(tmp_path / "b.toml"))
    out = str(tmp_path / "b")
    rep = export(sc, out, version=gen)
    assert "Brownian" in rep and "normal(0,1," in open(os.path.join(out, "in.agglo")).read()
    run_deck(out, gen, ranks)
    ke = [0.5 * np.mean(d["mass"] * (d["vx"] ** 2 + d["vy"] ** 2 + d["vz"] ** 2))
          for st, d in read_dump(os.path.join(out, "dump.agglo")) if st >= 500]
    ratio = np.mean(ke) / (1.5 * K_B * T)
    with capsys.disabled():
        print(f"\n  Brownian, LAMMPS {gen} on {ranks} rank(s): <m v^2/2>/(3/2 kT) = {ratio:.4f} ({len(ke)} frames)")
    assert ratio == pytest.approx(1.0, abs=0.06)


def benchmark(name):
    """A module of benchmarks/ (the single-impact and fibre comparisons live there, with their commands)."""
    import importlib
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "benchmarks"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.pop(0)


def _one_impact(tmp_path, name, v, theta, gen, damping=True, wall="plane", rolling=True):
    W = benchmark("lammps_wall_impacts")
    folder = tmp_path / name
    folder.mkdir()
    need(gen)
    return W.impact_lammps(str(folder), LMP[gen], gen, v, theta, wall, damping, rolling)


def _agglo_impact(v, theta, damping=True, rolling=True):
    return benchmark("lammps_wall_impacts").impact_agglo(v, theta, damping, rolling)


def test_wall_impacts_exact_on_2021(tmp_path, capsys):
    """The wall model where an exact mapping exists: LAMMPS 2021 (tsuji = agglo's damping law, break at the force
    minimum = agglo's break_at "pulloff_force") with the wall as a 1 mm steel sphere. A 1 um sphere of the plate
    scene head-on and at 45 degrees, both sides of V_CN (0.246 m/s): the same outcome, e_n within 0.01 and e_t
    within 0.02. Rolling and twisting off in both: LAMMPS mixes the sphere's rolling coefficients (written for
    its own 1 mm radius) geometrically, 550 times agglo's wall damper, which makes the run unstable."""
    need("2021")
    rows = []
    for v, th in ((0.2, 0), (0.3, 0), (1.0, 0), (0.3, 45), (1.0, 45)):
        a = _agglo_impact(v, th, rolling=False)
        b = _one_impact(tmp_path, f"s{v}_{th}", v, th, "2021", wall="sphere", rolling=False)
        rows.append((v, th, a, b))
    with capsys.disabled():
        print("\n  1 um on steel, agglo (break at F_min) vs LAMMPS 2021 (wall as a 1 mm sphere): " + "; ".join(
            f"{v} m/s {th} deg e_n {a[0]:.4f}/{b[0]:.4f} e_t {a[1] if a[1] is None else round(a[1], 4)}/"
            f"{b[1] if b[1] is None else round(b[1], 4)}" for v, th, a, b in rows))
    for v, th, a, b in rows:
        assert a[2] == b[2], (v, th, a, b)
        assert abs(a[0] - b[0]) < 0.01, (v, th, a, b)
        if th and not a[2]:
            assert abs(a[1] - b[1]) < 0.02, (v, th, a, b)


def test_wall_impacts_2025(tmp_path, capsys):
    """LAMMPS 2025's exported wall (fix wall/gran yplane) against agglo (break at the force minimum): undamped, the
    JKR hysteresis alone, e_n within 0.005 (measured 0.9585 against 0.9590 at 0.3 m/s); damped (viscoelastic matched
    at a0): within 0.03 near the sticking speed, lower above (measured 0.300/0.313 at 0.3 m/s, 0.564/0.607 at 1 m/s),
    the same outcome at 45 degrees. And why the exporter avoids fix wall/gran/region: there the undamped sphere
    leaves with all its energy (e_n 1.000; LAMMPS 2025 lets go where the surfaces part)."""
    need("2025")
    rows = []
    for v, th, damp in ((0.3, 0, False), (1.0, 0, False), (0.3, 0, True), (0.5, 0, True), (1.0, 0, True),
                        (0.3, 45, True), (1.0, 45, True)):
        rows.append((v, th, damp, _agglo_impact(v, th, damp), _one_impact(tmp_path, f"p{v}{th}{damp}", v, th, "2025",
                                                                            damping=damp)))
    reg = _one_impact(tmp_path, "region", 0.3, 0, "2025", damping=False, wall="region")
    with capsys.disabled():
        print("\n  1 um on steel, agglo vs LAMMPS 2025 fix wall/gran: " + "; ".join(
            f"{v} m/s {th} deg{'' if d else ' undamped'} e_n {a[0]:.4f}/{b[0]:.4f}" for v, th, d, a, b in rows)
            + f"; fix wall/gran/region undamped 0.3 m/s e_n {reg[0]:.4f}")
    for v, th, damp, a, b in rows:
        assert a[2] == b[2], (v, th, a, b)
        if not damp:
            assert abs(a[0] - b[0]) < 0.005, (v, a, b)
        elif not a[2]:
            assert -0.06 < b[0] - a[0] < (0.03 if v <= 0.5 else 0.0), (v, th, a, b)
    assert reg[0] > 0.99 > rows[0][3][0] + 0.02


# ---------------------------------------------------------------------- the fibre scene, both codes
def test_fibre_cylinder_impacts_lose_hysteresis_in_lammps_2025(tmp_path, capsys):
    """Why the fibre scene cannot agree: one 0.8 um ash sphere head-on at the fibre (5 um ash cylinder, break at
    the force minimum), agglo's many-body engine against the exported deck (fix wall/gran/region cylinder) on
    LAMMPS 2025. Undamped, agglo keeps JKR's hysteresis loss (e_n 0.954 measured) and LAMMPS none (1.004: the
    region fix lets go at zero overlap); damped, at 0.22 m/s agglo sticks and LAMMPS rebounds (e_n 0.27). The
    same impact on the plane tangent to the fibre (fix wall/gran xplane) agrees undamped within 0.005."""
    need("2025")
    W = benchmark("lammps_wall_impacts")
    res = {}
    for key, v, damp, wall in (("cyl0", 0.3, False, "cylinder"), ("cyl", 0.22, True, "cylinder"),
                               ("pl0", 0.3, False, "plane")):
        f = tmp_path / key
        f.mkdir()
        res[key] = (W.fibre_impact_agglo(str(f), v, damping=damp, wall=wall),
                    W.fibre_impact_lammps(str(f), LMP["2025"], v, damping=damp, wall=wall))
    with capsys.disabled():
        print("\n  0.8 um ash onto the fibre, agglo/LAMMPS 2025: " + "; ".join(
            f"{k} e_n {a[0]:.4f}/{b[0]:.4f} stuck {a[1]}/{b[1]}" for k, (a, b) in res.items()))
    (a0, b0), (a1, b1), (a2, b2) = res["cyl0"], res["cyl"], res["pl0"]
    assert not a0[1] and not b0[1] and a0[0] < 0.97 and b0[0] > 0.99
    assert a1[1] and not b1[1] and b1[0] > 0.1
    assert abs(a2[0] - b2[0]) < 0.005 and a2[0] < 0.97


def test_fibre_cylinder_impacts_agree_with_region_walls_lammps2025(tmp_path, capsys):
    """With [models] region_walls = "lammps2025" agglo lets go of the fibre at zero overlap, as LAMMPS 2025's fix
    wall/gran/region: one 0.8 um ash sphere head-on at the fibre, agglo's many-body engine against the exported
    deck. Head-on sticking speeds (bisection in [0.1, 0.4] m/s, 6 halvings: brackets of 0.0047 m/s) within
    0.012 m/s of each other (measured bracket midpoints 0.1820 against 0.1914), where with the option off
    agglo's lies above LAMMPS's by more than 0.04 (measured 0.2523 against 0.1914; on the plane, which keeps the
    hysteresis in both, docs/reports/lammps_fibre.txt's table agrees within one 0.009 bracket); damped e_n at
    0.25-1 m/s with the plane's tolerance, -0.06 < LAMMPS - agglo < 0.03 (the damper matched at a0: LAMMPS
    more damped above; measured 0.384/0.353, 0.436/0.433, 0.548/0.537, 0.617/0.577); undamped at 0.3 m/s both let go with no hysteresis loss, e_n within 0.015
    (1.013/1.004; agglo's default keeps 0.954)."""
    need("2025")
    W = benchmark("lammps_wall_impacts")
    lmp = LMP["2025"]
    on = W.fibre_sticking_speeds(str(tmp_path), lmp, region_walls="lammps2025")
    off = W.fibre_sticking_speeds(str(tmp_path), lmp)
    rows = []
    for v, damp in ((0.3, False), (0.25, True), (0.3, True), (0.5, True), (1.0, True)):
        f = tmp_path / f"v{v}{damp}"
        f.mkdir()
        rows.append((v, damp, W.fibre_impact_agglo(str(f), v, damping=damp, region_walls="lammps2025"),
                     W.fibre_impact_lammps(str(f), lmp, v, damping=damp, region_walls="lammps2025")))
    mid = lambda b: 0.5 * (b[0] + b[1])
    with capsys.disabled():
        print(f"\n  0.8 um ash onto the fibre, region_walls lammps2025, agglo/LAMMPS 2025: sticking speed "
              f"{mid(on[0]):.4f}/{mid(on[1]):.4f} m/s (option off: agglo {mid(off[0]):.4f}); " + "; ".join(
                  f"{v} m/s{'' if d else ' undamped'} e_n {a[0]:.4f}/{b[0]:.4f}" for v, d, a, b in rows))
    assert abs(mid(on[0]) - mid(on[1])) < 0.012, on
    assert mid(off[0]) - mid(off[1]) > 0.04, off
    for v, damp, a, b in rows:
        assert not a[1] and not b[1], (v, damp, a, b)
        if damp:
            assert -0.06 < b[0] - a[0] < 0.03, (v, a, b)
        else:
            assert abs(a[0] - b[0]) < 0.015 and min(a[0], b[0]) > 0.99, (a, b)


def test_region_walls_key_turns_the_warning_into_a_match(tmp_path):
    """The exporter on the fibre impact scene: LAMMPS 2025 with region_walls = "agglo" puts the region-wall
    WARNING first among the differences; with "lammps2025" a matched statement instead, and the deck's
    commands are the same (comments and the export's id apart); LAMMPS 2021 refuses the adhesive fibre either way."""
    from coupling.lammps import export
    from agglo.errors import InputError
    W = benchmark("lammps_wall_impacts")
    decks = {}
    for rw in ("agglo", "lammps2025"):
        out = tmp_path / rw
        export(W.fibre_impact_scene(0.3, source=str(tmp_path / "f.toml"), region_walls=rw), str(out),
               version="2025")
        deck = (out / "in.agglo").read_text()
        decks[rw] = [ln for ln in deck.splitlines() if not ln.startswith("#") and "agglo_deck_ran.txt" not in ln]
        head = [ln for ln in deck.splitlines() if ln.startswith("#   - ")][0]
        assert head.startswith("#   - WARNING: wall(s) [0]") == (rw == "agglo"), head
        assert ("(matched)" in head) == (rw == "lammps2025"), head
        with pytest.raises(InputError):
            export(W.fibre_impact_scene(0.3, source=str(tmp_path / "f.toml"), region_walls=rw),
                   str(tmp_path / f"old{rw}"), version="2021")
    assert decks["agglo"] == decks["lammps2025"]


def test_fibre_plane_variant_capture_agrees_on_two_ranks(tmp_path, capsys):
    """The comparison that can agree (benchmarks/lammps_fibre.py plane_scene): the fibre scene's 0.8 um ash
    spheres at 0.22-0.34 m/s onto an axis-aligned plane of ash (fix wall/gran keeps JKR's hysteresis), 800 of
    them, agglo against LAMMPS 2025 on 2 ranks imported: capture within two combined binomial standard errors
    (measured 465/800 against 446/800, difference -0.024 +- 0.025; 800 particles resolve 0.05 at 2 sigma), and
    neither all nor none captured (the speeds straddle the sticking speed, so the test can fail)."""
    need("2025", 2)
    F = benchmark("lammps_fibre")
    with capsys.disabled():
        print()
        res = F.compare(800, str(tmp_path), 2, LMP["2025"], "plane", "mono")
    for k in ("agglo", "lammps"):
        assert res[k]["injected"] == 800 and 0.2 < res[k]["capture"] < 0.8
    assert res["within"]


def test_fibre_capture_on_two_ranks(tmp_path, capsys):
    """The fibre scene itself in the LAMMPS-compatible mode (break at the force minimum), a short slice (16
    particles entering 10 um upstream of the fibre, 20 us), agglo against LAMMPS 2025 on 2 ranks, each through its
    summary (LAMMPS's imported): the same particles injected, every one deposited, escaped or airborne, and
    LAMMPS capturing no more than agglo beyond two combined binomial errors. Not equality: the fibre needs
    fix wall/gran/region, which in LAMMPS 2025 drops JKR's hysteresis
    (test_fibre_cylinder_impacts_lose_hysteresis_in_lammps_2025), which also lets deposited spheres be knocked
    off; it lowers LAMMPS's capture (measured 6/16 against 1/16; the whole scene: 80/120 against 72/120,
    244/300 against 219/300 with a type per size class and the per-type source placement,
    docs/reports/lammps_fibre.txt)."""
    need("2025", 2)
    F = benchmark("lammps_fibre")
    d = F.compatible_scene(16)
    src = d["sources"][0]
    src["region"]["lo"][0] = src["region"]["hi"][0] = -15e-6
    d["stop"]["time"] = 16 / src["rate"] + 2e-5
    a = F.run_agglo(d, str(tmp_path / "agglo"))
    b = F.run_lammps(d, str(tmp_path / "lmp"), str(tmp_path / "run"), 2, LMP["2025"])
    ea, sa = F.binomial(a["deposited"], a["particles_injected"])
    eb, sb = F.binomial(b["deposited"], b["particles_injected"])
    with capsys.disabled():
        print(f"\n  fibre slice, 16 particles: agglo {a['deposited']}/{a['particles_injected']}, LAMMPS 2025 on 2 ranks "
              f"{b['deposited']}/{b['particles_injected']} (escaped {a['escaped']} / {b['escaped']})")
    assert a["particles_injected"] == b["particles_injected"] == 16
    for s in (a, b):
        assert s["particles_alive"] + s["escaped"] == 16 and s["deposited"] <= s["particles_alive"]
    assert eb <= ea + 2 * math.hypot(sa, sb)


@pytest.mark.parametrize("gen", GENS)
def test_sources_never_place_spheres_into_each_other(gen, tmp_path):
    """Ten 1 um spheres from a 2 um source cube, 10 ns apart (they move 0.1 nm in between): 2025 redraws
    (create_atoms random ... overlap), 2021 drops an overlapping newcomer; either way no two spheres ever
    overlap by more than a JKR contact does (centres >= 1.99 um), and at least one is placed."""
    from agglo.scene import Scene
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    need(gen)
    d = {"scene": {"name": "src", "dt": 1e-9, "seed": 3}, "domain": {"lo": [0, 0, 0], "hi": [2e-5] * 3,
                                                                   "periodic": [True] * 3},
         "sources": [{"region": {"lo": [5e-6] * 3, "hi": [7e-6] * 3}, "rate": 1e8, "count": 10,
                      "size": {"dist": "mono", "radius": 1e-6}, "velocity": [0.01, 0, 0]}],
         "output": {"every": 200}, "stop": {"steps": 3000}}
    out = str(tmp_path / gen)
    export(Scene(d, source=str(tmp_path / "s.toml")), out, version=gen)
    n = int(re.search(r"NATOMS_END (\d+)", run_deck(out, gen)).group(1))
    assert 1 <= n <= 10
    for _, fr in read_dump(os.path.join(out, DUMP)):
        x = np.column_stack([fr["x"], fr["y"], fr["z"]])
        dist = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(len(x))
        assert dist.min() >= 1.99e-6


# ---------------------------------------------------------------------- size classes (one atom type per class)
def _deck_numbers(line):
    """The numbers after 'jkr' in a deck line: E, X, nu, gamma, and the rolling sds k_R, gamma_R, xi/R*."""
    m = re.search(r"jkr (\S+) (\S+) (\S+) (\S+) .*rolling sds (\S+) (\S+) (\S+)", line)
    return [float(g) for g in m.groups()]


def _matched(ri, rj, rho, E, nu, gamma, e0):
    """(X, gamma_R) written out here: agglo's eta_N = alpha(e0) sqrt(m* 4/3 E* a) at the JKR zero-load radius
    a0 = (9 pi gamma R*^2/E*)^(1/3) of a sphere of radius ri against one of rj (inf: a wall of the same
    material), and the 2025 damper's X with X m* a0 equal to it."""
    from agglo.contact.damping import alpha_of_e
    mi = 4 / 3 * math.pi * ri ** 3 * rho
    if rj == math.inf:
        R, meff = ri, mi
    else:
        mj = 4 / 3 * math.pi * rj ** 3 * rho
        R, meff = ri * rj / (ri + rj), mi * mj / (mi + mj)
    Es = E / (2 * (1 - nu ** 2))
    a0 = (9 * math.pi * gamma * R ** 2 / Es) ** (1 / 3)
    eta = alpha_of_e(e0) * math.sqrt(meff * 4 / 3 * Es * a0)
    return eta / (meff * a0), eta


def test_lognormal_deck_has_a_type_per_size_class(tmp_path):
    """The log-normal plane variant (300 ash spheres, gsd 1.25): one atom type per size class, each class
    spanning at most a factor 1.08 in radius (log-spaced bins over the drawn sizes, at most 24: the count is
    recomputed here), every source particle typed into the class that holds its radius, the class radius the members'
    geometric mean; each pair_coeff's damping X and rolling damper, and each type's fix wall/gran, equal agglo's
    law at that type pair's class radii (at a0; written out in _matched). agglo_export.json maps every type
    back to the ash material."""
    import json
    from agglo.scene import Scene
    from coupling.lammps import export
    F = benchmark("lammps_fibre")
    d = F.plane_scene(300, "lognormal")
    out = str(tmp_path / "ln")
    export(Scene(d, source=F.SCENE), out, version="2025")
    deck = open(os.path.join(out, "in.agglo")).read()
    meta = json.load(open(os.path.join(out, "agglo_export.json")))
    ntypes = int(re.search(r"(\d+) atom types", open(os.path.join(out, "scene.data")).read()).group(1)) - 1
    # each source particle: its diameter, then its type
    di = [float(m) / 2 for m in re.findall(r"set             group new diameter (\S+)", deck)]
    ty = [int(m) for m in re.findall(r"set             group new type (\d+)", deck)]
    assert len(di) == len(ty) == 300
    r, ty = np.array(di), np.array(ty)
    nbins = min(24, math.ceil(math.log(r.max() / r.min()) / math.log(1.08)))
    edges = np.linspace(np.log(r.min()), np.log(r.max()), nbins + 1)
    expect = len(np.unique(np.clip(np.digitize(np.log(r), edges) - 1, 0, nbins - 1)))
    span = max(1.08, (r.max() / r.min()) ** (1 / nbins))
    assert ntypes == expect == len(meta["type_radius"]) and ntypes > 8 and span == 1.08
    assert meta["type_material"] == [0] * ntypes
    rc = np.array(meta["type_radius"])
    assert np.all(np.diff(rc) > 0)
    for t in range(1, ntypes + 1):
        mem = r[ty == t]
        assert len(mem) and mem.max() / mem.min() <= span * (1 + 1e-12)
        assert rc[t - 1] == pytest.approx(math.exp(np.log(mem).mean()), rel=1e-12)
    ash = dict(rho=2500.0, E=1e10, nu=0.3, gamma=0.015, e0=0.6)      # examples/fibre_deposition.toml's ash
    pairs = re.findall(r"(?m)^pair_coeff\s+(\d+) (\d+) (jkr .*)$", deck)
    seen = set()
    for i, j, line in pairs:
        i, j = int(i), int(j)
        if j == ntypes + 1:
            continue                                   # the one-command type of a new source particle
        E, X, nu, gam, kr, gr, xi = _deck_numbers(line)
        x_ref, g_ref = _matched(rc[i - 1], rc[j - 1], **ash)
        assert X == pytest.approx(x_ref, rel=1e-9) and gr == pytest.approx(g_ref, rel=1e-9), (i, j)
        seen.add((i, j))
    assert seen == {(i, j) for i in range(1, ntypes + 1) for j in range(i, ntypes + 1)}
    walls = re.findall(r"(?m)^fix\s+wall0_t(\d+) t(\d+) wall/gran granular (jkr .*) xplane 0 NULL$", deck)
    assert sorted(int(a) for a, b, _ in walls) == list(range(1, ntypes + 1))
    for a, b, line in walls:
        assert a == b
        X, gr = _deck_numbers(line)[1], _deck_numbers(line)[5]
        x_ref, g_ref = _matched(rc[int(a) - 1], math.inf, **ash)
        assert X == pytest.approx(x_ref, rel=1e-9) and gr == pytest.approx(g_ref, rel=1e-9)
    assert len(re.findall(r"(?m)^group\s+t\d+ type \d+$", deck)) == ntypes + 300   # at the start, per particle


def two_size_scene(vs, vl, source, rs=0.4e-6, rl=1.6e-6):
    """A 0.4 um and a 1.6 um ash sphere, 20 um apart, each 2 nm off the ash plane x = 0 moving onto it
    head-on at vs and vl; materials steel (unused) then ash, so ash's index is 1; 0.5 us of 20 ps steps."""
    from agglo.scene import Scene
    ps = [{"positions": [[r + 2e-9, y, 5e-6]], "radius": r, "velocity": [-v, 0, 0], "material": "ash"}
          for r, v, y in ((rs, vs, 5e-6), (rl, vl, 25e-6))]
    return Scene({"scene": {"name": "two", "dt": 2e-11},
                  "domain": {"lo": [-1e-6, 0, 0], "hi": [2e-5, 4e-5, 1e-5], "periodic": [False, True, True],
                             "outflow": False},
                  "materials": [{"name": "steel", "E": 2e11, "nu": 0.29, "rho": 7800.0, "gamma": 0.03},
                                {"name": "ash", "E": 1e10, "gamma": 0.015}],
                  "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [1, 0, 0], "material": "ash"}],
                  "particles": ps, "models": {"break_at": "pulloff_force"}, "output": {"every": 25000},
                  "stop": {"steps": 25000}}, source=source)


def test_small_and_large_spheres_damped_as_in_agglo(tmp_path, capsys):
    """A 0.4 um and a 1.6 um ash sphere onto an ash plane in one deck (two size classes, two atom types, one
    fix wall/gran each), LAMMPS 2025, against agglo's pair engine (break at the force minimum), each a bit
    above its own sticking speed (0.4 um: 0.6 and 0.8 m/s; 1.6 um: 0.2 and 0.3 m/s): e_n within the mono
    case's tolerance (test_wall_impacts_2025: -0.06 < LAMMPS - agglo < 0.03; measured -0.012 to -0.021).
    With one type matched at the mean radius (1.0 um) the small sphere left at e_n 0.77-0.81 (its damper
    (0.4)^(11/6) = 0.19 of agglo's) and the large one stuck. Imported, both are ash (material 1)."""
    import agglo
    from agglo.output import read_h5
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    need("2025")
    ash = agglo.Material(E=1e10, gamma=0.015)
    rows = []
    for vs, vl in ((0.6, 0.2), (0.8, 0.3)):
        out = str(tmp_path / f"two{vs}")
        export(two_size_scene(vs, vl, str(tmp_path / "two.toml")), out, version="2025")
        deck = open(os.path.join(out, "in.agglo")).read()
        assert "3 atom types" in open(os.path.join(out, "scene.data")).read()     # and a new source particle's
        assert len(re.findall(r"(?m)^fix\s+wall0_t[12] t[12] wall/gran", deck)) == 2
        run_deck(out, "2025")
        fr = read_dump(os.path.join(out, DUMP))[-1][1]
        k = np.argsort(fr["radius"])
        for idx, r, v in ((k[0], 0.4e-6, vs), (k[1], 1.6e-6, vl)):
            a = agglo.collide(r1=r, r2="wall", material=ash, wall_material=ash, v=v, theta=0, break_at="pulloff_force")
            rows.append((r, v, a.e_n if a.outcome == "rebound" else 0.0, float(fr["vx"][idx]) / v))
        if vs == 0.6:
            run = str(tmp_path / "run")
            assert main(["import", "lammps", out, "--out", run]) == 0
            capsys.readouterr()
            assert all(np.all(fr_["mat"] == 1) for fr_ in read_h5(os.path.join(run, "timeseries.h5")).values())
    with capsys.disabled():
        print("\n  ash on an ash plane, e_n agglo/LAMMPS 2025 (a type per size): " + "; ".join(
            f"{r * 1e6:.1f} um {v} m/s {a:.3f}/{b:.3f}" for r, v, a, b in rows))
    for r, v, a, b in rows:
        assert a > 0.2 and -0.06 < b - a < 0.03, (r, v, a, b)


def test_sources_with_a_size_spread_place_as_agglo_does(tmp_path):
    """Log-normal spheres (median 0.5 um, gsd 1.6: several size classes) crowding a 6 um source cube, 10 ns
    apart: no two ever overlap by more than a JKR contact does (centres >= 0.99 (r_i + r_j)), and some newcomer
    sits nearer than r + r_max to an earlier sphere, which agglo's test allows (no overlap) and the single
    distance r + r_max of create_atoms ... overlap did not (it kept new log-normal spheres 2.5 um from every
    centre and so removed in-flight collisions; docs/reports/lammps_fibre.txt). LAMMPS 2025 (2021 keeps the
    single distance: its per-type delete_atoms missed overlaps)."""
    from agglo.scene import Scene
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    gen = "2025"
    need(gen)
    d = {"scene": {"name": "src", "dt": 1e-9, "seed": 4}, "domain": {"lo": [0, 0, 0], "hi": [2e-5] * 3,
                                                                   "periodic": [True] * 3},
         "sources": [{"region": {"lo": [5e-6] * 3, "hi": [11e-6] * 3}, "rate": 1e8, "count": 40,
                      "size": {"dist": "lognormal", "median": 0.5e-6, "gsd": 1.6}, "velocity": [0.01, 0, 0]}],
         "output": {"every": 100}, "stop": {"steps": 4000}}
    out = str(tmp_path / gen)
    export(Scene(d, source=str(tmp_path / "s.toml")), out, version=gen)
    deck = open(os.path.join(out, "in.agglo")).read()
    rmax = max(float(m) / 2 for m in re.findall(r"set             group new diameter (\S+)", deck))
    assert int(re.search(r"(\d+) atom types", open(os.path.join(out, "scene.data")).read()).group(1)) > 3
    n = int(re.search(r"NATOMS_END (\d+)", run_deck(out, gen)).group(1))
    assert n >= 20
    closer = False
    for _, fr in read_dump(os.path.join(out, DUMP)):
        x = np.column_stack([fr["x"], fr["y"], fr["z"]])
        r, ids = fr["radius"], fr["id"]
        dist = np.linalg.norm(x[:, None] - x[None], axis=2)
        i, j = np.triu_indices(len(r), 1)
        assert np.all(dist[i, j] >= 0.99 * (r[i] + r[j]))
        later = np.where(ids[i] > ids[j], r[i], r[j])
        closer |= bool(np.any(dist[i, j] < later + rmax - 5e-8))
    assert closer
