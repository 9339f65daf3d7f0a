"""What a neighbour-list build (``System.rebuild``) costs at DENSE20K's late state, in parts:

    python benchmarks/rebuild_cost.py [--steps 20000] [--builds 20] [--threads 1] [--during M]

Advances DENSE20K ``--steps`` steps, warms with 3 builds, times ``--builds`` builds (wall, median of 3 sets),
then profiles as many with cProfile and prints each function's own time per build (the kernels are single
entries: ``pair_list`` the cell search, ``match_pairs`` the key match of the new pairs to the old rows,
``carry_rows`` the four carried pair arrays, ``numpy.zeros`` the fresh pair arrays, ``rebuild`` itself the
numpy permutations it does inline, ``cell_order`` the renumbering's sort).
The profiler adds a little to the Python-level parts; the wall figure above it is without it.
The builds are at one unchanged state, so the renumbering finds the particles already in cell order and
does not move them (``agglo.reorder.permute`` is skipped): a build during a run, after the particles moved,
also pays that permutation. ``--during M`` profiles the builds of a real run instead: M more steps are run
under the profiler, and each function's own time is divided by the builds that took place in them (the
kernels' steps are one ``advance`` entry of their own).
"""
import argparse
import cProfile
import os
import pstats
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import built_after  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--builds", type=int, default=20)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--during", type=int, default=0, help="profile the builds of M more steps of the run")
    a = ap.parse_args()
    if a.steps < 0 or a.builds < 1 or a.threads < 1 or a.during < 0:
        ap.error("--steps and --during must be >= 0, --builds and --threads >= 1")
    import numba
    numba.set_num_threads(min(a.threads, numba.config.NUMBA_NUM_THREADS))
    s = built_after("dense20k", a.steps)
    if a.during:
        return during(s, a.during, a.steps)
    for _ in range(3):
        s.rebuild()
    sets = []
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(a.builds):
            s.rebuild()
        sets.append((time.perf_counter() - t) / a.builds * 1e3)
    wall = statistics.median(sets)
    st = profiled(lambda: [s.rebuild() for _ in range(a.builds)])
    print(f"DENSE20K after {a.steps} steps: {len(s.r)} particles, {len(s.pairs)} listed pairs, {s.contacts()} "
          f"contacts; {numba.get_num_threads()} thread(s)")
    print(f"one build: {wall:.2f} ms wall (median of 3 sets of {a.builds}); own time per build under the profiler:")
    show(st, a.builds)


def during(s, steps, after):
    """Profile ``steps`` steps of the run; each function's own time per build that took place in them."""
    import numba
    b0, t = s.rebuilds, time.perf_counter()
    st = profiled(lambda: s.run(steps))
    builds = s.rebuilds - b0
    print(f"DENSE20K, steps {after} to {after + steps}: {builds} builds, {time.perf_counter() - t:.2f} s under the "
          f"profiler; {len(s.pairs)} listed pairs, {s.contacts()} contacts at the end; {numba.get_num_threads()} "
          f"thread(s); own time per build:")
    show(st, max(builds, 1))


def profiled(work):
    pr = cProfile.Profile()
    pr.enable()
    work()
    pr.disable()
    return pstats.Stats(pr)


def show(st, per, n=12):
    rows = sorted(((v[2] / per * 1e3, f[2], os.path.basename(f[0])) for f, v in st.stats.items()), reverse=True)
    for ms, name, where in rows[:n]:
        print(f"  {ms:7.2f} ms  {name} ({where})")


if __name__ == "__main__":
    main()
