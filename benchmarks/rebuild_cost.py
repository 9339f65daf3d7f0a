"""What a neighbour-list build (``System.rebuild``) costs at DENSE20K's late state, in parts:

    python benchmarks/rebuild_cost.py [--steps 20000] [--builds 20] [--threads 1]

Advances DENSE20K ``--steps`` steps, warms with 3 builds, times ``--builds`` builds (wall, median of 3 sets),
then profiles as many with cProfile and prints each function's own time per build (the kernels are single
entries: ``pair_list`` the cell search, ``match_pairs`` the key match of the new pairs to the old rows,
``carry_rows`` the four carried pair arrays, ``numpy.zeros`` the fresh pair arrays, ``rebuild`` itself the
numpy permutations it does inline, ``cell_order`` the renumbering's sort).
The profiler adds a little to the Python-level parts; the wall figure above it is without it.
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
    a = ap.parse_args()
    if a.steps < 0 or a.builds < 1 or a.threads < 1:
        ap.error("--steps must be >= 0, --builds and --threads >= 1")
    import numba
    numba.set_num_threads(min(a.threads, numba.config.NUMBA_NUM_THREADS))
    s = built_after("dense20k", a.steps)
    for _ in range(3):
        s.rebuild()
    sets = []
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(a.builds):
            s.rebuild()
        sets.append((time.perf_counter() - t) / a.builds * 1e3)
    wall = statistics.median(sets)
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(a.builds):
        s.rebuild()
    pr.disable()
    st = pstats.Stats(pr)
    rows = sorted(((v[2] / a.builds * 1e3, f[2], os.path.basename(f[0])) for f, v in st.stats.items()), reverse=True)
    print(f"DENSE20K after {a.steps} steps: {len(s.r)} particles, {len(s.pairs)} listed pairs, {s.contacts()} "
          f"contacts; {numba.get_num_threads()} thread(s)")
    print(f"one build: {wall:.2f} ms wall (median of 3 sets of {a.builds}); own time per build under the profiler:")
    for ms, name, where in rows[:10]:
        print(f"  {ms:7.2f} ms  {name} ({where})")


if __name__ == "__main__":
    main()
