"""The three asks as features: error against run time, stability on stiff and extreme cases, and leaving out
what a scene does not need."""

from agglo import report


def test_stability_grid_runs_or_refuses_never_nan(tmp_path):
    rows = report.stability(str(tmp_path))
    assert (tmp_path / "stability.md").exists() and (tmp_path / "stability.png").exists()
    assert all(r["finite"] for r in rows)
    ran = [r for r in rows if r["status"] == "ran"]
    refused = [r for r in rows if r["status"] == "refused"]
    assert len(ran) >= 12 and refused                      # the soft 1 MPa case is beyond small strain
    assert all("allowed" in r["reason"] or "model holds" in r["reason"] for r in refused)
    assert all(r["within_target"] for r in ran), [r for r in ran if not r["within_target"]]
    # the budget closes at the integration error of the default step (largest seen: 6.5e-5, gamma = 0)
    assert all(abs(r["closure_error"]) < 2e-4 for r in ran), [(r["case"], r["closure_error"]) for r in ran]


def test_accuracy_report_quick(tmp_path):
    rows, crit, mb = report.accuracy(str(tmp_path), quick=True)
    assert (tmp_path / "accuracy.md").exists() and (tmp_path / "accuracy.png").exists()
    en = [r for r in rows if r["series"] == "pair: REF head-on, 0.3 m/s: e_n"]
    assert en[-1]["observed_order"] > 1.5
    assert [r["error"] for r in en] == sorted((r["error"] for r in en), reverse=True)   # error falls with cost
    assert any("generalized formula" in c["series"] for c in crit)
    # the many-body ladder (10 and 30 steps per period): the capture efficiency agrees within two binomial
    # standard errors, and the energy closure error falls with the step at about first order
    assert len(mb) == 2 and [r["steps_per_period"] for r in mb] == [10, 30]
    assert abs(mb[0]["value"] - mb[1]["value"]) <= 2 * max(r["error"] for r in mb), mb
    assert abs(mb[1]["closure_error"]) < abs(mb[0]["closure_error"]) / 2, mb     # first order: 1/3 (2.65x seen)


def test_switched_off_pieces_are_not_in_the_kernel(tmp_path):
    import tomllib
    from agglo.scene import Scene
    d = tomllib.load(open("examples/coagulation_box.toml", "rb"))
    d["particles"] = [{"positions": [[2e-5, 2e-5, 2e-5]], "radius": 2.5e-6}]
    d["models"] = {"rolling": "none", "twisting": "none"}
    sysm, rep = Scene(d, "examples/coagulation_box.toml").build()
    assert rep["models"]["rolling"] == "none" and not any(rep["pieces"].values())
    # the contact models are in the contact passes' module, the scene's pieces in the step's, which imports them
    law, src = open(sysm.contact_kernel.__file__).read(), open(sysm.kernel.__file__).read()
    assert "import rolling_none as rolling" in law and "import twisting_none as twisting" in law
    assert not any("rolling_spring" in t or "twisting_spring" in t for t in (law, src))
    assert f"from {sysm.contact_kernel.__name__} import pair_pass as pair_pass" in src
    for flag in ("HAS_WALLS", "HAS_DRAG", "HAS_BROWNIAN", "HAS_GRAVITY", "HAS_BODY"):
        assert f"{flag} = False" in src
    # and with the pieces on, the same generator binds them
    d["models"] = {}
    d["forces"] = {"gravity": [0, 0, -9.81]}
    sysm2, rep2 = Scene(d, "examples/coagulation_box.toml").build()
    law2, src2 = open(sysm2.contact_kernel.__file__).read(), open(sysm2.kernel.__file__).read()
    assert "rolling = inlined(rolling_spring)" in law2 and "HAS_GRAVITY = True" in src2      # inlined here


def test_leave_out_benchmark_runs_the_lean_and_the_full_kernel():
    """benchmarks/leave_out.py, the measurement of "leave out what a scene does not need", runs: the lean
    scene's system has none of the optional pieces, the present-but-zero one has walls and drag, both
    step, and it reports their times, ratio and import times. The speed figure itself is the benchmark's
    (the README quotes it); no test times anything. That the absent pieces are not compiled into the lean
    kernel is checked on its source (test_switched_off_pieces_are_not_in_the_kernel)."""
    import json
    import subprocess
    import sys
    import os
    root = os.path.join(os.path.dirname(__file__), "..")
    p = subprocess.run([sys.executable, os.path.join(root, "benchmarks", "leave_out.py"), "--steps", "200", "--json",
                        "--scene", os.path.join(root, "examples", "coag_init.npz")], capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert not any(d["lean_pieces"].values()) and d["full_pieces"]["walls"] and d["full_pieces"]["drag"]
    assert d["lean_s"] > 0 and d["full_but_zero_s"] > 0 and d["ratio"] == d["full_but_zero_s"] / d["lean_s"]
    assert set(d["contacts"]) == {"lean", "full"} and d["steps"] == 200
    assert set(d["import_s"]) == {"agglo", "criteria", "coupling"}


def _speed_table():
    import importlib.util
    import os
    path = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "speed_table.py")
    spec = importlib.util.spec_from_file_location("speed_table", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_speed_table_is_the_generated_block():
    """The README's speed table sits between the markers benchmarks/speed_table.py writes, once, with a row
    for each benchmark scene and the command that made it; the block's replacement leaves the rest of a
    file alone and refuses a file without the markers."""
    import os
    st = _speed_table()
    text = open(os.path.join(os.path.dirname(__file__), "..", "README.md")).read()
    assert text.count(st.BEGIN) == 1 and text.count(st.END) == 1
    block = text[text.index(st.BEGIN) + len(st.BEGIN):text.index(st.END)]
    assert "benchmarks/speed_table.py --repeat" in block
    rows = [line for line in block.splitlines() if line.startswith("| ") and "steps" not in line]
    assert [r.split("|")[1].split()[0].rstrip(",") for r in rows] == ["COAG20K", "COAG2K", "DENSE20K", "DEPOSIT5K"]
    assert all(len(r.split("|")) == 11 for r in rows)          # 9 columns, each filled (a "-" if not run)
    other = f"before\n{st.BEGIN}\nold\n{st.END}\nafter\n"
    assert st.replace_block(other, "new") == f"before\n{st.BEGIN}\nnew\n{st.END}\nafter\n"
    assert st.replace_block("no markers here\n", "new") is None
    assert st.replace_block(f"{st.END}\n{st.BEGIN}\n", "new") is None


def test_speed_table_rows_carry_medians_and_ratios():
    """render() prints each figure and ratio it is given and a dash for what was not run."""
    st = _speed_table()
    row = dict(label="X", version="29 Sep 2021", steps=10, agglo1=0.0478, lammps1=0.0510, ratio1=0.985,
               agglo2=0.0261, best=0.0269, best_ranks=2, ratio_best=0.984, agglo_contacts=3904.0,
               lammps_contacts=None)
    out = st.render([dict(row, rounds1=[0.993, 0.985, None], rounds_best=[1.02, 0.984, 0.919])],
                    dict(machine="m", repeat=3, date="d", minutes=1.0)).splitlines()
    assert out[-3] == ("| X (LAMMPS 29 Sep 2021) | 10 | 0.0478 | 0.0510 | 0.98 | 0.0261 | 0.0269 (2 ranks) | 0.98 "
                       "| 3904 / - |")
    assert out[-1] == ("The ratios of each round (agglo/LAMMPS on 1 | agglo/LAMMPS best on 2): "
                       "X 0.99, 0.98, - | 1.02, 0.98, 0.92.")


def test_pinned_ab_refuses_what_it_cannot_run(tmp_path):
    """benchmarks/pinned_ab.py: a root that is not a checkout, or a count below 1, gets one line naming it
    and exit status 2, before any run starts (nothing on stdout)."""
    import os
    import subprocess
    import sys
    script = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "pinned_ab.py")
    checkout = os.path.join(os.path.dirname(__file__), "..")
    for args, says in (([str(tmp_path), checkout], "holds no benchmarks/coag.py"),
                       ([checkout, checkout, "--rounds", "0"], "--rounds, --steps and --tile must be at least 1"),
                       ([checkout, checkout, "--tile", "0"], "--rounds, --steps and --tile must be at least 1")):
        p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and p.stdout == ""
        assert len(p.stderr.strip().splitlines()) == 1 and says in p.stderr, p.stderr


def test_in_process_benchmarks_refuse_bad_counts():
    """benchmarks/particle_floor.py, pair_pass_cost.py (``[S] [R] [K]``), batched_law.py and jkr_solve.py
    (``[S] [R]``): a count that is not a whole number, one below its least value, or one argument too many
    gets one line naming it and the allowed range, exit status 2, and nothing on stdout, before the scene is
    built; so does profile_passes.py's --reps below 1."""
    import os
    import subprocess
    import sys
    common = ((["2.5"], "S = '2.5': give a whole number of at least 0"),
              (["10", "0"], "R = '0': give a whole number of at least 1"))
    with_k = ((["10", "1", "-1"], "K = '-1': give a whole number of at least 1"),
              (["1", "1", "1", "1"], "4 arguments, at most 3 (S R K)"))
    for name, cases in (("particle_floor.py", common + with_k), ("pair_pass_cost.py", common + with_k),
                        ("batched_law.py", common + ((["1", "1", "1"], "3 arguments, at most 2 (S R)"),)),
                        ("jkr_solve.py", common + ((["1", "1", "1"], "3 arguments, at most 2 (S R)"),))):
        script = os.path.join(os.path.dirname(__file__), "..", "benchmarks", name)
        for args, says in cases:
            p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True, timeout=120)
            assert p.returncode == 2 and p.stdout == "", (name, args, p.returncode, p.stdout)
            assert len(p.stderr.strip().splitlines()) == 1 and says in p.stderr, (name, args, p.stderr)
    script = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "profile_passes.py")
    p = subprocess.run([sys.executable, script, "--reps", "0"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stdout == "" and p.stderr.strip() == "profile_passes: --reps 0: must be at least 1"


def test_batched_law_equals_the_kernel_law_bit_for_bit():
    """benchmarks/batched_law.py's lanes (the JKR slot, and the whole law of the benchmark scenes with the
    springs' slip branches as selects) give the same outputs and history as the engine's laws, bit for bit,
    in every bonded pair of DENSE20K after 200 steps: the figures it prints are of the same arithmetic."""
    import os
    import re
    import subprocess
    import sys
    script = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "batched_law.py")
    p = subprocess.run([sys.executable, script, "200", "1"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    n = int(re.search(r"after 200 steps: (\d+) contacts", p.stdout).group(1))
    assert n > 100
    assert f"outputs equal bit for bit in {n} of {n} contacts" in p.stdout, p.stdout
    assert f"history equal bit for bit in {n} of {n} contacts" in p.stdout, p.stdout
    slipping = int(re.search(r"\((\d+) of them carrying a friction force\)", p.stdout).group(1))
    assert slipping > 0, p.stdout          # the slip branches are exercised


def test_pinned_ab_says_which_run_failed(tmp_path):
    """When one checkout's coag.py fails, pinned_ab.py stops the other and says which one failed, and how, in
    one line (exit status 1)."""
    import os
    import subprocess
    import sys
    import pytest
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("pinned_ab.py needs two cores")
    script = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "pinned_ab.py")
    bad, slow = tmp_path / "bad", tmp_path / "slow"
    for root, body in ((bad, "import sys; sys.exit('broken on purpose')"), (slow, "import time; time.sleep(60)")):
        (root / "benchmarks").mkdir(parents=True)
        (root / "benchmarks" / "coag.py").write_text(body + "\n")
    p = subprocess.run([sys.executable, script, str(bad), str(slow)], capture_output=True, text=True, timeout=30)
    assert p.returncode == 1
    assert p.stderr.strip() == f"pinned_ab: {bad}: coag.py exited 1: broken on purpose", p.stderr


def test_the_growth_replica_holds_exactly_the_asked_particles_and_runs_each_tiles_own_trajectory():
    """benchmarks/coag.py --scale N tiles the periodic cube a x b x c times with a b c = N / the scene's count
    (1 x 2 x 5 for 200000 from DENSE20K's 20000; 2 x 2 x 2 for 160000), so the growth figure is taken at the
    size asked. Each tile of a periodic tiling then runs the scene's own trajectory: after 300 steps of a
    corner cube of DENSE20K tiled 1 x 2 x 5, every tile's particles sit where the scene's own are, shifted by
    the tile's offset, and the replica holds ten times the scene's contacts."""
    import os
    import sys
    import numpy as np
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
    from coag import build, scene_file, sub_box, tiling
    assert tiling(10) == (1, 2, 5) and tiling(8) == (2, 2, 2) and tiling(1) == (1, 1, 1) and tiling(7) == (1, 1, 7)
    for k in range(1, 65):
        a, b, c = tiling(k)
        assert a * b * c == k and a <= b <= c
    d = sub_box(dict(np.load(scene_file("dense20k"))), 0.5)
    n, L = len(d["radius"]), float(d["L"])
    one, many = build(d), build(d, tiling(10))
    assert len(many.r) == 10 * n
    one.run(300)
    many.run(300)
    assert one.contacts() > 5 and many.contacts() == 10 * one.contacts()
    x1 = one.x[one.slot_of(np.arange(n))]
    xm = many.x[many.slot_of(np.arange(10 * n))].reshape(10, n, 3)
    shift = np.array([[i, j, k] for i in range(1) for j in range(2) for k in range(5)]) * L
    dx = xm - shift[:, None] - x1[None]
    dx -= L * np.round(dx / L)            # a particle that left the scene's cube came back through the far face
    step = one.x - d["x"][one.ids]
    moved = np.abs(step - L * np.round(step / L)).max()
    assert moved > 1e-3 * d["radius"].min()           # the particles did move
    assert np.abs(dx).max() <= 1e-9 * d["radius"].min(), np.abs(dx).max()
