"""The JKR contact-radius solve (agglo.contact.jkr.contact_radius) as the many-body engine meets it: the
bonded pairs of DENSE20K after S steps (default 20000), each at the overlap of the next step (positions
advanced by v dt) and warm-started from its stored contact radius, R rounds (default 7) of 50 sweeps:

    python benchmarks/jkr_solve.py [S] [R]

Against a variant tried and not kept (benchmarks/PROFILE.md): Newton on the quartic times R (no division
but Newton's own) that stops as soon as Newton's error bound says the next step would be below round-off
(with f'' = 12 s^2/R, the iterate after a step d is within 6 s^2 d^2/(R f') of the root), so the last
step, which only confirms convergence, is skipped. Prints ns per solve (medians of the rounds, the two
alternating) and the largest relative difference of the two results (both claim round-off).
"""
import math
import os
import sys
import time

import numpy as np
from numba import njit

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import bonded_geometry, built_after, counts  # noqa: E402
from agglo.contact import layout as L  # noqa: E402
from agglo.contact.jkr import contact_radius  # noqa: E402
from agglo.jit import hot  # noqa: E402

steps, rounds = counts("jkr_solve", sys.argv[1:], (("S", 20000, 0), ("R", 7, 1)))
SWEEPS = 50


@hot
def bound_stop_solve(delta, R, c, sb, a_guess):
    """contact_radius with the quartic times R and the stop on Newton's error bound (the tried variant)."""
    if c == 0.0:
        return math.sqrt(R * delta) if delta > 0.0 else 0.0
    if delta <= sb ** 4 / R - c * sb:
        return sb * sb
    s = math.sqrt(a_guess) if a_guess > 0.0 else 0.0
    if s <= sb:
        s = max((2.0 * R * max(delta, 0.0)) ** 0.25, (2.0 * c * R) ** (1.0 / 3.0))
    cR, dR = c * R, delta * R
    for _ in range(200):
        s2 = s * s
        f = s2 * s2 - cR * s - dR
        fp = 4.0 * s2 * s - cR
        if fp <= 0.0:
            break
        step = f / fp
        s_new = s - step
        if s_new <= sb:
            s_new = 0.5 * (s + sb)
        elif 6.0 * s2 * step * step <= 1e-16 * s_new * fp:
            return s_new * s_new
        if abs(s_new - s) <= 4e-16 * s:
            s = s_new
            break
        s = s_new
    return s * s


def sweeps(solve):
    @njit(error_model="numpy")
    def run(delta, R, c, sb, a0, out, M):
        for _ in range(M):
            for t in range(delta.shape[0]):
                out[t] = solve(delta[t], R[t], c[t], sb[t], a0[t])
        return out
    return run


s = built_after("dense20k", steps)
P, C = s.particles, s.pair_list
bq, _, delta = bonded_geometry(s, P.x + P.v * s.dt)
p = C.p[bq]
args = (delta, p[:, L.P_R].copy(), p[:, L.P_C].copy(), p[:, L.P_SB].copy(), C.h[bq, L.H_A].copy())
runs = {"engine": sweeps(contact_radius), "bound stop": sweeps(bound_stop_solve)}
outs = {k: np.empty(len(bq)) for k in runs}
times = {k: [] for k in runs}
for k, f in runs.items():
    f(*args, outs[k], 1)                          # compile
for _ in range(rounds):
    for k, f in runs.items():
        t = time.perf_counter()
        f(*args, outs[k], SWEEPS)
        times[k].append((time.perf_counter() - t) / SWEEPS / len(bq) * 1e9)
a_engine, a_variant = outs["engine"], outs["bound stop"]
print(f"DENSE20K after {steps} steps: {len(bq)} bonded pairs at the next step's overlap, warm-started from the "
      f"stored contact radius; relative change of a median {np.median(abs(a_engine / args[4] - 1)):.1e}")
for k, v in times.items():
    print(f"  {k:13s} {np.median(v):6.1f} ns per solve (rounds: {' '.join(f'{x:.1f}' for x in v)})")
print(f"  bound stop / engine {np.median(times['bound stop']) / np.median(times['engine']):.3f}")
print(f"  largest relative difference of the two results {np.max(abs(a_variant / a_engine - 1)):.2e}; "
      f"equal bit for bit in {np.mean(a_variant == a_engine) * 100:.1f} %")
