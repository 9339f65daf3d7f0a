"""The many-body particle pass against the least a pass over the same particles can cost, at DENSE20K's late
state, on one thread:

    python benchmarks/particle_floor.py [S] [R] [K]    # defaults 20000 steps first, 5 rounds, K = 1

(K: the scene tiled K^3 times, as ``coag.py --tile K`` tiles it; 160000 particles at K = 2.)

1. ``particle_pass`` as ``advance`` calls it inside a run (closing kick, the next opening kick and drift,
   the stored forces' power), 50 calls a round;
2. the floor: a loop written here over the same arrays in the same blocks of PB particles that does only
   what no pass can leave out, the kicks ``v += F/m c``, ``w += T/I c``, the drift with the periodic wrap
   and the largest |v|^2, with the forces as they are (no gather, F and T not written), 50 calls a round.

Both run on the arrays of the one state (the particles drift by 100 R steps in all; no list is rebuilt).
Prints the medians of R rounds (us per pass) and their ratio: what the pass spends beyond moving the
particles (the gather of the pair forces, storing F and T, the test that skips particles with no force).
"""
import os
import statistics
import sys
import time

import numpy as np
from numba import njit, prange

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import built_after, counts  # noqa: E402
from agglo.partition import PB  # noqa: E402

CALLS = 50


@njit(parallel=True, error_model="numpy")
def floor_pass(x, v, w, F, T, invm, invI, alive, lo, Lb, periodic, ck, cx, dbuf):
    N = x.shape[0]
    nb = (N + PB - 1) // PB
    for blk in prange(nb):
        vmax2 = 0.0
        for i in range(blk * PB, min(N, (blk + 1) * PB)):
            if not alive[i]:
                continue
            v2 = 0.0
            for k in range(3):
                v[i, k] += F[i, k] * invm[i] * ck
                w[i, k] += T[i, k] * invI[i] * ck
                xk = x[i, k] + v[i, k] * cx
                if periodic[k]:
                    if xk >= lo[k] + Lb[k]:
                        xk -= Lb[k]
                    elif xk < lo[k]:
                        xk += Lb[k]
                x[i, k] = xk
                v2 += v[i, k] * v[i, k]
            vmax2 = max(vmax2, v2)
        dbuf[blk] = vmax2
    m = 0.0
    for blk in range(nb):
        m = max(m, dbuf[blk])
    return m


def main():
    steps, rounds, reps = counts("particle_floor", sys.argv[1:], (("S", 20000, 0), ("R", 5, 1), ("K", 1, 1)))
    import numba
    numba.set_num_threads(1)
    s = built_after("dense20k", steps, reps=reps)
    k, P, C, W, E = s.kernel, s.particles, s.pair_list, s.wall_contacts, s.field
    dt = s.dt
    dbuf = np.zeros(s.N)
    busy = ((P.F != 0.0) | (P.T != 0.0)).any(1)      # as kick_drift sets it

    def run_pass():
        k.particle_pass(P, C, W, dbuf, busy, E, s.step, dt, True, 2)

    def run_floor():
        floor_pass(P.x, P.v, P.w, P.F, P.T, P.invm, P.invI, P.alive, E.lo, E.Lb, E.periodic, dt, dt, dbuf)

    times = {"pass": [], "floor": []}
    run_pass()
    run_floor()
    for _ in range(rounds):
        for name, f in (("pass", run_pass), ("floor", run_floor)):
            t = time.perf_counter()
            for _ in range(CALLS):
                f()
            times[name].append((time.perf_counter() - t) / CALLS * 1e6)
    med = {n: statistics.median(v) for n, v in times.items()}
    nb = int(C.bond.sum())
    print(f"dense20k after {steps} steps: {s.N} particles, {len(C.ij)} listed pairs, {nb} contacts; 1 thread, "
          f"medians of {rounds} rounds of {CALLS} calls")
    print(f"particle_pass {med['pass']:.1f} us ({1e3 * med['pass'] / s.N:.2f} ns per particle); "
          f"floor {med['floor']:.1f} us ({1e3 * med['floor'] / s.N:.2f} ns); pass / floor "
          f"{med['pass'] / med['floor']:.2f}")


if __name__ == "__main__":
    main()
