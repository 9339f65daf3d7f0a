"""The fibre scene (examples/fibre_deposition.toml) in the LAMMPS-compatible mode (break at the force minimum),
run by agglo and by LAMMPS 2025 on N ranks, the LAMMPS run imported with ``agglo import lammps``: capture
efficiency of each with its binomial error, the difference against the combined error, and the particle count
a difference of 0.05 would need to be resolved (two standard errors).

    python benchmarks/lammps_fibre.py [--count 120] [--ranks 2] [--out fibre_cmp] [--lmp PATH]

The LAMMPS binary is the one beside this Python (PyPI ``lammps``) unless --lmp is given; its ``mpiexec`` is the
one in the same folder. ``--count`` changes the source's count (and shortens the run to the time the last
particle needs: its entry time plus the scene's own flight allowance).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = os.path.join(HERE, os.pardir, "examples", "fibre_deposition.toml")


def compatible_scene(count=None, path=SCENE):
    """The scene dict in the LAMMPS-compatible mode, with ``count`` source particles (None: the scene's)."""
    with open(path, "rb") as f:
        d = tomllib.load(f)
    d.setdefault("models", {})["break_at"] = "pulloff_force"
    src = d["sources"][0]
    if count is not None:
        flight = d["stop"]["time"] - src["count"] / src["rate"]
        src["count"] = count
        d["stop"]["time"] = count / src["rate"] + flight
    d["output"] = {"every": 20000}
    return d


def binomial(k, n):
    """(efficiency k/n, its binomial standard error)."""
    p = k / n
    return p, math.sqrt(max(p * (1 - p), 1e-12) / n)


def run_agglo(d, out):
    from agglo.run import Runner
    from agglo.scene import Scene
    return Runner(Scene(d, source=SCENE), out, progress=False).run()


def run_lammps(d, folder, run, ranks, lmp):
    from agglo.cli import main
    from agglo.scene import Scene
    from coupling.lammps import export
    export(Scene(d, source=SCENE), folder, version="2025")
    cmd = [lmp, "-in", "in.agglo", "-log", "none"]
    if ranks > 1:
        cmd = [os.path.join(os.path.dirname(lmp), "mpiexec"), "-n", str(ranks)] + cmd
    p = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    if "NATOMS_END" not in p.stdout:
        raise RuntimeError((p.stdout + p.stderr)[-2000:])
    if main(["import", "lammps", folder, "--out", run]) != 0:
        raise RuntimeError("agglo import lammps failed")
    with open(os.path.join(run, "summary.json")) as f:
        return json.load(f)


def compare(count, out, ranks=2, lmp=None):
    """Both runs; returns a dict of the numbers (and prints them)."""
    lmp = lmp or os.path.join(os.path.dirname(sys.executable), "lmp")
    d = compatible_scene(count)
    a = run_agglo(d, os.path.join(out, "agglo"))
    b = run_lammps(d, os.path.join(out, "lammps"), os.path.join(out, "lammps_run"), ranks, lmp)
    ea, sa = binomial(a["deposited"], a["particles_injected"])
    eb, sb = binomial(b["deposited"], b["particles_injected"])
    comb = math.hypot(sa, sb)
    p = 0.5 * (ea + eb)
    need = math.ceil(2 * p * (1 - p) * (2 / 0.05) ** 2)
    res = dict(count=count, agglo=dict(deposited=a["deposited"], injected=a["particles_injected"],
                                       escaped=a["escaped"], capture=ea, error=sa),
               lammps=dict(deposited=b["deposited"], injected=b["particles_injected"], escaped=b["escaped"],
                           capture=eb, error=sb),
               difference=eb - ea, combined_error=comb, within=abs(eb - ea) <= 2 * comb,
               particles_for_0_05=need)
    print(f"fibre scene, LAMMPS-compatible mode, {count} particles: agglo captures {a['deposited']}/"
          f"{a['particles_injected']} = {ea:.3f} +- {sa:.3f}; LAMMPS 2025 on {ranks} ranks {b['deposited']}/"
          f"{b['particles_injected']} = {eb:.3f} +- {sb:.3f}; difference {eb - ea:+.3f} +- {comb:.3f} "
          f"({'within' if res['within'] else 'outside'} two combined standard errors); resolving 0.05 at 2 sigma "
          f"needs about {need} particles per code")
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=None, help="source particles (default: the scene's 120)")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--out", default="fibre_cmp")
    ap.add_argument("--lmp")
    a = ap.parse_args()
    res = compare(a.count, a.out, a.ranks, a.lmp)
    with open(os.path.join(a.out, "comparison.json"), "w") as f:
        json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
