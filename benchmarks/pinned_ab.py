"""A/B of two checkouts' many-body engine run at the same time, one on each core, then with the cores
swapped: a ratio taken from two runs that share the machine's state of the moment.

    python benchmarks/pinned_ab.py ROOT_A ROOT_B [--rounds 2] [--scene dense20k] [--steps 20000] [--tile K]

Why: on this 2-core VM the same run's time moves by 5-20 % from one minute to the next (other tenants of the
host share its L3 and memory), more than most single changes are worth, so runs of A and B one after the
other cannot resolve a few per cent. Here each round runs ``ROOT/benchmarks/coag.py --threads 1 --lammps off
--json`` of A pinned to core 0 and of B pinned to core 1 at once, then A on 1 and B on 0 (a core's own
speed cancels), each checkout first on ``PYTHONPATH`` and with a kernel cache of its own. The two runs
share the L3 and the memory bus, so the absolute figures are those of a loaded machine; the ratio B/A is
the figure. ``--tile K`` runs the scene tiled K^3 times (``coag.py --tile``: 160000 particles of DENSE20K at
K = 2), where the state no longer fits the L3. Prints every run (us per particle-step, contacts at the end,
energy closure) and the ratio B/A of each simultaneous pair, then their median. A checkout whose benchmarks/coag.py has another interface
does not run here.
"""
import argparse
import hashlib
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile


def command(root, scene, steps, tile):
    return [sys.executable, os.path.join(root, "benchmarks", "coag.py"), "--scene", scene, "--steps", str(steps),
            "--threads", "1", "--lammps", "off", "--json"] + (["--tile", str(tile)] if tile > 1 else [])


def environment(root):
    tag = hashlib.sha1(os.path.abspath(root).encode()).hexdigest()[:12]
    cache = pathlib.Path(tempfile.gettempdir()) / f"agglo-ab-{os.getuid()}" / tag
    return dict(os.environ, PYTHONPATH=os.path.abspath(root), AGGLO_CACHE_DIR=str(cache), NUMBA_NUM_THREADS="1")


def start(root, core, scene, steps, tile):
    return subprocess.Popen(command(root, scene, steps, tile), env=environment(root), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=lambda: os.sched_setaffinity(0, {core}))


def results(procs, roots):
    """Both runs' figures, in order; when one has failed, the other is stopped and the failure said in one
    line."""
    outs = []
    for p, root in zip(procs, roots):
        out, err = p.communicate()
        if p.returncode != 0:
            for q in procs:
                if q.poll() is None:
                    q.kill()
            last = err.strip().splitlines()[-1] if err.strip() else "no message"
            sys.exit(f"pinned_ab: {root}: coag.py exited {p.returncode}: {last}")
        outs.append(json.loads(out)["agglo"])
    return outs


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root_a")
    ap.add_argument("root_b")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--scene", default="dense20k")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--tile", type=int, default=1)
    a = ap.parse_args()
    for root in (a.root_a, a.root_b):
        if not os.path.isfile(os.path.join(root, "benchmarks", "coag.py")):
            print(f"pinned_ab: {root} holds no benchmarks/coag.py: give two checkouts of agglo", file=sys.stderr)
            sys.exit(2)
    if a.rounds < 1 or a.steps < 1 or a.tile < 1:
        print("pinned_ab: --rounds, --steps and --tile must be at least 1", file=sys.stderr)
        sys.exit(2)
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        print(f"pinned_ab: needs two cores, this process may use {len(cores)}", file=sys.stderr)
        sys.exit(2)
    c0, c1 = cores[:2]
    ratios = []
    tiled = f" tiled {a.tile}^3" if a.tile > 1 else ""
    print(f"{a.scene}{tiled}, {a.steps} steps, 1 thread each; A = {a.root_a}, B = {a.root_b}")
    for k in range(a.rounds):
        for ca, cb in ((c0, c1), (c1, c0)):
            procs = [start(a.root_a, ca, a.scene, a.steps, a.tile), start(a.root_b, cb, a.scene, a.steps, a.tile)]
            ra, rb = results(procs, (a.root_a, a.root_b))
            ratios.append(rb["us_per_particle_step"] / ra["us_per_particle_step"])
            print(f"  round {k + 1}: A on core {ca} {ra['us_per_particle_step']:.5f} us/particle-step "
                  f"({ra['contacts_end']} contacts, closure {ra['closure_error']:.3e}), B on core {cb} "
                  f"{rb['us_per_particle_step']:.5f} ({rb['contacts_end']} contacts, closure "
                  f"{rb['closure_error']:.3e}); B/A {ratios[-1]:.3f}")
    print(f"B/A median {statistics.median(ratios):.3f} of {len(ratios)} simultaneous pairs "
          f"({' '.join(f'{r:.3f}' for r in ratios)})")


if __name__ == "__main__":
    main()
