"""Two in-process A/Bs behind the many-body kernels' structure, on the bonded pairs of DENSE20K after S
steps (default 20000), alternating R rounds (default 5), medians printed:

    python benchmarks/call_cost.py [S] [R]

1. The composed contact law (JKR normal, damping, sliding, twisting; rolling off, as benchmarks/coag.py
   runs it) over every bonded row in list order, its pieces registered with numba as called helpers
   (``register_jitable(_nrt=False)``, what ``agglo.jit.hot`` does) against inlined ones
   (``inline="always"``, what ``agglo.jit.inlined`` copies do in the many-body kernel). Each round runs the same rows from the
   same history.
2. The gather of the pair forces and torques per particle (templates/many.py particle_pass): a loop over
   each particle's CSR entries against one flat walk over a block's entries with the particle of each
   (``Pairs.own``). Both sums are checked equal bit for bit.
"""
import os
import sys
import time
import types

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import bonded_geometry, built_after  # noqa: E402
import agglo.contact.damping as D  # noqa: E402
import agglo.contact.jkr as J  # noqa: E402
import agglo.contact.sliding as S  # noqa: E402
import agglo.contact.twisting as T  # noqa: E402
from agglo.contact import layout as L  # noqa: E402
from agglo.partition import PB  # noqa: E402

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 5
s = built_after("dense20k", steps)
P, C = s.particles, s.pair_list
bq, n, delta = bonded_geometry(s)
i, j = C.ij[bq, 0], C.ij[bq, 1]
vs, wr = P.v[j] - P.v[i], P.w[j] - P.w[i]


def copy_of(f):
    """A new function object with f's code: numba registers it apart from f (which agglo registered)."""
    return types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)


def law_loop(**options):
    nj, dj, sj, tj = (register_jitable(_nrt=False, **options)(copy_of(f)) for f in
                      (J.normal_jkr, D.damping_viscous, S.sliding_spring, T.twisting_spring))

    @njit(error_model="numpy")
    def loop(bq, pp, ph, pg, delta, n, vs, wr, dt, M):
        tot = 0.0
        for _ in range(M):
            for t in range(bq.shape[0]):
                q = bq[t]
                p, h, g = pp[q], ph[q], pg[q]
                a = nj(p, h, delta[t], g)
                dj(p, a, 0.0, g)
                sj(p, h, a, n[t], vs[t], vs[t], dt, g)
                tj(p, h, a, n[t], wr[t], wr[t], dt, g)
                h[L.H_A] = a
                tot += g[0]
        return tot
    return loop


@njit(parallel=True)
def gather_nested(start, idx, sgn, own, pf, pti, ptj, pbond, out):       # (own unused: the same arguments)
    N = out.shape[0]
    for blk in prange((N + PB - 1) // PB):
        for i in range(blk * PB, min(N, (blk + 1) * PB)):
            f0 = f1 = f2 = t0 = t1 = t2 = 0.0           # (the previous release's loop, as it was)
            for t in range(start[i], start[i + 1]):
                q = idx[t]
                if not pbond[q]:
                    continue
                if sgn[t] > 0:
                    f0, f1, f2 = f0 + pf[q, 0], f1 + pf[q, 1], f2 + pf[q, 2]
                    t0, t1, t2 = t0 + pti[q, 0], t1 + pti[q, 1], t2 + pti[q, 2]
                else:
                    f0, f1, f2 = f0 - pf[q, 0], f1 - pf[q, 1], f2 - pf[q, 2]
                    t0, t1, t2 = t0 + ptj[q, 0], t1 + ptj[q, 1], t2 + ptj[q, 2]
            out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5] = f0, f1, f2, t0, t1, t2
    return 0


@njit(parallel=True)
def gather_flat(start, idx, sgn, own, pf, pti, ptj, pbond, out):
    N = out.shape[0]
    for blk in prange((N + PB - 1) // PB):
        i0, i1 = blk * PB, min(N, (blk + 1) * PB)
        acc = np.zeros((PB, 6))
        for t in range(start[i0], start[i1]):
            q = idx[t]
            if not pbond[q]:
                continue
            ib = own[t] - i0
            for c in range(3):
                acc[ib, c] += pf[q, c] if sgn[t] > 0 else -pf[q, c]
                acc[ib, 3 + c] += pti[q, c] if sgn[t] > 0 else ptj[q, c]
        out[i0:i1] = acc[:i1 - i0]
    return 0


def timed(f, args, reset):
    f(*args[:-1], 1)                                  # compile (one sweep)
    reset()
    t = time.perf_counter()
    f(*args)
    el = time.perf_counter() - t
    reset()
    return el


h0, g0 = C.h.copy(), C.g.copy()


def reset():
    C.h[:] = h0
    C.g[:] = g0


M = 20
laws = {"called": law_loop(), "inlined": law_loop(inline="always")}
res = {k: [] for k in laws}
outs = {k: np.zeros((len(P.r), 6)) for k in ("nested", "flat")}
gath = {"nested": gather_nested, "flat": gather_flat}
gres = {k: [] for k in gath}
for _ in range(rounds):
    for k, f in laws.items():
        res[k].append(timed(f, (bq, C.p, C.h, C.g, delta, n, vs, wr, s.dt, M), reset) / M / len(bq) * 1e9)
    for k, f in gath.items():
        args = (C.start, C.idx, C.sgn, C.own, C.f, C.ti, C.tj, C.bond, outs[k])
        f(*args)
        t = time.perf_counter()
        for _ in range(200):
            f(*args)
        gres[k].append((time.perf_counter() - t) / 200 * 1e6)
print(f"DENSE20K after {steps} steps: {len(bq)} bonded of {len(C.ij)} listed pairs, {len(C.idx)} CSR entries; "
      f"{rounds} rounds, alternating")
for k, v in res.items():
    print(f"  law {k:8s} {np.median(v):6.1f} ns per bonded row (rounds: {' '.join(f'{x:.1f}' for x in v)})")
print(f"  law inlined/called {np.median(res['inlined']) / np.median(res['called']):.3f}")
for k, v in gres.items():
    print(f"  gather {k:6s} {np.median(v):6.1f} us per pass (rounds: {' '.join(f'{x:.1f}' for x in v)})")
print(f"  gather flat/nested {np.median(gres['flat']) / np.median(gres['nested']):.3f}; "
      f"equal bit for bit: {np.array_equal(outs['flat'], outs['nested'])}")
