"""TEMPLATE of the pair integrator (see agglo/pair.py for the method). Not imported as it is:
agglo.kernels.generate() writes it into a module with ``law`` (the composed contact law) and ``IS_WALL``
bound in place of the ``BOUND_BY_GENERATOR`` import, so numba can cache the result on disk like any
module-level function."""
import math

import numpy as np
from agglo.jit import njit

from BOUND_BY_GENERATOR import IS_WALL, law

from agglo.contact import layout as L
from agglo.contact.wrench import (NW, W_ND, W_QD, W_RD, W_TD, W_TF, body_wrench, mechanism_powers, relative_kinematics,
                                  sphere_arms, wall_arm)
from agglo.pair_layout import (BREAK_APPROACH, C_A, C_CLOSURE, C_DELTA, C_DHYST, C_DND, C_DROLL, C_DSLIDE,
                               C_DTD, C_DTWIST, C_FND, C_FNE, C_FT, C_KE, C_MROLL, C_ROLL, C_SLIDEPATH, C_T, C_TWIST,
                               C_U, C_XIT, O_AMAX, O_DMAX, O_KE, O_KE0, O_NB, O_NREC, O_STATUS, O_STEPS, O_T, O_U,
                               O_WSUM, RAMP_LEVELS, REBOUND, STICK, STICK_UNPROVED, T_HYST, T_ND, T_ROLL, T_SLIDE,
                               T_STIFF, T_TD, T_TWIST)


@njit(cache=True)
def geometry(X, Y, r0, r1, n):
    """Overlap and unit normal (body 0 to body 1) at positions X + Y: X the positions at first touch, Y the
    displacements since. The overlap is r0 + r1 - |D0 + dD| (D0 = X1 - X0, dD = Y1 - Y0), formed as
    (r0 + r1 - |D0|) - (2 D0.dD + dD.dD) / (|D0 + dD| + |D0|), so that it keeps its own relative precision:
    r0 + r1 - |D| from the positions alone loses every digit of the overlap below one unit of round-off of
    the distance, 1.7e-18 m at a radius of 1 cm."""
    if IS_WALL:                       # plane x = 0, body 0 on the x < 0 side
        n[0], n[1], n[2] = 1.0, 0.0, 0.0
        return (r0 + X[0, 0]) + Y[0, 0]
    a0, a1, a2 = X[1, 0] - X[0, 0], X[1, 1] - X[0, 1], X[1, 2] - X[0, 2]
    e0, e1, e2 = Y[1, 0] - Y[0, 0], Y[1, 1] - Y[0, 1], Y[1, 2] - Y[0, 2]
    d0, d1, d2 = a0 + e0, a1 + e1, a2 + e2
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    dist0 = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    n[0], n[1], n[2] = d0 / dist, d1 / dist, d2 / dist
    return (r0 + r1 - dist0) - (2.0 * (a0 * e0 + a1 * e1 + a2 * e2) + e0 * e0 + e1 * e1 + e2 * e2) / (dist + dist0)

@njit(cache=True)
def set_arms(r0, r1, delta, arm):
    """The torque arms at overlap delta (agglo.contact.wrench: they meet at the contact point)."""
    if IS_WALL:
        arm[0], arm[1] = wall_arm(r0, 0.0, delta), 0.0
    else:
        arm[0], arm[1] = sphere_arms(r0, r1, delta)


@njit(cache=True)
def delta_after(X, Y, V, F, invm, r0, r1, tau, Yt, n):
    """The overlap after a drift of tau from displacements Y (see geometry); Yt, n are scratch."""
    for b in range(2):
        s = 1.0 if b == 0 else -1.0
        for d in range(3):
            Yt[b, d] = Y[b, d] + (V[b, d] + s * F[d] * invm[b] * 0.5 * tau) * tau
    return geometry(X, Yt, r0, r1, n)

@njit(cache=True)
def kick(V, W, F, Ti, Tj, invm, invI, h, Vout, Wout):
    """Vout = V + F/m h, Wout = W + T/I h for both bodies (j feels -F)."""
    for d in range(3):
        Vout[0, d] = V[0, d] + F[d] * invm[0] * h
        Vout[1, d] = V[1, d] - F[d] * invm[1] * h
        Wout[0, d] = W[0, d] + Ti[d] * invI[0] * h
        Wout[1, d] = W[1, d] + Tj[d] * invI[1] * h


@njit(cache=True)
def kinetic(V, W, invm, invI):
    e = 0.0
    for b in range(2):
        if invm[b] > 0.0:
            e += 0.5 * (V[b, 0] ** 2 + V[b, 1] ** 2 + V[b, 2] ** 2) / invm[b]
        if invI[b] > 0.0:
            e += 0.5 * (W[b, 0] ** 2 + W[b, 1] ** 2 + W[b, 2] ** 2) / invI[b]
    return e

@njit(cache=True)
def free_energy_bound(X, V, W, invm, invI, d_break):
    """CM-frame kinetic energy minus the least rotational energy at the break separation."""
    T = kinetic(V, W, invm, invI)
    if IS_WALL:
        return T
    m0, m1 = 1.0 / invm[0], 1.0 / invm[1]
    M = m0 + m1
    vc = (m0 * V[0] + m1 * V[1]) / M
    xc = (m0 * X[0] + m1 * X[1]) / M
    T -= 0.5 * M * (vc[0] ** 2 + vc[1] ** 2 + vc[2] ** 2)
    Lx = Ly = Lz = 0.0
    for b in range(2):
        m = 1.0 / invm[b]
        r = X[b] - xc
        u = V[b] - vc
        Lx += m * (r[1] * u[2] - r[2] * u[1]) + W[b, 0] / invI[b]
        Ly += m * (r[2] * u[0] - r[0] * u[2]) + W[b, 1] / invI[b]
        Lz += m * (r[0] * u[1] - r[1] * u[0]) + W[b, 2] / invI[b]
    J = 1.0 / invI[0] + 1.0 / invI[1] + m0 * m1 / M * d_break * d_break
    return T - 0.5 * (Lx * Lx + Ly * Ly + Lz * Lz) / J

@njit(cache=True)
def run(X, V, W, invm, invI, rad, p, dt, t_max, max_steps, rec_every, rec, tally, out):
    h = np.zeros(L.NH)
    g = np.zeros(L.NG)
    g_old = np.zeros(L.NG)
    n = np.zeros(3)
    n_old = np.zeros(3)
    arm = np.zeros(2)
    arm_old = np.zeros(2)
    n_tmp = np.zeros(3)
    F = np.zeros(3)
    Ti = np.zeros(3)
    Tj = np.zeros(3)
    vs = np.zeros(3)
    wr = np.zeros(3)
    vsd = np.zeros(3)
    wrd = np.zeros(3)
    Vh = np.zeros((2, 3))
    Wh = np.zeros((2, 3))
    Vp = np.zeros((2, 3))
    Wp = np.zeros((2, 3))
    Vs = np.zeros((2, 3))
    Ws = np.zeros((2, 3))
    Y = np.zeros((2, 3))         # displacements since first touch (X keeps the positions at touch: geometry)
    Yt = np.zeros((2, 3))
    Xc = np.zeros((2, 3))
    P1 = np.zeros(NW)
    P2 = np.zeros(NW)
    work = np.zeros(NW)
    r0, r1 = rad[0], rad[1]
    dbreak = p[L.P_DBREAK]
    d_sep = r0 + r1 - dbreak
    # the run starts at first touch: bonded, a = a_touch, springs relaxed
    h[L.H_BOND] = 1.0
    h[L.H_A] = p[L.P_ATOUCH]
    delta = geometry(X, Y, r0, r1, n)
    set_arms(r0, r1, delta, arm)
    vn = relative_kinematics(n, arm[0], arm[1], V[0], V[1], W[0], W[1], vs, wr)
    law(p, h, delta, n, vn, vs, vs, wr, wr, 0.0, g)
    body_wrench(g, n, arm[0], arm[1], F, Ti, Tj)
    ke0 = kinetic(V, W, invm, invI)
    out[O_KE0] = ke0
    t = 0.0
    step = 0
    nrec = 0
    dmax = delta
    amax = g[L.G_A]
    slide_path = 0.0
    status = STICK_UNPROVED
    tau_min = dt * 2.0 ** -RAMP_LEVELS
    while True:
        # step control: ramp up from first touch, and approach the break point geometrically, so the
        # Verlet modified-energy offset (~ tau^2) is small where the run starts and ends
        tau = min(dt, tau_min * 2.0 ** min(step, RAMP_LEVELS))     # (capped: 2.0 ** 1024 overflows in Python)
        vn_now = relative_kinematics(n, arm[0], arm[1], V[0], V[1], W[0], W[1], vsd, wrd)
        if vn_now < 0.0:
            tau = min(tau, max(tau_min, BREAK_APPROACH * (delta - dbreak) / -vn_now))
        broke = False
        if delta_after(X, Y, V, F, invm, r0, r1, tau, Yt, n_tmp) <= dbreak:
            # Illinois (regula falsi) on tau in (0, dt]
            a_, b_ = 0.0, tau
            fa, fb = delta - dbreak, delta_after(X, Y, V, F, invm, r0, r1, tau, Yt, n_tmp) - dbreak
            side = 0
            for _ in range(100):
                c_ = (a_ * fb - b_ * fa) / (fb - fa)
                fc = delta_after(X, Y, V, F, invm, r0, r1, c_, Yt, n_tmp) - dbreak
                if fc > 0.0:
                    a_, fa = c_, fc
                    if side == 1:
                        fb *= 0.5
                    side = 1
                else:
                    b_, fb = c_, fc
                    if side == -1:
                        fa *= 0.5
                    side = -1
                if b_ - a_ <= 1e-15 * tau or fc == 0.0:
                    break
            tau = b_
            broke = True
        # ---- one kick-drift-kick (sub-)step of length tau
        g_old[:] = g
        n_old[:] = n
        arm_old[:] = arm
        kick(V, W, F, Ti, Tj, invm, invI, 0.5 * tau, Vh, Wh)      # first half kick
        kick(Vh, Wh, F, Ti, Tj, invm, invI, 0.5 * tau, Vp, Wp)    # predictor v + a tau for the dampers
        for b in range(2):
            for d in range(3):
                Y[b, d] += Vh[b, d] * tau
        Vs[:] = V + Vh
        Ws[:] = W + Wh
        vn = relative_kinematics(n_old, arm_old[0], arm_old[1], Vs[0], Vs[1], Ws[0], Ws[1], vs, wr)
        mechanism_powers(g_old, n_old, vn, vs, wr, P1)
        delta = geometry(X, Y, r0, r1, n)
        set_arms(r0, r1, delta, arm)
        relative_kinematics(n, arm[0], arm[1], Vh[0], Vh[1], Wh[0], Wh[1], vsd, wrd)
        vn = relative_kinematics(n, arm[0], arm[1], Vp[0], Vp[1], Wp[0], Wp[1], vs, wr)
        law(p, h, delta, n, vn, vs, vsd, wr, wrd, tau, g)
        body_wrench(g, n, arm[0], arm[1], F, Ti, Tj)
        kick(Vh, Wh, F, Ti, Tj, invm, invI, 0.5 * tau, V, W)      # second half kick
        Vs[:] = V + Vh
        Ws[:] = W + Wh
        vn = relative_kinematics(n, arm[0], arm[1], Vs[0], Vs[1], Ws[0], Ws[1], vs, wr)
        mechanism_powers(g, n, vn, vs, wr, P2)
        for k in range(NW):
            work[k] += (P1[k] + P2[k]) * 0.25 * tau
        tally[T_SLIDE] += g[L.G_DSLIDE]
        tally[T_ROLL] += g[L.G_DROLL]
        tally[T_TWIST] += g[L.G_DTWIST]
        tally[T_STIFF] += g[L.G_ST] + g[L.G_SR] + g[L.G_SQ]
        t += tau
        step += 1
        slide_path += math.sqrt(vsd[0] ** 2 + vsd[1] ** 2 + vsd[2] ** 2) * tau
        if delta > dmax:
            dmax = delta
            amax = g[L.G_A]
        # ---- tallies of the damping works
        tally[T_ND] = -work[W_ND]
        tally[T_TD] = -work[W_TD]
        ke = kinetic(V, W, invm, invI)
        U = g[L.G_UN] + g[L.G_UT] + g[L.G_UR] + g[L.G_UQ]
        if broke:
            # the bond breaks: the energy still stored is left behind in its mechanism
            tally[T_HYST] += g[L.G_UN]
            tally[T_SLIDE] += g[L.G_UT]
            tally[T_ROLL] += g[L.G_UR]
            tally[T_TWIST] += g[L.G_UQ]
            U = 0.0
            h[L.H_BOND] = 0.0
            status = REBOUND
        if rec_every > 0 and nrec < rec.shape[0] and (step % rec_every == 0 or broke):
            r = rec[nrec]
            r[C_T], r[C_DELTA], r[C_A], r[C_FNE], r[C_FND] = t, delta, g[L.G_A], g[L.G_FNE], g[L.G_FND]
            r[C_FT] = math.sqrt((g[L.G_FTS] + g[L.G_FTD] + g[L.G_FTF]) ** 2
                                + (g[L.G_FTS + 1] + g[L.G_FTD + 1] + g[L.G_FTF + 1]) ** 2
                                + (g[L.G_FTS + 2] + g[L.G_FTD + 2] + g[L.G_FTF + 2]) ** 2)
            r[C_XIT] = math.sqrt(h[L.H_XT] ** 2 + h[L.H_XT + 1] ** 2 + h[L.H_XT + 2] ** 2)
            r[C_ROLL] = math.sqrt(h[L.H_XR] ** 2 + h[L.H_XR + 1] ** 2 + h[L.H_XR + 2] ** 2) / p[L.P_R]
            r[C_TWIST] = h[L.H_PHI]
            r[C_KE], r[C_U] = ke, U
            r[C_DND] = tally[T_ND]
            r[C_DTD] = tally[T_TD]
            r[C_DSLIDE] = tally[T_SLIDE] - work[W_TF]
            r[C_DROLL] = tally[T_ROLL] - work[W_RD]
            r[C_DTWIST] = tally[T_TWIST] - work[W_QD]
            r[C_DHYST] = tally[T_HYST]
            r[C_SLIDEPATH] = slide_path
            r[C_MROLL] = math.sqrt((g[L.G_MRS] + g[L.G_MRD]) ** 2 + (g[L.G_MRS + 1] + g[L.G_MRD + 1]) ** 2
                                   + (g[L.G_MRS + 2] + g[L.G_MRD + 2]) ** 2)
            r[C_CLOSURE] = (ke + U + r[C_DND] + r[C_DTD] + r[C_DSLIDE] + r[C_DROLL] + r[C_DTWIST] + r[C_DHYST]
                            - tally[T_STIFF] - ke0)
            nrec += 1
        if broke:
            break
        if t >= t_max or step >= max_steps:
            break
        if g[L.G_A] > 0.0:
            f = (amax / g[L.G_A]) ** 3
            for b in range(2):
                for d in range(3):
                    Xc[b, d] = X[b, d] + Y[b, d]
            spare = free_energy_bound(Xc, V, W, invm, invI, d_sep) + g[L.G_UN] \
                + f * (g[L.G_UT] + g[L.G_UR] + g[L.G_UQ]) - p[L.P_UBREAK]
            if spare < 0.0:
                status = STICK
                break
    tally[T_SLIDE] -= work[W_TF]
    tally[T_ROLL] -= work[W_RD]
    tally[T_TWIST] -= work[W_QD]
    for b in range(2):
        for d in range(3):
            X[b, d] += Y[b, d]
    out[O_STATUS] = status
    out[O_STEPS] = step
    out[O_T] = t
    out[O_DMAX] = dmax
    out[O_AMAX] = amax
    out[O_NREC] = nrec
    out[O_NB], out[O_NB + 1], out[O_NB + 2] = n[0], n[1], n[2]
    out[O_KE] = kinetic(V, W, invm, invI)
    out[O_WSUM] = work.sum()
    out[O_U] = 0.0 if status == REBOUND else g[L.G_UN] + g[L.G_UT] + g[L.G_UR] + g[L.G_UQ]
