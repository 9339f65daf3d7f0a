"""Would a batched, vectorised contact evaluation pay? The JKR normal slot over the bonded pairs of DENSE20K
after S steps (default 20000), one by one as the engine runs it, against the same arithmetic over lanes:

    python benchmarks/batched_law.py [S] [R]          # defaults 20000 steps first, 5 rounds

1. ``one by one``: agglo's ``normal_jkr`` (the contact-radius solve, the force, the critical force of the
   friction limits, the stored energy) called on each bonded row, inlined as the many-body kernel has it;
2. ``lanes``: the same operations in the same order written here over arrays of one value per contact
   (structure of arrays), with no call and no early exit, so that the compiler can vectorise the loop:
   every lane runs three Newton steps and keeps its value once it has converged (a mask), which is
   exactly where the scalar solve stops; a lane that would need the solve's cold start,
   its Hertz branch or more steps is counted as left to the scalar solve (none is at this state);
3. ``fill``: what filling those lanes from the contact rows costs (the rows are read in list order), which a
   batched engine would pay each step.
4. the whole law of the benchmark scenes (JKR, damping, sliding, twisting: benchmarks/coag.py's model), once
   as the many-body kernel's composed law (``law`` of the scene's kernel module) on each bonded row and once
   in lanes written here with the same operations, the slip branches of the springs as selects, the
   outputs and the new history in rows of their own; from the same history, one sweep each, outputs and
   histories are compared bit for bit; then both are timed (the rows' sweeps advance the springs, the
   lanes' sweeps each start from the same history; the velocities are the particles' relative ones, for
   the dampers and the springs alike).

Prints ns per contact for each (medians of R rounds of 20 sweeps), how many contacts' outputs are equal bit
for bit between 1 and 2 and between the two forms of 4, and how many packed double square roots or
divisions the machine code of each lanes loop holds. A design trial, not the engine: see
benchmarks/PROFILE.md.
"""
import math
import os
import re
import statistics
import sys
import time

import numpy as np
from numba import njit
from numba.extending import register_jitable

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import bonded_geometry, built_after, counts  # noqa: E402
from agglo.contact import layout as L  # noqa: E402
from agglo.contact.jkr import normal_jkr  # noqa: E402
from agglo.jit import inlined, load_numba  # noqa: E402

SWEEPS = 20
normal = inlined(normal_jkr)
load_numba()
# LLVM's loop vectoriser gives up on a loop that needs more than a few run-time tests that its arrays do not
# overlap ("too many memory checks needed"): the whole law reads and writes some fifty rows. Its limits,
# raised here for this process before anything is compiled; the normal slot alone vectorises without.
import llvmlite.binding as llvm  # noqa: E402
for opt in ("-runtime-memory-check-threshold=4096", "-vectorize-memory-check-threshold=4096"):
    llvm.set_option("", opt)


@njit(error_model="numpy")
def one_by_one(bq, pp, ph, delta, g, sweeps):
    for _ in range(sweeps):
        for t in range(bq.shape[0]):
            q = bq[t]
            normal(pp[q], ph[q], delta[t], g[t])
    return 0


@njit(error_model="numpy")
def fill(bq, pp, ph, lanes, sweeps):
    """lanes (10, n): R, E*, c, s_b, K2, F_C, U0, gamma, U_off, a of the stored history (the first ten rows
    of lanes_of, read from the rows in a compiled loop: what filling the lanes costs)."""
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


@register_jitable
def newton_step(s, active, R, c, sb, d):
    """One step of agglo.contact.jkr.contact_radius's Newton loop on a lane that is ``active`` (a mask)."""
    f = s ** 4 / R - c * s - d
    fp = 4.0 * s ** 3 / R - c
    s_new = s - f / fp
    s_new = s_new if s_new > sb else 0.5 * (s + sb)
    upd = active & (fp > 0.0)
    conv = abs(s_new - s) <= 4e-16 * s
    return (s_new if upd else s), upd & (not conv)


@register_jitable(inline="always")       # left a call, it keeps both lane loops from being vectorised
def jkr_lane(R, E, c, sb, K2, FC, U0, gam, uoff, a_old, d):
    """agglo.contact.jkr's normal_jkr (contact_radius from a warm start, force_of_a, potential_raw) on one
    lane, with selects instead of branches and three masked Newton steps (newton_step). Returns a, F_ne,
    F_crit, U and whether the lane is left to the scalar solve (still active after the three steps, a cold
    start, or Hertz)."""
    s = math.sqrt(a_old)
    clamp = d <= sb ** 4 / R - c * sb
    active = not clamp
    s, active = newton_step(s, active, R, c, sb, d)      # three steps, written out: the loop over the lanes
    s, active = newton_step(s, active, R, c, sb, d)      # must be the innermost one to be vectorised
    s, active = newton_step(s, active, R, c, sb, d)
    s = sb if clamp else s
    a = s * s
    fne = 4.0 * E * a ** 3 / (3.0 * R) - K2 * a * math.sqrt(a)
    U = (8.0 * E * a ** 5 / (15.0 * R * R)
         - 8.0 / 3.0 * math.sqrt(math.pi * gam * E) * a ** 3 * math.sqrt(a) / R
         + 2.0 * math.pi * gam * a * a) - U0 - uoff
    d_a = a * a / R - c * math.sqrt(a)
    U = U + fne * (d - d_a) if d < d_a else U
    left = active | ((not clamp) & (a_old <= sb * sb)) | (c == 0.0)
    return a, fne, abs(fne + 2.0 * FC), U, left


@njit(error_model="numpy")
def in_lanes(X, delta, out, left, sweeps):
    """The JKR normal slot over lanes: X (NIN, n) the inputs of lanes_of (its first ten rows are the slot's);
    out (4, n): a, F_ne, F_crit, U."""
    n = X.shape[1]
    for _ in range(sweeps):
        for k in range(n):
            a, fne, fcrit, U, lf = jkr_lane(X[0, k], X[1, k], X[2, k], X[3, k], X[4, k], X[5, k], X[6, k],
                                            X[7, k], X[8, k], X[9, k], delta[k])
            out[0, k], out[1, k], out[2, k], out[3, k] = a, fne, fcrit, U
            left[k] = lf
    return 0


# the lanes of the whole law: inputs (parameters, history, kinematics) and outputs, one row each
IN = ("R E c sb K2 FC U0 gamma uoff a meff alpha G mu x0 x1 x2 phi delta n0 n1 n2 vn vs0 vs1 vs2 w0 w1 w2"
      .split())
OUT = ("A FNE FCRIT UN ETA FND FTS0 FTS1 FTS2 FTD0 FTD1 FTD2 FTF0 FTF1 FTF2 UT DSLIDE ST MQS MQD UQ DTWIST SQ"
       .split())
NIN, NOUT = len(IN), len(OUT)


def whole_one_by_one(law):
    """A loop calling the composed law ``law`` (the kernel module's, inlined) on each bonded row."""
    @njit(error_model="numpy")
    def run(bq, pp, ph, pg, delta, n, vn, vs, wr, dt, sweeps):
        for _ in range(sweeps):
            for t in range(bq.shape[0]):
                q = bq[t]
                law(pp[q], ph[q], delta[t], n[t], vn[t], vs[t], vs[t], wr[t], wr[t], dt, pg[q])
        return 0
    return run


def lanes_of(C, bq, n, delta, vn, vs, wr):
    """The inputs of whole_in_lanes (IN order) from the rows of the bonded pairs bq."""
    p, h = C.p[bq], C.h[bq]
    cols = [p[:, L.P_R], p[:, L.P_EEFF], p[:, L.P_C], p[:, L.P_SB], p[:, L.P_K2], p[:, L.P_FC], p[:, L.P_U0],
            p[:, L.P_GAMMA], h[:, L.H_UOFF], h[:, L.H_A], p[:, L.P_MEFF], p[:, L.P_ALPHA], p[:, L.P_GEFF],
            p[:, L.P_MU], h[:, L.H_XT], h[:, L.H_XT + 1], h[:, L.H_XT + 2], h[:, L.H_PHI], delta,
            n[:, 0], n[:, 1], n[:, 2], vn, vs[:, 0], vs[:, 1], vs[:, 2], wr[:, 0], wr[:, 1], wr[:, 2]]
    return np.ascontiguousarray(np.array(cols))


@njit(error_model="numpy")
def whole_in_lanes(X, Y, dt, sweeps):
    """agglo.contact's normal_jkr, damping_viscous, sliding_spring and twisting_spring (rolling off), with
    the composed law's h[A] = a, over lanes: X (len(IN), n) the inputs, read only; Y (len(OUT) + 5, n) the
    outputs, then the new history x0, x1, x2, phi, a (so a sweep reads no value it wrote)."""
    n = X.shape[1]
    for _ in range(sweeps):
        for k in range(n):
            E, a_old = X[1, k], X[9, k]
            a, fne, fcrit, U, _ = jkr_lane(X[0, k], E, X[2, k], X[3, k], X[4, k], X[5, k], X[6, k], X[7, k],
                                           X[8, k], a_old, X[18, k])
            # damping
            eta = X[11, k] * math.sqrt(X[10, k] * 4.0 / 3.0 * E * a)
            fnd = eta * X[22, k]
            # sliding: keep_in_plane, trial spring, slip, spring_step_energy
            G, mu = X[12, k], X[13, k]
            n0, n1, n2 = X[19, k], X[20, k], X[21, k]
            v0, v1, v2 = X[23, k], X[24, k], X[25, k]
            kk = 8.0 * G * a
            k_old = 8.0 * G * a_old
            x0, x1, x2 = X[14, k], X[15, k], X[16, k]
            old = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            dn = x0 * n0 + x1 * n1 + x2 * n2
            y0, y1, y2 = x0 - dn * n0, x1 - dn * n1, x2 - dn * n2
            new = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
            ratio = old / new
            sc = ratio if new > 0.0 else 0.0
            keep = old == 0.0
            o0 = x0 if keep else y0 * sc
            o1 = x1 if keep else y1 * sc
            o2 = x2 if keep else y2 * sc
            t0, t1, t2 = o0 + v0 * dt, o1 + v1 * dt, o2 + v2 * dt
            fd0, fd1, fd2 = -eta * v0, -eta * v1, -eta * v2
            fs0, fs1, fs2 = -kk * t0, -kk * t1, -kk * t2
            f0, f1, f2 = fs0 + fd0, fs1 + fd1, fs2 + fd2
            fmag = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            lim = mu * fcrit
            slip = (kk != 0.0) & (fmag > lim)
            sl = lim / fmag
            reset = slip & (kk * math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) >= lim)
            rest = slip & (not reset)
            r0, r1, r2 = f0 * sl, f1 * sl, f2 * sl
            zero = kk == 0.0
            q0, q1, q2 = -r0 / kk, -r1 / kk, -r2 / kk
            xs0 = 0.0 if zero else (q0 if reset else t0)
            xs1 = 0.0 if zero else (q1 if reset else t1)
            xs2 = 0.0 if zero else (q2 if reset else t2)
            ff0 = r0 - fs0 if rest else 0.0
            ff1 = r1 - fs1 if rest else 0.0
            ff2 = r2 - fs2 if rest else 0.0
            fs0 = 0.0 if zero else (r0 if reset else fs0)
            fs1 = 0.0 if zero else (r1 if reset else fs1)
            fs2 = 0.0 if zero else (r2 if reset else fs2)
            fd0 = 0.0 if (zero | slip) else fd0
            fd1 = 0.0 if (zero | slip) else fd1
            fd2 = 0.0 if (zero | slip) else fd2
            ST = 0.5 * (kk - k_old) * (o0 * xs0 + o1 * xs1 + o2 * xs2)
            DS = 0.5 * ((k_old * o0 + kk * xs0) * (t0 - xs0) + (k_old * o1 + kk * xs1) * (t1 - xs1)
                        + (k_old * o2 + kk * xs2) * (t2 - xs2))
            UT = 0.5 * kk * (xs0 * xs0 + xs1 * xs1 + xs2 * xs2)
            # twisting
            kq = 4.0 * G * a ** 3
            kq_old = 4.0 * G * a_old ** 3
            phi_old = X[17, k]
            w0, w1, w2 = X[26, k], X[27, k], X[28, k]
            rate = w0 * n0 + w1 * n1 + w2 * n2
            rate_d = w0 * n0 + w1 * n1 + w2 * n2
            phi_tr = phi_old + rate_d * dt
            ms = -kq * phi_tr
            md = -eta * a * a / 2.0 * rate
            m = ms + md
            qlim = 2.0 / 3.0 * a * mu * fcrit
            qzero = kq == 0.0
            qslip = (not qzero) & (abs(m) > qlim)
            ml = qlim if m > 0.0 else -qlim
            qreset = qslip & (kq * abs(phi_tr) >= qlim)
            phr = -ml / kq
            phi = 0.0 if qzero else (phr if qreset else phi_tr)
            mdr = ml - ms
            md = 0.0 if (qzero | qreset) else (mdr if qslip else md)
            ms = 0.0 if qzero else (ml if qreset else ms)
            SQ = 0.5 * (kq - kq_old) * (phi_old * phi + 0.0 * 0.0 + 0.0 * 0.0)
            DQ = 0.5 * ((kq_old * phi_old + kq * phi) * (phi_tr - phi) + (kq_old * 0.0 + kq * 0.0) * (0.0 - 0.0)
                        + (kq_old * 0.0 + kq * 0.0) * (0.0 - 0.0))
            # outputs and history
            Y[0, k], Y[1, k], Y[2, k], Y[3, k], Y[4, k], Y[5, k] = a, fne, fcrit, U, eta, fnd
            Y[6, k], Y[7, k], Y[8, k] = fs0, fs1, fs2
            Y[9, k], Y[10, k], Y[11, k] = fd0, fd1, fd2
            Y[12, k], Y[13, k], Y[14, k] = ff0, ff1, ff2
            Y[15, k], Y[16, k], Y[17, k] = UT, DS, ST
            Y[18, k], Y[19, k], Y[20, k], Y[21, k], Y[22, k] = ms, md, 0.5 * kq * phi * phi, DQ, SQ
            Y[NOUT, k], Y[NOUT + 1, k], Y[NOUT + 2, k], Y[NOUT + 3, k], Y[NOUT + 4, k] = xs0, xs1, xs2, phi, a
    return 0


def packed_ops(f):
    """Packed double square roots and divisions in the machine code of compiled function ``f``."""
    return len(re.findall(r"\bv?(sqrt|div)pd\b", "".join(f.inspect_asm().values())))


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
    P = s.particles
    bq, nrm, delta = bonded_geometry(s)
    n = len(bq)
    i, j = C.ij[bq, 0], C.ij[bq, 1]
    vs, wr = P.v[j] - P.v[i], P.w[j] - P.w[i]
    vn = (vs * nrm).sum(1)
    X = lanes_of(C, bq, nrm, delta, vn, vs, wr)
    g = np.zeros((n, L.NG))
    lanes = np.zeros((10, n))
    out = np.zeros((4, n))
    left = np.zeros(n, np.bool_)
    t1 = median_ns(one_by_one, (bq, C.p, C.h, delta, g, SWEEPS), n, rounds)
    t2 = median_ns(in_lanes, (X, delta, out, left, SWEEPS), n, rounds)
    t3 = median_ns(fill, (bq, C.p, C.h, lanes, SWEEPS), n, rounds)
    assert np.array_equal(lanes, X[:10])          # the fill timed is the lanes' own first ten rows
    ref = g[:, [L.G_A, L.G_FNE, L.G_FCRIT, L.G_UN]].T
    same = int(np.all(ref == out, axis=0).sum())
    rel = float(np.max(np.abs(ref - out) / np.maximum(np.abs(ref), 1e-300)))
    # 4. the whole law
    h0, g0 = C.h.copy(), C.g.copy()
    whole = whole_one_by_one(s.contact_kernel.law)
    whole(bq, C.p, C.h, C.g, delta, nrm, vn, vs, wr, s.dt, 1)
    Y = np.zeros((NOUT + 5, n))
    whole_in_lanes(X, Y, s.dt, 1)
    gcols = [L.G_A, L.G_FNE, L.G_FCRIT, L.G_UN, L.G_ETA, L.G_FND] + [L.G_FTS + m for m in range(3)] + \
        [L.G_FTD + m for m in range(3)] + [L.G_FTF + m for m in range(3)] + \
        [L.G_UT, L.G_DSLIDE, L.G_ST, L.G_MQS, L.G_MQD, L.G_UQ, L.G_DTWIST, L.G_SQ]
    hist = np.array([C.h[bq, L.H_XT], C.h[bq, L.H_XT + 1], C.h[bq, L.H_XT + 2], C.h[bq, L.H_PHI], C.h[bq, L.H_A]])
    same_whole = int((np.all(C.g[bq][:, gcols].T == Y[:NOUT], axis=0) & np.all(hist == Y[NOUT:], axis=0)).sum())
    slipping = int((np.abs(C.g[bq, L.G_FTF]) > 0).sum())
    w1, w2 = [], []
    for _ in range(rounds):
        C.h[:], C.g[:] = h0, g0
        t = time.perf_counter()
        whole(bq, C.p, C.h, C.g, delta, nrm, vn, vs, wr, s.dt, SWEEPS)
        w1.append((time.perf_counter() - t) / SWEEPS / n * 1e9)
        t = time.perf_counter()
        whole_in_lanes(X, Y, s.dt, SWEEPS)
        w2.append((time.perf_counter() - t) / SWEEPS / n * 1e9)
    w1, w2 = statistics.median(w1), statistics.median(w2)
    packed = packed_ops(in_lanes)
    print(f"dense20k after {steps} steps: {n} contacts; 1 thread, medians of {rounds} rounds of {SWEEPS} sweeps")
    print(f"  one by one (the engine's normal_jkr) {t1:6.1f} ns per contact")
    print(f"  lanes                                {t2:6.1f} ns per contact ({t2 / t1:.2f}x); {int(left.sum())} "
          f"left to the scalar solve; {packed} packed sqrt/div instructions in its loop")
    print(f"  filling the lanes from the rows      {t3:6.1f} ns per contact")
    print(f"  outputs equal bit for bit in {same} of {n} contacts (largest relative difference {rel:.2e})")
    print(f"the whole law (JKR, damping, sliding, twisting): one by one {w1:.1f}, in lanes {w2:.1f} ns per contact "
          f"({w2 / w1:.2f}x, {packed_ops(whole_in_lanes)} packed sqrt/div instructions in its loop); outputs and "
          f"history equal bit for bit in {same_whole} of {n} contacts after one sweep ({slipping} of them "
          f"carrying a friction force)")


if __name__ == "__main__":
    main()
