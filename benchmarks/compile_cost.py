"""First-use compile: what a scene costs a process whose kernel cache is empty, and what a second scene with
the same contact models costs after it.

    python benchmarks/compile_cost.py [--rounds 1] [--steps 20]

Each round makes an empty kernel cache (AGGLO_CACHE_DIR and NUMBA_CACHE_DIR in a new temporary folder) and
runs, as whole processes one after the other (``agglo run SCENE --quiet``, each scene cut to ``--steps``
steps with no VTK or PNG output):

1. the embedded default scene (the demo's: a fibre with its cylinder wall, potential flow, sources;
   default contact models), cold: every kernel it uses is compiled;
2. examples/plate_deposition.toml (a plane wall, stagnation flow, gravity; the same contact models): its
   contact passes (agglo/templates/contacts.py, the pair pass with the law) are loaded from the cache and only
   its step (templates/many.py: particle pass, step loop) is compiled;
3. the default scene again: everything loaded from the cache.

Prints each process's wall time (median over the rounds) and the kernel modules the cache holds at the end.
With PYTHONPATH=OTHER_TREE the same measurement of another version of agglo (the scenes are this checkout's).
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SCENES = (("default scene, cold", os.path.join(ROOT, "agglo", "scenes", "fibre_deposition.toml")),
          ("plate scene, same contact models", os.path.join(ROOT, "examples", "plate_deposition.toml")),
          ("default scene, cached", os.path.join(ROOT, "agglo", "scenes", "fibre_deposition.toml")))


def short_scene(src, steps, folder):
    """The scene of file ``src`` cut to ``steps`` steps, no VTK or PNG, written to ``folder``; its path."""
    import tomli_w
    with open(src, "rb") as f:
        d = tomllib.load(f)
    d["stop"] = {"steps": steps}
    d["output"] = {"every": steps, "vtk": False, "png": False}
    path = os.path.join(folder, os.path.basename(src))
    with open(path, "wb") as f:
        tomli_w.dump(d, f)
    return path


def one_round(steps):
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, AGGLO_CACHE_DIR=os.path.join(tmp, "cache"), NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        times = []
        for k, (_, src) in enumerate(SCENES):
            scene = short_scene(src, steps, tmp)
            cmd = [sys.executable, "-m", "agglo", "run", scene, "--out", os.path.join(tmp, f"out{k}"), "--quiet"]
            t0 = time.perf_counter()
            p = subprocess.run(cmd, env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            times.append(time.perf_counter() - t0)
            if p.returncode != 0:
                raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr.strip()[-400:]}")
        kernels = sorted(f.rsplit("_", 1)[0] for f in os.listdir(env["AGGLO_CACHE_DIR"]) if f.startswith("agglo_kernel_"))
    return times, kernels


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=1, help="rounds, each with an empty cache (default 1)")
    ap.add_argument("--steps", type=int, default=20, help="steps of each scene (default 20)")
    a = ap.parse_args(argv)
    import agglo
    print(f"agglo from {os.path.dirname(agglo.__file__)}; {a.rounds} round(s), {a.steps} steps per scene")
    rounds = []
    for _ in range(a.rounds):
        t, kernels = one_round(a.steps)
        rounds.append(t)
        print("  round: " + ", ".join(f"{x:.1f} s" for x in t), flush=True)
    for k, (name, _) in enumerate(SCENES):
        print(f"{name:36s} {statistics.median(r[k] for r in rounds):7.1f} s (whole process, median)")
    print("kernel modules in the cache: " + ", ".join(f"{kernels.count(n)} {n}" for n in sorted(set(kernels))))


if __name__ == "__main__":
    main()
