"""Would a batched, vectorised contact evaluation pay? The JKR normal slot over the bonded pairs of DENSE20K
after S steps (default 20000), one by one as the engine runs it, against the same arithmetic over lanes:

    python benchmarks/batched_law.py [S] [R]          # defaults 20000 steps first, 5 rounds

1. ``one by one``: agglo's ``normal_jkr`` (the contact-radius solve, the force, the critical force of the
   friction limits, the stored energy) called on each bonded row, inlined as the many-body kernel has it;
2. ``lanes``: the same operations in the same order written here over arrays of one value per contact
   (structure of arrays), with no call and no early exit, so that the compiler can vectorise the loop:
   every lane runs a fixed number of Newton steps (NEWTON, 3) and keeps its value once it has converged
   (a mask), which is exactly where the scalar solve stops; a lane that would need the solve's cold start,
   its Hertz branch or more steps is counted as left to the scalar solve (none is at this state);
3. ``fill``: what filling those lanes from the contact rows costs (the rows are read in list order), which a
   batched engine would pay each step.

Prints ns per contact for each (medians of R rounds of 20 sweeps) and how many contacts' four outputs
are equal bit for bit between 1 and 2. The loop of 2 is checked for vector instructions (packed double
square roots or divisions in its machine code). A design trial, not the engine: see benchmarks/PROFILE.md.
"""
import math
import os
import re
import statistics
import sys
import time

import numpy as np
from numba import njit

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import bonded_geometry, built_after, counts  # noqa: E402
from agglo.contact import layout as L  # noqa: E402
from agglo.contact.jkr import normal_jkr  # noqa: E402
from agglo.jit import inlined, load_numba  # noqa: E402

SWEEPS = 20
NEWTON = 3          # fixed Newton steps per lane (the scalar solve needs 2-3 from the stored a)
normal = inlined(normal_jkr)
load_numba()


@njit(error_model="numpy")
def one_by_one(bq, pp, ph, delta, g, sweeps):
    for _ in range(sweeps):
        for t in range(bq.shape[0]):
            q = bq[t]
            normal(pp[q], ph[q], delta[t], g[t])
    return 0


@njit(error_model="numpy")
def fill(bq, pp, ph, lanes, sweeps):
    """lanes (10, n): R, E*, c, s_b, K2, F_C, U0, gamma, U_off, a of the stored history."""
    for _ in range(sweeps):
        for t in range(bq.shape[0]):
            q = bq[t]
            p, h = pp[q], ph[q]
            lanes[0, t] = p[L.P_R]
            lanes[1, t] = p[L.P_EEFF]
            lanes[2, t] = p[L.P_C]
            lanes[3, t] = p[L.P_SB]
            lanes[4, t] = p[L.P_K2]
            lanes[5, t] = p[L.P_FC]
            lanes[6, t] = p[L.P_U0]
            lanes[7, t] = p[L.P_GAMMA]
            lanes[8, t] = h[L.H_UOFF]
            lanes[9, t] = h[L.H_A]
    return 0


@njit(error_model="numpy")
def in_lanes(Rv, Ev, cv, sbv, K2v, FCv, U0v, gv, uoffv, av, delta, out, left, sweeps):
    """The operations of agglo.contact.jkr.contact_radius (warm start), force_of_a, potential_raw and
    normal_jkr, lane by lane with selects instead of branches. out (4, n): a, F_ne, F_crit, U."""
    n = Rv.shape[0]
    for _ in range(sweeps):
        for k in range(n):
            R, E, c, sb, d = Rv[k], Ev[k], cv[k], sbv[k], delta[k]
            s = math.sqrt(av[k])
            clamp = d <= sb ** 4 / R - c * sb
            active = not clamp
            for _it in range(NEWTON):
                f = s ** 4 / R - c * s - d
                fp = 4.0 * s ** 3 / R - c
                s_new = s - f / fp
                s_new = s_new if s_new > sb else 0.5 * (s + sb)
                upd = active and fp > 0.0
                conv = abs(s_new - s) <= 4e-16 * s
                s = s_new if upd else s
                active = upd and not conv
            s = sb if clamp else s
            a = s * s
            fne = 4.0 * E * a ** 3 / (3.0 * R) - K2v[k] * a * math.sqrt(a)
            U = (8.0 * E * a ** 5 / (15.0 * R * R)
                 - 8.0 / 3.0 * math.sqrt(math.pi * gv[k] * E) * a ** 3 * math.sqrt(a) / R
                 + 2.0 * math.pi * gv[k] * a * a) - U0v[k] - uoffv[k]
            d_a = a * a / R - c * math.sqrt(a)
            U = U + fne * (d - d_a) if d < d_a else U
            out[0, k] = a
            out[1, k] = fne
            out[2, k] = abs(fne + 2.0 * FCv[k])
            out[3, k] = U
            # left to the scalar solve: still active after NEWTON steps, a cold start, or Hertz
            left[k] = active or (not clamp and av[k] <= sb * sb) or c == 0.0
    return 0


def median_ns(f, args, n, rounds):
    f(*args[:-1], 1)
    v = []
    for _ in range(rounds):
        t = time.perf_counter()
        f(*args)
        v.append((time.perf_counter() - t) / SWEEPS / n * 1e9)
    return statistics.median(v)


def main():
    steps, rounds = counts("batched_law", sys.argv[1:], (("S", 20000, 0), ("R", 5, 1)))
    import numba
    numba.set_num_threads(1)
    s = built_after("dense20k", steps)
    C = s.pair_list
    bq, _, delta = bonded_geometry(s)
    n = len(bq)
    g = np.zeros((n, L.NG))
    lanes = np.zeros((10, n))
    out = np.zeros((4, n))
    left = np.zeros(n, np.bool_)
    fill(bq, C.p, C.h, lanes, 1)
    lane_args = tuple(np.ascontiguousarray(lanes[k]) for k in range(10))
    t1 = median_ns(one_by_one, (bq, C.p, C.h, delta, g, SWEEPS), n, rounds)
    t2 = median_ns(in_lanes, lane_args + (delta, out, left, SWEEPS), n, rounds)
    t3 = median_ns(fill, (bq, C.p, C.h, lanes, SWEEPS), n, rounds)
    ref = g[:, [L.G_A, L.G_FNE, L.G_FCRIT, L.G_UN]].T
    same = int(np.all(ref == out, axis=0).sum())
    rel = float(np.max(np.abs(ref - out) / np.maximum(np.abs(ref), 1e-300)))
    asm = "".join(in_lanes.inspect_asm().values())
    packed = len(re.findall(r"\bv(sqrt|div)pd\b", asm))
    print(f"dense20k after {steps} steps: {n} contacts; 1 thread, medians of {rounds} rounds of {SWEEPS} sweeps")
    print(f"  one by one (the engine's normal_jkr) {t1:6.1f} ns per contact")
    print(f"  lanes                                {t2:6.1f} ns per contact ({t2 / t1:.2f}x); {int(left.sum())} "
          f"left to the scalar solve; {packed} packed sqrt/div instructions in its loop")
    print(f"  filling the lanes from the rows      {t3:6.1f} ns per contact")
    print(f"  outputs equal bit for bit in {same} of {n} contacts (largest relative difference {rel:.2e})")


if __name__ == "__main__":
    main()
