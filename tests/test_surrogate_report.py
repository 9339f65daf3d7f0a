"""agglo report surrogate (criteria.surrogate): the numbers of the report follow from its per-run values,
the verdict from those numbers, and bad options are refused in one line with nothing written."""
import csv
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from criteria import surrogate as S


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _num(x):
    return None if x == "" else float(x)


def test_summary_statistics_and_verdict_on_known_values():
    """Three criterion values 1, 2, 3 (mean 2, SE 1/sqrt(3)) against DEM values 2.5, 3.5 (mean 3, SE 0.5):
    difference -1, combined SE sqrt(1/3 + 1/4) = 0.7638: agree (|-1| <= 2 x 0.7638). With DEM 4.5, 5.5 the
    difference is -3 > 1.53: differ."""
    def rows(dem):
        r = [dict(scene="fibre", model="criterion", seed=k, status="ran", wall_time_s=0.1, capture_efficiency=v,
                  deposit_height_m=None, porosity=None) for k, v in enumerate((1.0, 2.0, 3.0))]
        return r + [dict(scene="fibre", model="dem", seed=k, status="ran", wall_time_s=10.0, capture_efficiency=v,
                         deposit_height_m=None, porosity=None) for k, v in enumerate(dem)]
    s = S.summarise(rows((2.5, 3.5)))
    c = next(r for r in s if r["quantity"] == "capture_efficiency" and r["model"] == "criterion")
    d = next(r for r in s if r["quantity"] == "capture_efficiency" and r["model"] == "dem")
    assert c["mean"] == pytest.approx(2.0) and c["se"] == pytest.approx(1 / math.sqrt(3), rel=1e-12)
    assert d["mean"] == pytest.approx(3.0) and d["se"] == pytest.approx(0.5, rel=1e-12)
    assert c["combined_se"] == pytest.approx(math.sqrt(1 / 3 + 1 / 4), rel=1e-12) and c["verdict"] == "agree"
    assert next(r for r in S.summarise(rows((4.5, 5.5))) if r["model"] == "dem")["verdict"] == "differ"
    assert next(r for r in s if r["quantity"] == "porosity")["verdict"].startswith("not determined")
    # no spread in either ensemble: a difference of 1e-4 of the value agrees (the resolution floor), 1e-2 not
    for dem, verdict in ((1.0001, "agree"), (1.01, "differ")):
        r = [dict(scene="plate", model=m, seed=k, status="ran", wall_time_s=1.0, capture_efficiency=1.0,
                  deposit_height_m=1.0 if m == "criterion" else dem, porosity=None)
             for m in ("criterion", "dem") for k in range(3)]
        h = next(x for x in S.summarise(r) if x["quantity"] == "deposit_height_m")
        assert h["se"] == 0.0 and h["verdict"] == verdict


def test_coagulation_box_is_seeded_without_overlaps_or_net_momentum():
    a, b = S.coagulation_dict(3, 40), S.coagulation_dict(3, 40)
    assert a == b and a != S.coagulation_dict(4, 40)
    x = np.array(a["particles"][0]["positions"])
    v = np.array(a["particles"][0]["velocity"])
    L = a["domain"]["hi"][0]
    d = x[:, None] - x[None]
    d -= L * np.round(d / L)
    dist = np.sqrt((d ** 2).sum(-1)) + np.eye(len(x)) * 1e9
    assert dist.min() > 2 * S.COAG_RADIUS
    assert np.allclose(v.sum(0), 0.0, atol=1e-15)
    assert 40 * 4 / 3 * math.pi * S.COAG_RADIUS ** 3 / L ** 3 == pytest.approx(S.COAG_PHI, rel=1e-9)


def test_tiny_report_numbers_follow_from_its_runs(tmp_path):
    out = tmp_path / "rep"
    p = subprocess.run([sys.executable, "-m", "agglo", "report", "surrogate", "--out", str(out), "--seeds", "2",
                        "--scenes", "fibre,coagulation", "--fibre-count", "3", "--coagulation-count", "8"],
                       capture_output=True, text=True, timeout=1700)
    assert p.returncode == 0, p.stderr
    for f in ("surrogate.md", "surrogate.csv", "surrogate_runs.csv", "surrogate.png"):
        assert (out / f).stat().st_size > 0
    runs, summ = _read(out / "surrogate_runs.csv"), _read(out / "surrogate.csv")
    assert {(r["scene"], r["model"]) for r in runs} == {(s, m) for s in ("fibre", "coagulation")
                                                       for m in ("criterion", "dem")}
    assert all(r["status"] == "ran" for r in runs if r["model"] == "dem")
    for s in summ:
        mine = [r for r in runs if r["scene"] == s["scene"] and r["model"] == s["model"]]
        vals = [_num(r[s["quantity"]]) for r in mine if r["status"] == "ran" and r[s["quantity"]] != ""]
        refused = [r["status"] for r in runs if r["scene"] == s["scene"] and r["status"] != "ran"]
        if refused:        # the coagulation box before free-free collisions exist in the criterion model
            assert s["verdict"] == refused[0] and s["verdict"].startswith("not available: ")
            continue
        assert len(vals) == int(s["n"])
        if len(vals) >= 2:
            mean = sum(vals) / len(vals)
            se = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1) / len(vals))
            assert float(s["mean"]) == pytest.approx(mean, rel=1e-12, abs=1e-300)
            assert float(s["se"]) == pytest.approx(se, rel=1e-9, abs=1e-300)
        wall = [float(r["wall_time_s"]) for r in mine]
        assert float(s["wall_time_s"]) == pytest.approx(sum(wall) / len(wall), rel=1e-12)
    for q in {s["quantity"] for s in summ if s["scene"] == "fibre"}:
        c, d = (next(s for s in summ if s["quantity"] == q and s["model"] == m) for m in ("criterion", "dem"))
        if c["verdict"] in ("agree", "differ"):
            diff = float(c["mean"]) - float(d["mean"])
            comb = math.hypot(float(c["se"]), float(d["se"]))
            assert float(c["difference"]) == pytest.approx(diff, rel=1e-12, abs=1e-300)
            assert c["verdict"] == ("agree" if abs(diff) <= max(S.AGREE_SIGMAS * comb, S.REL_RESOLUTION *
                                                                 abs(float(d["mean"]))) else "differ")
    md = (out / "surrogate.md").read_text()
    assert "## fibre" in md and "## coagulation" in md
    # a second report into the folder it wrote (it holds agglo's lock file) is allowed
    assert (out / ".agglo.lock").exists()


@pytest.mark.parametrize("args,needle", [
    (["--seeds", "1"], "argument --seeds: 1 is outside the allowed range [2, 100]"),
    (["--seeds", "x"], "'x' is not a whole number in [2, 100]"),
    (["--scenes", "fibre,moon"], "'moon' is not a scene"),
    (["--scenes", ""], "'' is not a scene of the report"),
    (["--fibre-count", "1"], "argument --fibre-count: 1 is outside the allowed range [2, 100000]"),
    (["--coagulation-count", "-5"], "argument --coagulation-count: -5 is outside the allowed range"),
    (["--quick"], "--quick is an option of agglo report accuracy"),
])
def test_bad_options_one_line_exit_2_nothing_written(tmp_path, args, needle):
    out = tmp_path / "new"
    p = subprocess.run([sys.executable, "-m", "agglo", "report", "surrogate", "--out", str(out)] + args,
                       capture_output=True, text=True)
    assert p.returncode == 2 and needle in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert not out.exists()


def test_a_users_folder_is_refused_and_left_alone(tmp_path):
    (tmp_path / "mine.txt").write_text("keep")
    p = subprocess.run([sys.executable, "-m", "agglo", "report", "surrogate", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "holds files agglo did not write" in p.stderr
    assert sorted(os.listdir(tmp_path)) == ["mine.txt"] and (tmp_path / "mine.txt").read_text() == "keep"
    f = tmp_path / "mine.txt"
    p = subprocess.run([sys.executable, "-m", "agglo", "report", "surrogate", "--out", str(f)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "is a file" in p.stderr and f.read_text() == "keep"


def test_surrogate_options_belong_to_the_surrogate_report(tmp_path):
    p = subprocess.run([sys.executable, "-m", "agglo", "report", "stability", "--seeds", "3", "--out",
                        str(tmp_path / "x")], capture_output=True, text=True)
    assert p.returncode == 2 and "--seeds is an option of agglo report surrogate only" in p.stderr
    assert not (tmp_path / "x").exists()


def test_the_help_states_the_report_defaults():
    """agglo report's parser does not load criteria (only the chosen report does): its help repeats the
    default particle counts of criteria.surrogate, which must be the ones used."""
    import re
    p = subprocess.run([sys.executable, "-m", "agglo", "report", "--help"], capture_output=True, text=True)
    text = " ".join(p.stdout.split())
    for name, n in S.DEFAULT_COUNT.items():
        assert re.search(rf"--{name}-count {name.upper()}_COUNT surrogate: particles of the {name} scene \(default {n};",
                         text), name
