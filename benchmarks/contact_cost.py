"""The cost of one contact evaluation, timed alone: the composed law, the whole ``evaluate`` (kinematics,
law, break test) and the power of a contact's stored forces, each called in a compiled loop on one bonded
pair of DENSE20K after S steps (its parameters, history and outputs), N times, best of 3.

    python benchmarks/contact_cost.py [S] [N]          # defaults 3000 and 2000000

The history row is copied into a scratch row and restored around each call (so every call sees the same
state; no allocation in the loop, which numba's inlining of the law, agglo.jit.inlined, would otherwise
slow down); the copy's cost is timed on its own and taken off. The pair's separation is taken with the
minimum image (the scene is a periodic cube). Compare with the pair pass per contact of
``benchmarks/profile_passes.py`` at a late state: what the loop does not see (memory traffic of the pair rows
and of both particles, branch history) is the difference (benchmarks/PROFILE.md).

Caution: the kernel's law and ``evaluate`` are inlined copies (agglo.jit.inlined), so here they are
inlined straight into this one-pair loop, and there they read slower than in the kernels (this release:
law 144, evaluate 197 ns at S = 3000, against 54 ns for the same law over the bonded rows in
``benchmarks/call_cost.py``). Not explained; for the kernels' own cost per contact use
``benchmarks/pair_pass_cost.py``.
"""
import os
import sys
import time

import numpy as np
from numba import njit

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import built_after  # noqa: E402

S = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
N = int(sys.argv[2]) if len(sys.argv) > 2 else 2_000_000

s = built_after("dense20k", S)
k = s.contact_kernel           # the contact passes, with the law inlined (agglo/templates/contacts.py)
C = s.pair_list
q = int(np.flatnonzero(C.bond)[0])
p, h, g = C.p[q].copy(), C.h[q].copy(), C.g[q].copy()
i, j = C.ij[q]
d = s.particles.x[j] - s.particles.x[i]
d -= s.Lb * np.round(d / s.Lb)                  # minimum image (periodic cube): a pair across an edge too
dist = float(np.sqrt(d @ d))
n = d / dist
delta = float(s.particles.r[i] + s.particles.r[j] - dist)
law, evaluate, kinematics, powers = k.law, k.evaluate, k.relative_kinematics, k.mechanism_powers
vi, wi = np.array([1e-3, 2e-4, -3e-4]), np.array([10.0, 20.0, -5.0])
vj, wj = -vi, -wi


@njit
def copy_only(n_calls, h):
    h0 = np.empty_like(h)
    for _ in range(n_calls):
        h0[:] = h
        h[:] = h0
    return h[0]


@njit
def law_loop(n_calls, p, h, g, delta, n, dt):
    vs, wr = np.array([1e-4, 2e-5, 0.0]), np.array([1.0, 2.0, 0.5])
    h0 = np.empty_like(h)
    for _ in range(n_calls):
        h0[:] = h
        law(p, h, delta, n, 1e-4, vs, vs, wr, wr, dt, g)
        h[:] = h0
    return g[0]


@njit
def evaluate_loop(n_calls, p, h, g, delta, n, vi, vj, wi, wj, dt):
    sc, rel = np.empty((4, 3)), np.zeros(2)
    h0 = np.empty_like(h)
    for _ in range(n_calls):
        h0[:] = h
        evaluate(p, h, g, delta, n, 1e-6, 1e-6, vi, vj, wi, wj, vi, vj, wi, wj, dt, False, rel, sc)
        h[:] = h0
    return g[0]


@njit
def power_loop(n_calls, g, n, vi, vj, wi, wj):
    vs, wr, pw = np.empty(3), np.empty(3), np.empty(16)
    acc = 0.0
    for _ in range(n_calls):
        vn = kinematics(n, g[-2], g[-1], vi, vj, wi, wj, vs, wr)
        powers(g, n, vn, vs, wr, pw)
        acc += pw[0]
    return acc


def ns_per_call(f, *args):
    f(10, *args)
    best = min(_time(f, args) for _ in range(3))
    return best / N * 1e9


def _time(f, args):
    t = time.perf_counter()
    f(N, *args)
    return time.perf_counter() - t


copy = ns_per_call(copy_only, h)
print(f"DENSE20K after {S} steps, pair {q} (delta/delta_C {delta / p[k.L.P_DC]:.3f}), {N} calls, best of 3")
print(f"  law        {ns_per_call(law_loop, p, h, g, delta, n, s.dt) - copy:6.1f} ns")
print(f"  evaluate   {ns_per_call(evaluate_loop, p, h, g, delta, n, vi, vj, wi, wj, s.dt) - copy:6.1f} ns")
print(f"  power      {ns_per_call(power_loop, g, n, vi, vj, wi, wj):6.1f} ns   (kinematics + mechanism powers)")
print(f"  (history copy taken off: {copy:.1f} ns)")
