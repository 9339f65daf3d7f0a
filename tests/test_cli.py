"""The command line as a user meets it: JSON keys, bad input, the demo."""
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from agglo.cli import main

EXAMPLES = "examples"


def run(*args):
    p = subprocess.run([sys.executable, "-m", "agglo.cli", *args], capture_output=True, text=True, timeout=600)
    return p.returncode, p.stdout, p.stderr


def test_collide_json_keys(capsys):
    assert main(["collide", "--v", "0.3", "--theta", "30", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("outcome", "e_n", "e_t", "dt", "steps", "wall_time_s", "energy"):
        assert k in d
    assert set(d["energy"]) >= {"initial", "dissipated", "closure_error"}
    assert set(d["energy"]["dissipated"]) == {"normal_damping", "tangential_damping", "sliding", "rolling",
                                              "twisting", "adhesion_hysteresis"}


def test_critical_json_keys(capsys):
    assert main(["critical", "--theta", "30", "--rtol", "1e-2", "--rolling", "off", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("v_c", "v_cn", "theta_deg", "evaluations", "wall_time_s"):
        assert k in d


RADIUS = "[1e-09, 0.01] m"
E_RANGE = "[100000, 1e+13] Pa"


@pytest.mark.parametrize("args,needle", [
    (["collide", "--r1", "-1e-6"], f"r1 = -1e-06 is outside the allowed range {RADIUS}"),  # was taken for a flag
    (["collide", "--r1", "-inf"], f"r1 = -inf must be a finite number; the allowed range is {RADIUS}"),
    (["collide", "--r2", "0"], f"r2 = 0.0 is outside the allowed range {RADIUS}"),
    (["collide", "--E", "0"], f"--E = 0.0 is outside the allowed range {E_RANGE}"),
    (["collide", "--rho", "-5"], "--rho = -5.0 is outside the allowed range [1, 100000] kg/m^3"),
    (["collide", "--nu", "0.5"], "--nu = 0.5 is outside the allowed range (-1, 0.5)"),
    (["collide", "--e0", "1.5"], "--e0 = 1.5 is outside the allowed range (0, 1]"),
    (["collide", "--mu", "-0.1"], "--mu = -0.1 is outside the allowed range [1e-06, 10]: or exactly 0"),
    (["collide", "--theta", "90"], "theta = 90.0 is outside the allowed range [0, 90) degrees"),
    (["collide", "--theta", "nan"], "theta = nan must be a finite number; the allowed range is [0, 90) degrees"),
    (["collide", "--v", "inf"], "v = inf must be a finite number; the allowed range is [1e-06, 1000] m/s"),
    (["collide", "--v", "-0.3"], "v = -0.3 is outside the allowed range [1e-06, 1000] m/s"),
    (["collide", "--gamma", "nan"], "--gamma = nan must be a finite number; the allowed range is [1e-06, 10] J/m^2"),
    (["collide", "--omega1", "-1,0,nan"], "omega1[2] = nan must be a finite number"),
    (["collide", "--sliding", "maybe"], "argument --sliding: 'maybe' is not 'on' or 'off'"),
    (["collide", "--break-at", "never"], "argument --break-at: invalid choice: 'never'"),
    (["collide", "--wall-E", "-1", "--r2", "wall"], f"--wall-E = -1.0 is outside the allowed range {E_RANGE}"),
    (["collide", "--E2", "-3"], f"--E2 = -3.0 is outside the allowed range {E_RANGE}"),
    (["collide", "--E2", "-inf"], f"--E2 = -inf must be a finite number; the allowed range is {E_RANGE}"),
    (["critical", "--rtol", "0"], "rtol = 0.0 is outside the allowed range [1e-09, 0.5]"),
    (["critical", "--rtol", "nan"], "rtol = nan must be a finite number; the allowed range is [1e-09, 0.5]"),
    (["collide", "--dt", "-1"], "dt = -1.0 is outside the allowed range (0, "),
    (["collide", "--dt", "-1e-12"], "dt = -1e-12 is outside the allowed range (0, "),
    (["sweep", "--n", "0"], "argument --n: 0 is outside the allowed range [1, inf)"),
    (["sweep", "--n", "x"], "argument --n: 'x' is not a whole number in [1, inf)"),
    (["collide", "--r1", "1e400"], "argument --r1: '1e400' is beyond a float's range (1.8e308); the allowed range "
     "is [1e-09, 0.01] m"),                                  # was reported as "r1 = inf"
    (["criterion", "--vn", "1", "--r2", "-1e400"], "argument --r2: '-1e400' is beyond a float's range"),
    (["collide", "--omega1", "0,1e999,0"], "argument --omega1: '1e999' is beyond a float's range"),
    (["sweep", "--n", "100000000000"], "--n 100000000000 is outside the allowed range [1, 1000000]"),
    (["report", "surrogate", "--fibre-count", "99999999999"],
     "argument --fibre-count: 99999999999 is outside the allowed range [2, 100000]"),
    (["report", "surrogate", "--seeds", "101"], "argument --seeds: 101 is outside the allowed range [2, 100]"),
    (["sweep", "--seed", "-1"], "argument --seed: -1 is outside the allowed range [0, inf)"),
    (["fit", "--n-fit", "2"], "argument --n-fit: 2 is outside the allowed range [10, inf)"),
    (["collide", "--steps-per-period", "2.5"], "argument --steps-per-period: '2.5' is not a whole number in [4, inf)"),
    (["criterion", "--vn", "1", "--r2", "x"], "argument --r2: 'x': give a radius in m, 'wall' or 'fibre:RC'"),
    (["collide", "--r2", "walll"], "argument --r2: 'walll': give a radius in m, 'wall' or 'fibre:RC'"),
    (["collide", "--r2", "fibre:abc"], "the fibre radius RC of 'fibre:RC' must be a number in m"),
    (["collide", "--b", "4e-6", "--theta", "10"], "--b 4e-06 and --theta 10: give one of them"),
    (["critical", "--rtol", "0.6"], "above 0.5 the midpoint is no estimate"),
    (["criterion", "--vn", "nan"], "vn = nan must be a finite number; the allowed range is [1e-06, 1000] m/s"),
    (["criterion", "--vn", "1", "--vt", "-1e-3"], "vt = -0.001 is outside the allowed range [0, 1000] m/s"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle):
    code, out, err = run(*args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("agglo: error: ") and needle in err, err


def test_bad_input_writes_nothing(tmp_path):
    code, _, err = run("study", "--out", str(tmp_path / "o"), "--angles", "10,95")
    assert code == 2 and "--angles: 95 is outside [0, 90) degrees" in err
    assert not (tmp_path / "o").exists()


def test_study_shows_each_angle_as_given():
    """study's table and sentence showed 89.99999999 deg (allowed: [0, 90)) as 90.0."""
    from agglo.cli import deg
    assert [deg(x) for x in (0.0, 60.0, 85.5, 89.99999999, 95.0)] == ["0", "60", "85.5", "89.99999999", "95"]


def test_study_writes_table_and_plot(tmp_path):
    code, out, err = run("study", "--out", str(tmp_path), "--angles", "0,60,85", "--rtol", "1e-2")
    assert code == 0, err
    assert "V_CN" in out
    for f in ("vcn_vs_angle.csv", "vcn_vs_angle.json", "vcn_vs_angle.png"):
        assert (tmp_path / f).stat().st_size > 0
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".part")]


def test_help():
    code, out, _ = run("collide", "--help")
    assert code == 0 and "--xi-crit" in out and "--break-at" in out


def test_a_finished_run_without_checkpoint_is_not_offered_resume(tmp_path):
    from agglo.io import LOCK_NAME
    (tmp_path / LOCK_NAME).write_text("")           # a folder agglo's run wrote (its lock)
    (tmp_path / "summary.json").write_text("{}")
    code, _, err = run("run", os.path.join(EXAMPLES, "coagulation_box.toml"), "--out", str(tmp_path))
    assert code == 2 and "give --force to overwrite" in err and "--resume" not in err, err
    (tmp_path / "checkpoint.h5").write_bytes(b"")
    code, _, err = run("run", os.path.join(EXAMPLES, "coagulation_box.toml"), "--out", str(tmp_path))
    assert code == 2 and "give --force to overwrite or --resume" in err, err


def test_ctrl_c_is_one_line_and_exit_130(monkeypatch, capsys):
    import agglo.cli as cli

    def interrupted(a):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "cmd_collide", interrupted)
    assert main(["collide"]) == 130
    err = capsys.readouterr().err
    assert err == "agglo: interrupted\n"
    monkeypatch.setattr(cli, "cmd_run", interrupted)
    assert main(["run", os.path.join(EXAMPLES, "coagulation_box.toml")]) == 130
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "--resume" in err, err

    def interrupted_mid_run(a):         # as a run's progress line leaves stderr: no newline yet
        import agglo.run
        sys.stderr.write("\r t = 1e-06 s  step 10/100   ")
        agglo.run.OPEN_LINES.add(sys.stderr)
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "cmd_run", interrupted_mid_run)
    assert main(["run", os.path.join(EXAMPLES, "coagulation_box.toml")]) == 130
    err = capsys.readouterr().err
    assert err.startswith("\r t = 1e-06 s  step 10/100   \nagglo: interrupted; ") and err.count("\n") == 2, err


def test_sigterm_is_one_line_and_exit_143_like_ctrl_c(monkeypatch, capsys):
    """A batch scheduler's time limit (SIGTERM) ended a run with no word (rc -15); it is now handled as
    Ctrl-C is: one line (with the --resume hint for a run), exit 128 + 15, and the handler put back."""
    import signal
    import time
    import agglo.cli as cli

    def killed(a):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)                   # the handler raises here
        raise AssertionError("not terminated")
    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(cli, "cmd_run", killed)
    assert main(["run", os.path.join(EXAMPLES, "coagulation_box.toml")]) == 143
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("agglo: terminated (SIGTERM); ") and "--resume" in err, err
    assert signal.getsignal(signal.SIGTERM) is before


def test_impact_parameter_and_spin_flags(capsys):
    assert main(["collide", "--v", "0.3", "--b", "2.5e-6", "--omega1", "0,0,1e5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["inputs"]["theta_deg"] == pytest.approx(30.0)
    assert d["inputs"]["omega1"] == [0.0, 0.0, 1e5]
    code, _, err = run("collide", "--omega1", "1,2")
    assert code == 2 and "argument --omega1: '1,2' is not three comma-separated numbers x,y,z" in err


@pytest.mark.parametrize("call,needle", [
    (lambda agglo: agglo.Material(E=1e-300), "E = 1e-300"), (lambda agglo: agglo.Material(rho=1e300), "rho"),
    (lambda agglo: agglo.Material(gamma=1e-300), "gamma"), (lambda agglo: agglo.Material(xi_crit=1.0), "xi_crit"),
    (lambda agglo: agglo.Material(mu=8e-296), "mu"),      # found by the fuzz test: sqrt(mu_i mu_j) underflowed
    (lambda agglo: agglo.collide(r1=1e300), "r1"), (lambda agglo: agglo.collide(r1=1e-300), "r1"),
    (lambda agglo: agglo.collide(v=2e3), "v = 2000"), (lambda agglo: agglo.collide(dt=1e300), "dt"),
    (lambda agglo: agglo.collide(steps_per_period=3), "steps_per_period"),
    (lambda agglo: agglo.critical_velocity(rtol=1e-300), "rtol"),
])
def test_api_refuses_what_the_model_cannot_represent(call, needle):
    """The same one-line InputError for Python users, before any kernel runs (rtol = 1e-300 hung)."""
    import agglo
    with pytest.raises(agglo.InputError) as e:
        call(agglo)
    assert needle in str(e.value) and "\n" not in str(e.value) and "allowed range" in str(e.value)


def test_critical_reports_its_scan_and_the_intervals_agree_with_it(capsys):
    """Every speed scanned is listed with its outcome, slowest first; each sticking speed lies in a stick
    interval and each rebound outside all of them (an interval's lower end is the slowest speed scanned when
    that one sticks); the text output says when slower impacts were not scanned."""
    import agglo
    r = agglo.critical_velocity(theta=60, rtol=1e-2)
    speeds = [v for v, _ in r.scan]
    assert len(speeds) >= 5 and speeds == sorted(speeds)
    inside = lambda v: any(lo <= v and (hi is None or v <= hi) for lo, hi in r.stick_intervals)
    assert all(inside(v) == stuck for v, stuck in r.scan)
    assert r.scan[0][1] and r.stick_intervals[0][0] == r.scan[0][0]
    assert r.bracket[0] < r.v_c < r.bracket[1] and not inside(r.bracket[1])
    for v, stuck in (r.scan[0], r.scan[-1]):  # the reported outcomes are those of the collisions themselves
        assert (agglo.collide(v=v, theta=60).outcome == "stick") == stuck
    assert main(["critical", "--theta", "60", "--rtol", "1e-2"]) == 0
    assert "(the slowest sticks: slower impacts were not scanned)" in capsys.readouterr().out


def test_critical_without_adhesion_is_a_documented_result(capsys):
    import agglo
    r = agglo.critical_velocity(material=agglo.Material(gamma=0.0))
    assert r.v_c == 0.0 and r.bracket is None and "rebounds" in r.note and r.evaluations == 0
    assert main(["critical", "--gamma", "0"]) == 0
    assert "V_C          0 m/s: no adhesion" in capsys.readouterr().out
    # the boundary values themselves are accepted: the ranges are closed where the docs say so
    assert agglo.Material(E=1e5, rho=1.0, gamma=10.0, mu=10.0, xi_crit=1e-6).gamma == 10.0


def test_version_is_the_installed_distribution(capsys):
    import importlib.metadata
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"agglo {importlib.metadata.version('agglo')}"


@pytest.mark.parametrize("cmd,bodies", [(["criterion"], ("", "2", "wall-")), (["openfoam-plugin"], ("", "wall-")),
                                        (["collide"], ("", "2", "wall-"))])
def test_material_flags_of_every_body_are_in_the_help(capsys, cmd, bodies):
    with pytest.raises(SystemExit):
        main([*cmd, "--help"])
    out = capsys.readouterr().out
    for pre in bodies:
        suf = "2" if pre == "2" else ""
        pre = "" if pre == "2" else pre
        for key in ("E", "nu", "rho", "gamma", "e0", "mu", "xi-crit"):
            assert f"--{pre}{key}{suf} " in out, (cmd, pre, key)


def test_fit_never_overwrites(tmp_path, monkeypatch):
    """Without --out, fit writes ./coefficients.json; an existing file (the installed one included) is
    refused before any sweep runs."""
    from agglo.cli import build_parser
    from criteria.analytic import DATA
    assert build_parser(["fit"]).parse_args(["fit"]).out == "coefficients.json"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "coefficients.json").write_text("mine")
    installed = (DATA / "coefficients.json").read_bytes()
    for extra in ([], ["--out", str(DATA / "coefficients.json")]):
        code, _, err = run("fit", "--sweeps", str(tmp_path / "sw"), *extra)
        assert code == 2 and "already exists" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "coefficients.json").read_text() == "mine"
    assert (DATA / "coefficients.json").read_bytes() == installed and not (tmp_path / "sw").exists()


def test_study_names_itself(tmp_path):
    code, out, _ = run("study", "--out", str(tmp_path), "--angles", "0", "--rtol", "0.3")
    assert code == 0 and out.startswith("agglo study:") and "agglo demo" not in out


def test_dry_restitution_is_stored_and_equal(tmp_path, monkeypatch):
    """The stored e_dry (start-up: no scipy import in a later process) is the integrated value, bit for
    bit, and a damaged store is recomputed, not trusted."""
    from agglo.contact import damping
    env = dict(os.environ)                      # the subprocesses use the suite's cache (compiled kernels)
    monkeypatch.setenv("AGGLO_CACHE_DIR", str(tmp_path))
    a = damping.effective_alpha(0.6)
    fresh = damping._integrate_dry(a)
    damping.dry_restitution.cache_clear()
    assert damping.dry_restitution(a) == fresh
    assert json.loads((tmp_path / "dry_restitution.json").read_text()) == {repr(a): fresh}
    (tmp_path / "dry_restitution.json").write_text(json.dumps({repr(a): 7.0}))
    damping.dry_restitution.cache_clear()
    assert damping.dry_restitution(a) == fresh
    code = ("import sys, agglo; r = agglo.collide(); "
            "print(r.e_dry, 'scipy.integrate' in sys.modules)")
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert again.stdout.split() == [first.stdout.split()[0], "False"]


def test_history_path_must_be_a_file_in_an_existing_folder(tmp_path, capsys):
    from agglo.cli import main
    mine = tmp_path / "mine.csv"
    mine.write_text("my data\n")
    (tmp_path / "afile").write_text("")
    for bad, needle in ((tmp_path, "this is a folder"), (tmp_path / "no" / "h.csv", "is not a folder"),
                        (tmp_path / "afile" / "h.csv", "afile is not a folder"), ("", "give a file path"),
                        (mine, "the file exists; give a new path")):
        assert main(["collide", "--v", "0.3", "--history", str(bad)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--history" in err[0] and needle in err[0], err
    assert not (tmp_path / "no").exists() and mine.read_text() == "my data\n"


def test_run_without_a_collector_reports_clusters_not_capture(tmp_path):
    """A scene without walls (coagulation) has nothing to capture on: the run line says what grew."""
    import tomli_w
    scene = {"domain": {"lo": [0.0] * 3, "hi": [1e-4] * 3, "periodic": [False] * 3},
             "particles": [{"positions": [[5e-5, 5e-5, 5e-5], [5.6e-5, 5e-5, 5e-5]], "radius": 2.5e-6}],
             "output": {"vtk": False, "png": False, "hdf5": False}, "stop": {"steps": 10}}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(scene))
    code, out, err = run("run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--quiet")
    assert code == 0, err
    assert "injected 2, 2 particles in 2 clusters: none of >= 2, escaped 0" in out and "capture" not in out, out


def test_track_refuses_non_finite_times_and_diameters(tmp_path, capsys):
    """--time-end and --dt take (0, inf) s; inf was accepted as a step, NaN diameters were called 'inf'; particle
    arrays of other shapes crashed or were silently reshaped, NaN velocities were written into the case."""
    from coupling import cases
    f = cases.CHANNEL
    case = str(tmp_path / "c")
    cases.impact_box(case, (0, 0, 0), (f["L"], f["H"], f["Z"]), (4, 2, 2), walls=("ymin",), U=cases.channel_flow)
    x = np.array([[2e-3, 1e-3, 2e-3], [3e-3, 1e-3, 2e-3]])
    np.savez(tmp_path / "p.npz", x=x, v=np.zeros((2, 3)), d=np.full(2, 5e-6))
    np.savez(tmp_path / "nan.npz", x=x, v=np.zeros((2, 3)), d=np.array([5e-6, np.nan]))
    base = ["track", case, "--out", str(tmp_path / "o")]
    for extra, needle in (
            (["--time-end", "nan"], "--time-end = nan must be a finite number; the allowed range is (0, inf) s"),
            (["--time-end", "-1e-6"], "--time-end = -1e-06 is outside the allowed range (0, inf) s"),
            (["--time-end", "1", "--dt", "inf"], "--dt = inf must be a finite number; the allowed range is (0, inf)")):
        assert main([*base, "--particles", str(tmp_path / "p.npz"), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err
    assert main([*base, "--particles", str(tmp_path / "nan.npz"), "--time-end", "1"]) == 2
    assert "particles: d of particle 1 holds NaN or inf" in capsys.readouterr().err
    # particle files of wrong shapes, empty, non-finite or out of range: one line each, nothing in the case
    bad = {"empty": dict(x=np.zeros((0, 3)), v=np.zeros((0, 3)), d=np.zeros(0)),
           "d3": dict(x=x, v=np.zeros((2, 3)), d=np.full(3, 5e-6)),
           "v33": dict(x=x, v=np.zeros((3, 3)), d=np.full(2, 5e-6)),
           "x32": dict(x=np.zeros((3, 2)), v=np.zeros((2, 3)), d=np.full(2, 5e-6)),
           "xnan": dict(x=np.array([[np.nan, 1e-3, 2e-3], x[1]]), v=np.zeros((2, 3)), d=np.full(2, 5e-6)),
           "vnan": dict(x=x, v=np.array([[np.nan, 0, 0], [0, 0, 0]]), d=np.full(2, 5e-6)),
           "dtiny": dict(x=x, v=np.zeros((2, 3)), d=np.array([5e-6, 5e-324])),
           "dbig": dict(x=x, v=np.zeros((2, 3)), d=np.array([5e-6, 1.0])),
           "fast": dict(x=x, v=np.array([[0, 0, 0], [0, 2e3, 0]]), d=np.full(2, 5e-6)),
           "complex": dict(x=x + 1j, v=np.zeros((2, 3)), d=np.full(2, 5e-6))}
    needles = {"empty": "x has shape (0, 3); it must be (n, 3) with n >= 1", "d3": "d has shape (3,)",
               "v33": "v has shape (3, 3)", "x32": "x has shape (3, 2)", "xnan": "x of particle 0 holds NaN",
               "vnan": "v of particle 0 holds NaN",
               "dtiny": "diameter 5e-324 is outside the allowed range [2e-09, 0.02]",
               "dbig": "diameter 1.0 is outside", "fast": "particle 1: speed 2000 m/s is above the allowed 1000",
               "complex": "x must be (real) numbers of shape (n, 3)"}
    before = sorted(os.listdir(case))
    for k, arrays in bad.items():
        np.savez(tmp_path / f"{k}.npz", **arrays)
        assert main([*base, "--particles", str(tmp_path / f"{k}.npz"), "--time-end", "1e-3"]) == 2, k
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needles[k] in err[0], (k, err)
    assert sorted(os.listdir(case)) == before
    # a non-number names the range the API states for a number outside it
    run_ = [*base, "--particles", str(tmp_path / "p.npz"), "--time-end", "1"]
    for flag, outside in (("--time-end", "-1"), ("--dt", "-1"), ("--viscosity", "-1"), ("--mean-free-path", "-1"),
                          ("--rho", "0")):
        with pytest.raises(SystemExit):
            main([*run_, flag, "abc"])
        rng = capsys.readouterr().err.strip().split("'abc' is not a number; the allowed range is ")[1]
        assert main([*run_, flag, outside]) == 2
        assert f"is outside the allowed range {rng}" in capsys.readouterr().err, (flag, rng)
    assert not (tmp_path / "o").exists()


def test_whole_number_flags_use_the_ranges_of_the_api():
    """The parser's ranges of the whole-number flags are those the API enforces (agglo.pair, criteria.surrogate):
    the first value inside is parsed, the last one outside is refused."""
    from agglo.cli import build_parser
    from agglo.pair import MIN_STEPS_PER_PERIOD
    from criteria.surrogate import COUNT_RANGE, SEED_RANGE
    p = build_parser()
    cases = [(["collide", "--steps-per-period"], MIN_STEPS_PER_PERIOD, None),
             (["report", "surrogate", "--seeds"], SEED_RANGE[0], SEED_RANGE[1]),
             (["report", "surrogate", "--fibre-count"], COUNT_RANGE[0], COUNT_RANGE[1])]
    for args, lo, hi in cases:
        p.parse_args(args + [str(lo)])
        for bad in [lo - 1] + ([] if hi is None else [hi + 1]):
            with pytest.raises(SystemExit):
                p.parse_args(args + [str(bad)])


@pytest.mark.parametrize("args, outside", [
    (["collide", "--v"], "1e4"), (["collide", "--r1"], "1"), (["collide", "--theta"], "95"),
    (["critical", "--rtol"], "0.9"), (["collide", "--gamma"], "100"), (["collide", "--wall-xi-crit"], "1"),
    (["collide", "--nu2"], "0.7"), (["criterion", "--vn"], "2e3"), (["criterion", "--vn", "1", "--vt"], "2e3"),
    (["criterion", "--vn", "1", "--r1"], "1")])
def test_real_flags_name_the_range_the_api_enforces(capsys, args, outside):
    """A non-number given to a real flag is refused by the parser naming the range; that range is the one the
    API states when it refuses a number outside it (so the two texts cannot drift apart)."""
    with pytest.raises(SystemExit) as parsed:
        main(args + ["abc"])
    err = capsys.readouterr().err.strip()
    assert parsed.value.code == 2 and len(err.splitlines()) == 1, err
    assert "'abc' is not a number; the allowed range is " in err, err
    rng = err.split("the allowed range is ")[1].removesuffix(" or exactly 0")
    assert main(args + [outside]) == 2
    api = capsys.readouterr().err.strip()
    assert f"is outside the allowed range {rng}" in api and len(api.splitlines()) == 1, (rng, api)


@pytest.mark.parametrize("kw, needle", [
    (dict(material="steel"), "material = 'steel' must be an agglo.Material"),
    (dict(v="0.1"), "v = '0.1' is not a number; the allowed range is [1e-06, 1000] m/s"),
    (dict(v=True), "v = True is not a number"),
    (dict(steps_per_period=4.5), "steps_per_period = 4.5 must be a whole number in [4, inf)"),
    (dict(steps_per_period=True), "steps_per_period = True is not a number")])
def test_the_api_refuses_values_of_the_wrong_type(kw, needle):
    """agglo.collide took a string or a boolean as a number and a non-whole count, and crashed on a material
    given by name; each is now one InputError naming the value."""
    import agglo
    with pytest.raises(agglo.InputError) as e:
        agglo.collide(**kw)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)
    with pytest.raises(agglo.InputError, match=r"^E = '1e10' is not a number"):
        agglo.Material(E="1e10")


@pytest.mark.parametrize("theta", ["89.99", "89.9999"])
def test_critical_near_90_degrees_scans_down_from_the_fastest_admitted_speed(theta, capsys):
    """Near 90 degrees V0/cos(theta) (80 m/s at 89.99, 2.7e4 at 89.9999) is above the speeds the small-overlap
    bound admits or the model represents: 89.99 was refused and 89.9999 gave no V_C. The scan now starts below
    the fastest admitted speed and extends down; its bracket is checked by the pair engine itself."""
    import agglo
    from agglo.critical import critical_velocity
    assert main(["critical", "--theta", theta, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    lo, hi = d["bracket"]
    assert d["single_interval"] and 1.0 < lo < d["v_c"] < hi < 10.0 and hi / lo - 1.0 <= 1e-3, d
    assert agglo.collide(v=lo, theta=float(theta)).outcome == "stick"
    assert agglo.collide(v=hi, theta=float(theta)).outcome != "stick"
    with pytest.raises(agglo.InputError, match=r"exceeds the small-overlap validity .* up to 119(\.\d+)? m/s; "
                                               r"lower v_min$"):
        critical_velocity(theta=float(theta), v_min=150.0)


def test_resume_and_force_together_are_refused(tmp_path, capsys):
    assert main(["run", "examples/coagulation_box.toml", "--out", str(tmp_path / "o"), "--resume", "--force"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "give one of them" in err[0] and not (tmp_path / "o").exists(), err


def test_no_signed_zero_in_results(tmp_path, capsys):
    """A zero result is written 0, not -0 (JSON of collide and of run summaries, criterion's angle), and
    study refuses an angle given twice (-0.0 and 0 are one angle)."""
    from agglo.io import json_text
    assert json_text({"a": -0.0, "b": [np.float64(-0.0), 1.5], "c": np.array([-0.0, -2.0])}, indent=None) == \
        '{"a": 0.0, "b": [0.0, 1.5], "c": [0.0, -2.0]}'
    assert main(["criterion", "--vn", "0.1", "--vt", "-0.0"]) == 0
    assert "theta = 0.00 deg" in capsys.readouterr().out
    assert main(["study", "--angles", "-0.0,0", "--out", str(tmp_path / "s")]) == 2
    assert "an angle is given twice" in capsys.readouterr().err and not (tmp_path / "s").exists()


def test_small_consistencies_of_study_report_and_collide(tmp_path, capsys):
    """A study of one angle said V_CN 'stays' at its value 'at low angles'; report surrogate ran a scene given
    twice where study refuses an angle given twice; collide(r2='fibre:-1') said 'is not a number';
    domain.periodic as numpy booleans was refused."""
    import agglo
    from agglo.errors import InputError
    from agglo.scene import Scene
    assert main(["study", "--angles", "45", "--out", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "stays" not in out and re.search(r"V_CN \d\.\d+ m/s at 45 deg", out), out
    assert main(["report", "surrogate", "--scenes", "plate,plate", "--out", str(tmp_path / "r")]) == 2
    assert "'plate' is given twice" in capsys.readouterr().err and not (tmp_path / "r").exists()
    with pytest.raises(InputError, match="collide takes a radius in m or 'wall'; a fibre"):
        agglo.collide(r2="fibre:-1")
    d = {"scene": {"name": "p"}, "domain": {"lo": [0.0] * 3, "hi": [2e-5] * 3, "periodic": list(np.array([True] * 3))},
         "particles": [{"positions": [[1e-5] * 3], "radius": 1e-6}], "stop": {"steps": 10}}
    assert Scene(d, "p.toml").periodic.tolist() == [True] * 3


@pytest.mark.parametrize("model", ["dem", "criterion"])
def test_run_json_is_json_alone_and_resume_says_so_when_quiet(tmp_path, capsys, model):
    """`agglo run --json` printed its selection line on stdout before the JSON (json.load failed) unless
    --quiet was given; --resume with --quiet did not say where it went on from."""
    scene = tmp_path / "s.toml"
    scene.write_text('[scene]\nname = "s"\ndt = 1e-9\n[domain]\nlo = [0.0, 0.0, 0.0]\nhi = [2e-5, 2e-5, 2e-5]\n'
                     'periodic = [true, true, true]\n[[particles]]\npositions = [[1e-5, 1e-5, 1e-5]]\nradius = 1e-6\n'
                     'velocity = [0.1, 0.0, 0.0]\n[output]\nevery = 100\ncheckpoint_every = 100\n[stop]\nsteps = 300\n')
    out = str(tmp_path / "o")
    assert main(["run", str(scene), "--out", out, "--json", "--collisions", model]) == 0
    got = capsys.readouterr()
    assert json.loads(got.out)["steps"] > 0 and "scene s:" in got.err
    assert main(["run", str(scene), "--out", out, "--resume", "--quiet", "--json", "--collisions", model]) == 0
    got = capsys.readouterr()
    assert json.loads(got.out)["steps"] > 0 and "resumed from" in got.err, got.err


def test_history_csv_names_each_column_with_its_si_unit(tmp_path, capsys):
    """collide --history writes one header of 'name [unit]' columns and the rows of the API's own history
    (the same deterministic collision), to the 11 significant digits written."""
    import agglo
    path = tmp_path / "h.csv"
    assert main(["collide", "--v", "0.3", "--theta", "30", "--history", str(path)]) == 0
    capsys.readouterr()
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:4] == ["t [s]", "delta [m]", "a [m]", "F_ne [N]"] and "M_roll [N m]" in header
    assert "D_sliding [J]" in header and "roll_angle [rad]" in header
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    ref = agglo.collide(v=0.3, theta=30, history=True).history
    assert rows.shape == (len(ref["t"]), len(ref)) and np.all(np.diff(rows[:, 0]) > 0)
    for k, name in enumerate(ref):
        assert header[k].split(" [")[0] == name
        np.testing.assert_allclose(rows[:, k], ref[name], rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize("args,needle", [
    (["collide", "--v", "0.5", "--r2", "wall", "--E2", "2e11"],
     "--E2 sets particle 2's material, but --r2 wall makes body 2 a wall; give its material as --wall-E"),
    (["critical", "--r2", "wall", "--gamma2", "0.1"], "give its material as --wall-gamma"),
    (["collide", "--r2", "1e-6", "--wall-gamma", "5"],
     "--wall-gamma sets the wall's material, but --r2 1e-06 makes body 2 a sphere; give its material as --gamma2"),
    (["criterion", "--vn", "0.1", "--r2", "wall", "--E2", "2e11"], "makes body 2 a wall"),
    (["criterion", "--vn", "0.1", "--r2", "fibre:1e-5", "--rho2", "3000"], "makes body 2 a fibre"),
    (["collide", "--rho2", "1e30"], "--rho2 = 1e+30 is outside the allowed range [1, 100000]"),
    (["critical", "--gamma", "0", "--dt", "-1"], "dt = -1.0 is outside"),
    (["collide", "--steps-per-period", "9" * 400], "(400 digits) is beyond a float's range"),
])
def test_flags_of_a_body_that_is_not_there_and_early_answers_are_refused(args, needle, capsys):
    """The material flags of the body that is not there were dropped (exit 0, a result for another body);
    critical's answers that need no collision skipped the other checks; a 400-digit integer was a
    traceback. Each is one line, exit 2."""
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and needle in err, err


def test_study_refuses_its_tolerance_before_it_prints(tmp_path, capsys):
    assert main(["study", "--rtol", "5", "--out", str(tmp_path / "st")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "--rtol = 5.0 is outside the allowed range [1e-09, 0.5]" in err
    assert not (tmp_path / "st").exists()


def test_export_lammps_names_a_folder_given_as_the_scene(tmp_path, capsys):
    assert main(["export", "lammps", str(tmp_path), "--out", str(tmp_path / "deck")]) == 2
    assert "is a folder: give the scene's TOML file" in capsys.readouterr().err
    assert not (tmp_path / "deck").exists()
