"""What the many-body pair pass costs at DENSE20K's late state, in parts, on one thread:

    python benchmarks/pair_pass_cost.py [S] [R] [K]    # defaults 20000 steps first, 5 rounds, K = 1

(K: the scene tiled K^3 times, as ``coag.py --tile K`` tiles it; 160000 particles at K = 2.)

1. ``pair_pass`` as ``advance`` calls it inside a step (``power`` 2: the stored forces' power first), and
   without that power (``power`` 0), each 50 calls with the pair rows restored before each set (the
   particles do not move), medians of R rounds;
2. the distance test of the pairs that are apart alone (a loop written here: bonded flag, both particles'
   positions and radii, the minimum image), medians of R rounds of 50 calls.

The difference of 1 is the power's cost; 1 less 2 is what the contacts cost in the pass.
"""
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import built_after, counts  # noqa: E402
import numba  # noqa: E402
from agglo.partition import min_image  # noqa: E402

CALLS = 50


@numba.njit(error_model="numpy")
def apart_tests(pairs, bond, x, r, Lb, periodic):
    touching = 0
    for q in range(pairs.shape[0]):
        if bond[q]:
            continue
        i, j = pairs[q, 0], pairs[q, 1]
        d0 = min_image(x[j, 0] - x[i, 0], Lb[0], periodic[0])
        d1 = min_image(x[j, 1] - x[i, 1], Lb[1], periodic[1])
        d2 = min_image(x[j, 2] - x[i, 2], Lb[2], periodic[2])
        rs = r[i] + r[j]
        if d0 * d0 + d1 * d1 + d2 * d2 <= rs * rs:
            touching += 1
    return touching


def main():
    steps, rounds, reps = counts("pair_pass_cost", sys.argv[1:], (("S", 20000, 0), ("R", 5, 1), ("K", 1, 1)))
    numba.set_num_threads(1)
    s = built_after("dense20k", steps, reps=reps)
    k, C, P = s.kernel, s.pair_list, s.particles
    saved = {f: getattr(C, f).copy() for f in C._fields}
    h = 0.5 * s.dt
    apart_tests(C.ij, C.bond, P.x, P.r, s.field.Lb, s.field.periodic)
    res = dict(with_power=[], without_power=[], apart_tests=[])
    for _ in range(rounds):
        for name, power in (("with_power", 2), ("without_power", 0)):
            for f, a in saved.items():
                getattr(C, f)[...] = a
            t = time.perf_counter()
            for _ in range(CALLS):
                k.pair_pass(P, C, s.field, h, s.dt, power)
            res[name].append((time.perf_counter() - t) / CALLS * 1e6)
        t = time.perf_counter()
        for _ in range(CALLS):
            apart_tests(C.ij, C.bond, P.x, P.r, s.field.Lb, s.field.periodic)
        res["apart_tests"].append((time.perf_counter() - t) / CALLS * 1e6)
    nb, nq = int(saved["bond"].sum()), len(C.ij)
    m = {name: float(np.median(v)) for name, v in res.items()}
    print(f"DENSE20K ({s.N} particles) after {steps} steps: {nq} listed pairs, {nb} contacts; 1 thread, "
          f"medians of {rounds} rounds")
    print(f"  pair pass with the stored forces' power  {m['with_power']:8.1f} us")
    print(f"  pair pass without it                     {m['without_power']:8.1f} us"
          f"  (power: {(m['with_power'] - m['without_power']) * 1e3 / nb:.0f} ns per contact)")
    print(f"  distance tests of the apart pairs alone  {m['apart_tests']:8.1f} us"
          f"  ({m['apart_tests'] * 1e3 / (nq - nb):.1f} ns per pair)")
    print(f"  the contacts in the pass: {(m['with_power'] - m['apart_tests']) * 1e3 / nb:.0f} ns per contact")


if __name__ == "__main__":
    main()
