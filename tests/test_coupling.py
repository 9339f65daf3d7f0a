"""Coupling against the real programs: OpenFOAM v1912 (Debian packages openfoam, libopenfoam,
openfoam-examples); .ci/run installs them; without them the tests skip (fail with AGGLO_REQUIRE_PEERS=1).
The plugin comes from conftest's session fixture plugin_lib. LAMMPS: tests/test_lammps.py.

- clouds (view-only and inside a tutorial mesh) read back by pyvista and by foamToVTK;
- the criterion plugin in icoUncoupledKinematicParcelFoam: every impact's decision equals the Python
  criterion's, and the fate counts OpenFOAM prints match;
- the tracker against OpenFOAM with the plugin on the same case and particles: deposited fraction per patch;
- bad input: one line, exit status 2, nothing written.
"""
import glob
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from agglo.cli import main
from coupling.plugin import fates

EXAMPLES = "/usr/share/doc/openfoam-examples/examples"
HAVE_FOAM = shutil.which("foamToVTK") is not None and shutil.which("icoUncoupledKinematicParcelFoam") is not None \
    and os.path.isdir(EXAMPLES)
foam = pytest.mark.peer(HAVE_FOAM, "OpenFOAM (apt-get install openfoam libopenfoam openfoam-examples) is not installed")


def foam_env():
    from coupling.plugin import foam_env
    return foam_env()


F32 = 2e-7          # both readers hand the cloud over in single precision


def read_cloud_pyvista(case, cloud, t):
    import pyvista as pv
    rd = pv.OpenFOAMReader(os.path.join(case, "case.foam"))
    rd.enable_patch_array(f"lagrangian/{cloud}")
    rd.set_active_time_value(min(rd.time_values, key=lambda x: abs(x - t)))   # folder names carry 9 digits
    return rd.read()["lagrangian"][cloud]


def foam_to_vtk_cloud(case, cloud):
    """foamToVTK's particle count and diameters at the latest time."""
    import pyvista as pv
    subprocess.run(["foamToVTK", "-latestTime", "-case", case], check=True, capture_output=True, env=foam_env())
    files = sorted(glob.glob(os.path.join(case, "VTK", "lagrangian", cloud, "*.vtp")))
    assert files, f"foamToVTK wrote no cloud {cloud}"
    return pv.read(files[-1])


# ---------------------------------------------------------------------- a short DEM run to export
@pytest.fixture(scope="module")
def coag_run(tmp_path_factory):
    import tomllib
    from agglo.run import Runner
    from agglo.scene import Scene
    with open("examples/coagulation_box.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["stop"] = {"steps": 400}
    d["output"] = {"every": 200, "vtk": False, "png": False}
    out = tmp_path_factory.mktemp("coag_run")
    sc = Scene(d, source=os.path.abspath("examples/coagulation_box.toml"))
    runner = Runner(sc, str(out), progress=False)
    runner.run()
    return str(out), runner.sysm


@foam
def test_view_only_cloud_read_by_pyvista_and_foamtovtk(coag_run, tmp_path):
    from coupling.openfoam import read_run
    run_dir, system = coag_run
    frames = read_run(run_dir)
    case = str(tmp_path / "view")
    assert main(["export", "openfoam", run_dir, "--case", case, "--cloud", "demCloud", "--view"]) == 0
    assert len(frames) == 3
    last = frames[-1]
    c = read_cloud_pyvista(case, "demCloud", last["time"])
    assert c.n_points == len(last["r"]) == 400
    np.testing.assert_allclose(np.sort(c["d"]), np.sort(2 * last["r"]), rtol=F32)
    np.testing.assert_allclose(c.points[np.argsort(c["origId"])], last["x"][np.argsort(last["id"])], rtol=F32,
                               atol=1e-12)
    for key in ("U", "omega", "agglomerateId", "active", "typeId", "origId", "origProcId"):
        assert key in c.point_data.keys()
    v = foam_to_vtk_cloud(case, "demCloud")
    assert v.n_points == 400
    np.testing.assert_allclose(np.sort(v["d"]), np.sort(2 * last["r"]), rtol=F32)
    # a live System exports the same as the run's last frame
    from coupling.openfoam import frame_fields, system_frame
    xs, fs = frame_fields(system_frame(system))
    xl, fl = frame_fields(last)
    np.testing.assert_array_equal(xs, xl)
    for key in ("d", "U", "omega", "agglomerateId", "origId"):
        np.testing.assert_array_equal(fs[key], fl[key])


@foam
def test_cloud_inside_a_tutorial_mesh_and_points_outside(tmp_path):
    from coupling.cases import run_foam
    case = str(tmp_path / "hopper")
    shutil.copytree(f"{EXAMPLES}/lagrangian/icoUncoupledKinematicParcelFoam/hopper/hopperInitialState", case)
    run_foam(["blockMesh"], case)
    open(os.path.join(case, "case.foam"), "w").close()
    from coupling.openfoam import mesh_cells, write_cloud
    rng = np.random.default_rng(0)
    pts = rng.uniform([0, 0, 0], [0.3, 0.6, 0.0062], (4000, 3))   # the hopper is a funnel in this box
    cells = mesh_cells(case, pts)
    inside = pts[cells >= 0][:300]
    assert len(inside) == 300 and (cells < 0).sum() > 100
    d = rng.uniform(1e-3, 3e-3, 300)
    fr = dict(time=0.0, x=inside, v=np.zeros((300, 3)), r=d / 2)
    write_cloud(case, "demCloud", [fr])
    c = read_cloud_pyvista(case, "demCloud", 0.0)
    assert c.n_points == 300
    np.testing.assert_allclose(np.sort(c["d"]), np.sort(d), rtol=F32)
    v = foam_to_vtk_cloud(case, "demCloud")
    assert v.n_points == 300
    np.testing.assert_allclose(np.sort(v["d"]), np.sort(d), rtol=F32)
    # one point outside the funnel: refused, naming it; the existing cloud is left as it was
    from agglo.errors import InputError
    bad = inside.copy()
    bad[17] = pts[cells < 0][0]
    before = open(os.path.join(case, "0", "lagrangian", "demCloud", "positions")).read()
    with pytest.raises(InputError, match=r"particle 17 at .* outside the mesh"):
        write_cloud(case, "demCloud", [dict(fr, x=bad)])
    assert open(os.path.join(case, "0", "lagrangian", "demCloud", "positions")).read() == before


# ---------------------------------------------------------------------- the plugin (fixture plugin_lib: conftest)
@foam
def test_plugin_decisions_equal_python_criterion(plugin_lib, tmp_path):
    import criteria.formula as F
    from agglo import Material
    from coupling import cases
    from coupling.plugin import configure
    rng = np.random.default_rng(3)
    n = 80
    d = 10 ** rng.uniform(np.log10(2e-6), np.log10(4e-5), n)
    mat = Material().with_(rho=2500.0)
    v0 = np.array([F.pair_groups(r, "wall", mat)["v_cn0"] for r in d / 2])
    vn = v0 * 10 ** rng.uniform(-0.5, 0.5, n)                     # both sides of the critical speed
    vt = vn * np.tan(np.radians(rng.uniform(0, 80, n)))
    x = np.column_stack([rng.uniform(1e-3, 4e-3, n), np.full(n, 5e-4), rng.uniform(1e-3, 9e-3, n)])
    U = np.column_stack([vt, -vn, np.zeros(n)])
    case = str(tmp_path / "impacts")
    cases.impact_box(case, (0, 0, 0), (1e-2, 2e-3, 1e-2), (5, 2, 5), walls=("ymin",), end_time=0.2, dt=2e-3,
                     particles=dict(x=x, d=d, U=U))
    msg = configure(case, plugin_lib, material=mat, log_impacts=True)
    assert "aggloCriterion" in msg
    log = cases.run_foam(["icoUncoupledKinematicParcelFoam"], case)
    assert "Selecting patch interaction model aggloCriterion" in log
    rows = [ln.split() for ln in log.splitlines() if ln.startswith("aggloImpact")]
    assert len(rows) == n                                       # one impact each: no forces, rebounds leave
    dd, lvn, lvt = (np.array([float(r[k]) for r in rows]) for k in (4, 5, 6))
    o = np.lexsort((lvn, dd))
    i = np.lexsort((vn, d))
    np.testing.assert_allclose(dd[o], d[i], rtol=1e-10)       # OpenFOAM saw the impacts we injected
    np.testing.assert_allclose(lvn[o], vn[i], rtol=1e-10)
    np.testing.assert_allclose(lvt[o], vt[i], rtol=1e-10, atol=1e-14)
    stick, vno, vto = F.outcome(lvn, lvt, dd / 2, "wall", mat, check=False)
    plug = np.array([r[7] == "stick" for r in rows])
    assert (plug == stick).all()
    assert 10 < stick.sum() < n - 10
    np.testing.assert_allclose([float(r[8]) for r in rows], vno, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose([float(r[9]) for r in rows], vto, rtol=1e-9, atol=1e-15)
    assert fates(log)[0]["ymin"] == (int(stick.sum()), int(n - stick.sum()))


@foam
def test_tracker_matches_openfoam_with_the_plugin(plugin_lib, tmp_path, capsys):
    """Same case, same particles: deposited fraction per patch within statistical error. The wall times are
    printed here and compared in benchmarks/track.py (no timed assertion in a test)."""
    import time
    from agglo import Material
    from coupling import cases, track
    from coupling.plugin import configure
    f = cases.CHANNEL
    n = 3000
    case = str(tmp_path / "channel")
    p = cases.channel_case(case, n)
    mat = Material().with_(rho=2500.0)
    configure(case, plugin_lib, material=mat)
    t0 = time.perf_counter()
    log = cases.run_foam(["icoUncoupledKinematicParcelFoam"], case)
    t_foam = time.perf_counter() - t0
    fo, esc = fates(log)
    # OpenFOAM has no slip correction: compare with mean free path 0 (its sphereDrag adds Re^(2/3)/6, < 2% here)
    x, v, d = p["x"], p["U"], p["d"]
    track.track(case, x[:10], v[:10], d[:10], 1e-4, material=mat)           # compile / load the cache
    t0 = time.perf_counter()
    res = track.track(case, x, v, d, f["T"], material=mat, viscosity=f["nu"] * f["rho_gas"], mean_free_path=0.0)
    t_track = time.perf_counter() - t0
    p_foam = fo["ymin"][0] / n
    p_ours = res["patches"]["ymin"]["stick"] / n
    sigma = np.sqrt(p_foam * (1 - p_foam) / n)
    with capsys.disabled():
        print(f"\n  tracker vs OpenFOAM ({n} particles, {f['T']} s): deposited on ymin {p_ours:.4f} vs {p_foam:.4f} "
              f"(+-{sigma:.4f}); escaped {res['escaped']} vs {esc}; wall time {t_track:.3f} s (tracking "
              f"{res['wall_time_s']:.3f} s) vs {t_foam:.3f} s")
    assert 0.2 < p_foam < 0.9
    assert abs(p_ours - p_foam) < 3 * sigma
    assert abs(res["escaped"] - esc) < 3 * np.sqrt(n * 0.25)
    for w in ("ymax", "zmin", "zmax"):
        assert abs(res["patches"][w]["stick"] - fo[w][0]) < 3 * np.sqrt(max(fo[w][0], 4))
    # results as an OpenFOAM cloud (read back) and VTK
    s = track.write_results(res, case, str(tmp_path / "track_out"))
    c = read_cloud_pyvista(case, "aggloTracked", f["T"])
    assert c.n_points == n - res["escaped"]
    assert int((c["active"] == 0).sum()) == res["deposited"] == s["deposited"]
    assert os.path.getsize(tmp_path / "track_out" / "particles.vtu") > 0


@foam
def test_plugin_in_an_mppic_cloud_and_registrations(plugin_lib, tmp_path):
    """MPPICFoam (basicKinematicMPPICCloud) selects and runs the model on its tutorial for two steps; the
    library registers the model for all three cloud types."""
    from coupling.cases import run_foam
    from coupling.plugin import configure
    case = str(tmp_path / "mppic")
    shutil.copytree(f"{EXAMPLES}/lagrangian/MPPICFoam/injectionChannel", case)
    subprocess.run("gunzip -f constant/*.gz system/*.gz", shell=True, cwd=case, check=True)
    run_foam(["blockMesh"], case)
    ctl = os.path.join(case, "system", "controlDict")
    txt = re.sub(r"(?m)^endTime\s+[^;]+;", "endTime 0.0002;", open(ctl).read())   # the tutorial's own
    open(ctl, "w").write(txt)                                 # set-up steps are not shipped: two steps run
    assert "basicKinematicMPPICCloud" in configure(case, plugin_lib)
    log = run_foam(["MPPICFoam"], case)
    assert "Selecting patch interaction model aggloCriterion" in log
    assert sum(fates(log)[0]["walls"]) > 0
    syms = subprocess.run(["nm", "-DC", plugin_lib], capture_output=True, text=True).stdout
    for parcel in ("KinematicParcel", "CollidingParcel<Foam::KinematicParcel", "MPPICParcel<Foam::KinematicParcel"):
        assert re.search(rf"AggloCriterion<Foam::KinematicCloud<Foam::Cloud<Foam::{parcel}<Foam::particle>.*::typeName",
                         syms), parcel


@foam
def test_track_cli_and_sample_grid(tmp_path, capsys):
    from agglo.fluid import flow_grid
    from coupling import cases
    from coupling.cases import channel_flow
    f = cases.CHANNEL
    case = str(tmp_path / "c")
    cases.impact_box(case, (0, 0, 0), (f["L"], f["H"], f["Z"]), (20, 8, 8), walls=("ymin",), U=channel_flow)
    rng = np.random.default_rng(1)
    n = 200
    x = np.column_stack([rng.uniform(1e-3, 5e-3, n), rng.uniform(0.5e-3, 1.5e-3, n), rng.uniform(1e-3, 3e-3, n)])
    np.savez(tmp_path / "p.npz", x=x, v=channel_flow(x), d=np.full(n, 5e-6))
    out = str(tmp_path / "o")
    assert main(["track", case, "--particles", str(tmp_path / "p.npz"), "--time-end", "0.02", "--out", out]) == 0
    txt = capsys.readouterr().out
    assert "patch ymin" in txt and "deposited fraction" in txt
    assert os.path.isfile(os.path.join(out, "summary.json"))
    # the field on a grid for an agglo scene: at cell centres the grid holds the cell values
    g = str(tmp_path / "grid.npz")
    h = np.array([f["L"] / 20, f["H"] / 8, f["Z"] / 8])
    assert main(["track", case, "--sample-grid", g, "--lo", ",".join(map(str, h / 2)),
                 "--hi", ",".join(map(str, [f["L"] - h[0] / 2, f["H"] - h[1] / 2, f["Z"] - h[2] / 2])),
                 "--shape", "20,8,8"]) == 0
    z = np.load(g)
    from coupling.cases import cell_centres
    cc = cell_centres((0, 0, 0), (f["L"], f["H"], f["Z"]), (20, 8, 8))
    u = np.zeros(3)
    fp = np.concatenate([z["origin"], z["spacing"]])
    for k in (37, 500, 777, 1000):         # interior: edge centres sit on the grid's bounds
        flow_grid(cc[k], fp, z["u"], u)
        np.testing.assert_allclose(u, channel_flow(cc[k:k + 1])[0], rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------- bad input
def _bad(argv, capsys, pattern):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agglo: error:"), err
    assert re.search(pattern, err[0]), err[0]


def test_bad_coupling_input(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    _bad(["export", "openfoam", str(empty), "--case", str(tmp_path / "c"), "--cloud", "x", "--view"], capsys,
         "no timeseries.h5")
    assert not (tmp_path / "c").exists()
    _bad(["export", "openfoam", str(empty), "--case", str(tmp_path / "c")], capsys, "--case DIR and --cloud")
    _bad(["export", "lammps", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "l")], capsys, "not found")
    _bad(["openfoam-plugin", "configure", str(empty), "--lib", "/x.so"], capsys, "controlDict is missing")
    _bad(["track", str(empty), "--particles", str(tmp_path / "p.npz"), "--time-end", "1"], capsys, "not found")
    np.savez(tmp_path / "p.npz", x=np.zeros((2, 3)), d=np.ones(2))
    _bad(["track", str(empty), "--particles", str(tmp_path / "p.npz"), "--time-end", "1"], capsys,
         r"missing array\(s\) \['v'\]")
    assert sorted(os.listdir(empty)) == []


def test_export_into_a_case_without_mesh(coag_run, tmp_path, capsys):
    case = tmp_path / "nomesh"
    case.mkdir()
    _bad(["export", "openfoam", coag_run[0], "--case", str(case), "--cloud", "demCloud"], capsys, "no mesh")
    assert os.listdir(case) == []


@foam
def test_configure_refuses_unsupported_cloud_type(tmp_path, capsys):
    from coupling import cases
    case = str(tmp_path / "r")
    cases.impact_box(case, (0, 0, 0), (1e-3, 1e-3, 1e-3), (2, 2, 2))
    ctl = os.path.join(case, "system", "controlDict")
    txt = open(ctl).read().replace("icoUncoupledKinematicParcelFoam", "reactingParcelFoam")
    open(ctl, "w").write(txt)
    _bad(["openfoam-plugin", "configure", case, "--lib", "/x.so"], capsys, "unsupported cloud type")
    assert open(ctl).read() == txt
    _bad(["track", case, "--particles", str(tmp_path / "none.npz"), "--time-end", "1"], capsys, "not found")
    np.savez(tmp_path / "p.npz", x=np.array([[5e-3, 0.5e-3, 0.5e-3]]), v=np.zeros((1, 3)), d=np.ones(1) * 1e-6)
    _bad(["track", case, "--particles", str(tmp_path / "p.npz"), "--time-end", "1"], capsys,
         r"particle 0 at .* outside the mesh")


@foam
def test_tracker_fibre_patch_decides_with_the_fibre_criterion(tmp_path):
    """A wall patch named as a fibre (fibre_radii / --fibre-radius) is decided by the criterion's fibre
    form: head-on impacts at speeds between the flat wall's V_CN0 and the fibre's stick on one and rebound
    on the other, exactly as criteria.sticks says for each (no drag: the gas viscosity is negligible)."""
    import criteria
    from agglo import Material
    from coupling import cases
    from coupling.track import DEPOSITED, track
    case = str(tmp_path / "c")
    cases.impact_box(case, (0, 0, 0), (1e-3, 1e-3, 1e-3), (2, 2, 2), walls=("ymin",))
    n, d, rc = 40, 5e-6, 5e-6
    m = Material()
    v = np.linspace(0.02, 1.0, n)
    x = np.column_stack([np.full(n, 5e-4), np.full(n, 1e-4), np.full(n, 5e-4)])
    vel = np.column_stack([np.zeros(n), -v, np.zeros(n)])
    flat = criteria.sticks(v, 0.0, d / 2, "wall", m, m)
    fibre = criteria.sticks(v, 0.0, d / 2, criteria.Fibre(rc), m, m)
    assert flat.sum() != fibre.sum()                      # the speeds straddle the two thresholds
    for fr, want in ((None, flat), ({"ymin": rc}, fibre)):
        res = track(case, x, vel, np.full(n, d), 0.02, 1e-5, material=m, viscosity=1e-20,
                    mean_free_path=0.0, fibre_radii=fr)
        assert ((res["state"] == DEPOSITED) == want).all()
        assert res["patches"]["ymin"]["stick"] == int(want.sum())
    with pytest.raises(Exception, match="not wall patches"):
        track(case, x, vel, np.full(n, d), 2e-3, 1e-5, material=m, fibre_radii={"ymax": rc})


def test_track_refuses_bad_gas_values_gravity_and_endless_runs(tmp_path, capsys):
    """The tracker's physical inputs are checked before it tracks: one line naming the value and its range."""
    from coupling import cases
    from coupling.cases import channel_flow
    f = cases.CHANNEL
    case = str(tmp_path / "c")
    cases.impact_box(case, (0, 0, 0), (f["L"], f["H"], f["Z"]), (6, 4, 4), walls=("ymin",), U=channel_flow)
    x = np.array([[1e-3, 1e-3, 1e-3]])
    np.savez(tmp_path / "p.npz", x=x, v=channel_flow(x), d=np.full(1, 5e-6))
    base = ["track", case, "--particles", str(tmp_path / "p.npz"), "--out", str(tmp_path / "o")]
    for extra, needle in ((["--viscosity", "-1"], r"--viscosity = -1.0 is outside the allowed range \(0, inf\)"),
                          (["--viscosity", "nan"], r"--viscosity = nan must be a finite number"),
                          (["--mean-free-path", "-1"], r"--mean-free-path = -1.0 is outside the allowed range \[0,"),
                          (["--gravity", "nan,0,0"], r"--gravity \[nan, 0.0, 0.0\]: give three finite numbers"),
                          (["--gravity", "1e308,0,0"], r"--gravity .*at most 1e\+08 m/s\^2"),
                          (["--rho", "0"], r"rho = 0.0 is outside the allowed range \[1, 100000\] kg/m\^3"),
                          (["--time-end", "1e308"], r"steps, more than 1e\+12")):
        argv = base + (["--time-end", "1e-3"] if "--time-end" not in extra else []) + extra
        _bad(argv, capsys, needle)
    assert not (tmp_path / "o").exists()
