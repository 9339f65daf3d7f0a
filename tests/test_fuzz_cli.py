"""Fuzzing the command line (hypothesis): every numeric flag of collide, critical and criterion, and the
count flags of the other subcommands, with generated values (huge, tiny, zero, negative, nan, inf,
strings, empty). Every case ends with exit 0 and a finite JSON result, or exit 2 and exactly one line on
stderr naming the flag (or, for a combination, the small-strain refusal that names the speed); never a
traceback (an exception escaping main() fails the test) and never a signal (the subprocess cases).

In-process through agglo.cli.main for speed; the sub-models stay at their defaults so no new kernel is
compiled. Bounded: a few hundred examples in all, well under a minute once the kernels are cached.

Deterministic: every test runs with ``derandomize=True`` (hypothesis draws its examples from a seed fixed by
the test's own source) and no example database, so a failure reproduces on the next run and on any machine
with the same hypothesis version; the failing argv is in the assertion message."""
import contextlib
import io
import json
import math
import re
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from agglo.cli import main

FIXED = ["0", "-0", "-1", "1", "0.5", "1e300", "-1e300", "1e-300", "1e-9", "1e-6", "1e3", "1e309", "nan", "inf",
         "-inf", "", " ", "abc", "1,2", "0x10", "1e", "--", "wall"]
VALUES = st.one_of(st.sampled_from(FIXED),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.floats(min_value=-30, max_value=30).map(lambda e: f"{10.0 ** e:.3g}"),
                   st.text(max_size=6))
MATERIAL = ["E", "nu", "rho", "gamma", "e0", "mu", "xi-crit"]
# values near and inside the allowed range, so the accepted branch is explored too: (lo, hi, log scale)
NEAR = dict(r1=(1e-10, 0.1, True), r2=(1e-10, 0.1, True), v=(1e-7, 1e4, True), vn=(1e-7, 1e4, True),
            vt=(1e-7, 1e4, True), theta=(-5.0, 95.0, False), b=(0.0, 6e-6, False), dt=(1e-13, 1e-7, True),
            rtol=(1e-10, 1.0, True), E=(1e4, 1e14, True), nu=(-1.2, 0.7, False), rho=(0.1, 1e6, True),
            gamma=(1e-7, 100.0, True), e0=(-0.2, 1.2, False), mu=(0.0, 12.0, False), **{"xi-crit": (1e-13, 1e-5, True)})


def values(flag):
    base = flag if flag in NEAR else flag.replace("wall-", "").rstrip("2")
    if base not in NEAR:
        return VALUES
    lo, hi, log = NEAR[base]
    near = (st.floats(math.log10(lo), math.log10(hi)).map(lambda e: f"{10.0 ** e:.4g}") if log
            else st.floats(lo, hi).map(lambda x: f"{x:.4g}"))
    return st.one_of(VALUES, near, near)
# flag -> the value it is fuzzed against, with the others at their defaults
COLLIDE = ["r1", "r2", "v", "theta", "b", "dt", "steps-per-period"] + MATERIAL + ["E2", "rho2", "gamma2"]
CRITICAL = ["r1", "r2", "theta", "rtol"] + MATERIAL
CRITERION = ["vn", "vt", "r1", "r2"] + MATERIAL + ["E2", "mu2", "wall-E", "wall-gamma", "wall-mu"]
COUNTS = ("steps-per-period",)                   # whole numbers: 'nan' is "not a whole number"
BAD_COUNTS = st.sampled_from(["0", "-1", "1.5", "", "x", "1e3", "nan", "-0"])
SETTINGS = settings(max_examples=60, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def call(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
    return code, out.getvalue(), err.getvalue()


def finite(x):
    if isinstance(x, float):
        return math.isfinite(x)
    if isinstance(x, dict):
        return all(finite(v) for v in x.values())
    if isinstance(x, list):
        return all(finite(v) for v in x)
    return True


def names(message, flag):
    """The one-line message names the flag (as --flag, flag or flag_with_underscores) or is the
    small-strain refusal of a combination (it names the speed and the overlap)."""
    for name in (flag, flag.replace("-", "_")):
        if re.search(rf"(?<!\w){re.escape(name)}(?![\w-])", message):
            return True
    return "would compress the contact" in message or "small-overlap validity" in message


def non_finite(value):
    try:
        return not math.isfinite(float(value))
    except ValueError:
        return False


def check(argv, flag, outcome_key, value):
    code, out, err = call(argv)
    if code == 0:
        d = json.loads(out)
        assert outcome_key in d and finite(d), (argv, d)
        assert not non_finite(value), (argv, d)          # NaN and inf are never accepted
    else:
        assert code == 2, (argv, code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("agglo: error: "), (argv, err)
        assert names(lines[0], flag), (argv, err)
        if non_finite(value) and flag not in COUNTS:     # a NaN or inf (or 1e309) is refused naming the range
            assert ("must be a finite number; the allowed range is " in lines[0]
                    or "is beyond a float's range (1.8e308); the allowed range is " in lines[0]), (argv, err)
        if flag in COUNTS:                               # a whole-number flag names its range too
            assert "whole number in [" in lines[0] or "allowed range [" in lines[0], (argv, err)
        assert out == ""
    return code


@SETTINGS
@given(data=st.data(), flag=st.sampled_from(COLLIDE))
def test_collide_flags(data, flag):
    value = data.draw(values(flag))
    check(["collide", f"--{flag}={value}", "--json"], flag, "outcome", value)


@SETTINGS
@given(data=st.data(), flag=st.sampled_from(CRITICAL))
def test_critical_flags(data, flag):
    value = data.draw(values(flag))
    rtol = [] if flag == "rtol" else ["--rtol", "0.3"]
    check(["critical", f"--{flag}={value}", "--json", *rtol], flag, "v_c", value)


@settings(SETTINGS, max_examples=150)
@given(data=st.data(), flag=st.sampled_from(CRITERION), vn=st.sampled_from(["0.05", "0.5", "3"]))
def test_criterion_flags(data, flag, vn):
    value = data.draw(values(flag))
    extra = ["--r2", "wall"] if flag.startswith("wall-") else []
    vn_arg = [] if flag == "vn" else ["--vn", vn]
    check(["criterion", f"--{flag}={value}", *vn_arg, *extra, "--json"], flag, "stick", value)


@settings(SETTINGS, max_examples=40)
@given(argv=st.sampled_from([["sweep", "--n"], ["fit", "--n-fit"], ["fit", "--n-holdout"],
                             ["critical", "--steps-per-period"], ["study", "--rtol"]]),
       value=BAD_COUNTS)
def test_counts_and_others_refuse_bad_values(argv, value, tmp_path_factory):
    out = tmp_path_factory.mktemp("o")
    extra = {"study": ["--out", str(out)], "sweep": ["--results", str(out / "s.jsonl")],
             "fit": ["--sweeps", str(out), "--out", str(out / "c.json")]}.get(argv[0], [])
    code, stdout, err = call([argv[0], f"{argv[1]}={value}", *extra])
    assert code == 2 and len(err.strip().splitlines()) == 1 and names(err, argv[1].lstrip("-")), (argv, value, err)
    if argv[1] != "--rtol":                           # the whole-number flags name their range
        assert "whole number in [" in err or "allowed range [" in err, (argv, value, err)
    assert not any(out.iterdir())                     # nothing written


CORPUS = ["nan", "inf", "-inf", "-1e-6", "-1e300"]


@pytest.mark.parametrize("cmd,flags,key", [("collide", COLLIDE, "outcome"), ("critical", CRITICAL, "v_c"),
                                           ("criterion", CRITERION, "stick")])
def test_fixed_corpus_on_every_flag(cmd, flags, key):
    """The same breadth on every run: each numeric flag with NaN, inf and negative numbers, written as two
    tokens (``--r1 -1e-6``, which argparse once took for a flag), beside the random examples above."""
    extra = {"critical": ["--rtol", "0.3"], "criterion": ["--vn", "0.5"]}.get(cmd, [])
    for flag in flags:
        for value in CORPUS:
            more = [] if f"--{flag}" in extra else list(extra)          # the flag itself is the one fuzzed
            more += ["--r2", "wall"] if flag.startswith("wall-") else []
            check([cmd, f"--{flag}", value, *more, "--json"], flag, key, value)


def test_examples_are_the_same_on_every_run():
    """derandomize: two runs of one strategy under SETTINGS draw the same examples (a failure reproduces)."""
    runs = []
    for _ in range(2):
        seen = []

        @SETTINGS
        @given(data=st.data(), flag=st.sampled_from(COLLIDE))
        def draw(data, flag):
            seen.append((flag, data.draw(values(flag))))
        draw()
        runs.append(seen)
    assert runs[0] == runs[1] and len(set(runs[0])) > 30


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["run", "--help"], ["collide", "--help"],
                                  ["criterion", "--help"], ["export", "--help"], ["track", "--help"]])
def test_help_and_version_exit_0(argv):
    code, out, err = call(argv)
    assert code == 0 and out and not err


@pytest.mark.parametrize("args", [["collide", "--r1", "1e300"], ["critical", "--rtol", "1e-300"],
                                  ["criterion", "--vn", "1e300"], ["collide", "--dt", "1e300"]])
def test_whole_process_one_line_no_signal(args):
    p = subprocess.run([sys.executable, "-m", "agglo", *args], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
