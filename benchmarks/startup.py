"""Start-up: one collision as a whole process, agglo against LAMMPS, measured side by side.

    python benchmarks/startup.py [--repeat 5]

Runs, round-robin in one loop (so a machine loaded by others slows all alike), after one warm-up round
(kernels cached on disk, files in the page cache): ``python -c pass`` (the interpreter alone), the numba
floor (a process that imports numba and calls one disk-cached njit function: numba's import and its
one-time target initialisation, which imports scipy.linalg to probe for BLAS),
``agglo collide`` (the reference pair head-on at 0.1 m/s: a process's first collisions run as plain
Python, agglo.pair.INTERPRETED_BUDGET_S), the same collision through the numba kernel (budget 0),
``agglo criterion --vn 0.1`` (one fitted decision, plain Python: criteria.formula.PLAIN_IMPACTS) and, when ``lmp`` is installed, ``lmp -in`` a one-collision deck written here (the same two
2.5 um spheres, JKR with Tsuji damping, Mindlin sliding and Marshall twisting, 0.1 m/s head-on, 5000
steps of 0.1 ns: the whole collision). Prints the median wall time of each and the ratios to
``python -c pass`` and to LAMMPS.
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

DECK = """units si
atom_style sphere
boundary f f f
comm_modify vel yes
region box block -2e-5 2e-5 -2e-5 2e-5 -2e-5 2e-5
create_box 1 box
create_atoms 1 single -2.5e-6 0 0
create_atoms 1 single 2.5e-6 0 0
set type 1 diameter 5e-6
set type 1 density 2500
group a id 1
group b id 2
velocity a set 0.05 0 0
velocity b set -0.05 0 0
pair_style granular
pair_coeff * * jkr 1e10 0.6 0.3 0.015 damping tsuji tangential mindlin NULL 1.0 0.3 rolling none twisting marshall
neighbor 1e-6 bin
fix int all nve/sphere
timestep 1e-10
thermo 1000
run 5000
"""


def timed(cmd, cwd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr.strip()[-300:]}")
    return dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed rounds after the warm-up (default 5)")
    a = ap.parse_args(argv)
    work = tempfile.mkdtemp(prefix="agglo_startup_")
    try:
        cmds = {"python -c pass": [sys.executable, "-c", "pass"],
                "numba floor (1 cached njit)": [sys.executable, "-c", "from agglo.jit import compiled; "
                                                "from agglo.fluid import cunningham; "
                                                "compiled(cunningham)(1e-6, 6.8e-8)"],
                "agglo collide": [sys.executable, "-m", "agglo", "collide"],
                "collide, numba kernel": [sys.executable, "-c", "import agglo, agglo.pair as P; "
                                          "P.INTERPRETED_BUDGET_S = 0; agglo.collide()"],
                "agglo criterion": [sys.executable, "-m", "agglo", "criterion", "--vn", "0.1"]}
        lmp = shutil.which("lmp")
        if lmp:
            with open(os.path.join(work, "in.collide"), "w") as f:
                f.write(DECK)
            cmds["lmp -in (one collision)"] = [lmp, "-in", "in.collide", "-log", "none", "-screen", "none"]
        times = {k: [] for k in cmds}
        for k, c in cmds.items():           # warm-up: kernel caches, page cache
            timed(c, work)
        for _ in range(a.repeat):
            for k, c in cmds.items():
                times[k].append(timed(c, work))
        med = {k: statistics.median(v) for k, v in times.items()}
        base = med["python -c pass"]
        ref = med.get("lmp -in (one collision)")
        print(f"median of {a.repeat} whole-process runs (s), round-robin after one warm-up round")
        print(f"{'command':28s} {'median':>8s} {'min':>7s} {'x python':>9s} {'x lmp':>7s}")
        for k, v in times.items():
            print(f"{k:28s} {med[k]:8.3f} {min(v):7.3f} {med[k] / base:9.2f} "
                  f"{(f'{med[k] / ref:7.2f}' if ref else '      -')}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
