"""TEMPLATE of the many-body engine's contact passes (see agglo/engine.py for the method): the pair pass and
what depends only on the contact models. agglo.kernels.generate() replaces the ``BOUND_BY_GENERATOR``
import with the binding of ``law`` (the composed contact law, templates/law.py, inlined). It takes no
piece of the scene (walls, flows, body forces: templates/many.py, which imports these functions from the
generated module), so the scenes that share contact models share this module and its compiled code: the
pair pass, with the law inlined, is the larger part of a many-body kernel's first-use compile.

State: the named containers of agglo/state.py, as arguments ``P`` (Particles), ``C`` (Pairs), ``E`` (Field).
The kernels take their fields into locals first, so the loops read and write plain arrays (numba lost
stores made inside a prange through a field of a container: tests/test_kernels.py). A contact's ``rel``
row tallies the JKR hysteresis and the energy left in its springs at a break.
"""
import math

import numpy as np
from agglo.jit import hot, inlined, njit, prange

from BOUND_BY_GENERATOR import law
from agglo.contact import layout as L
from agglo.contact.damping import alpha_of_e
from agglo.contact.params import fill_params
from agglo.contact.wrench import NW as NMECH, body_wrench, mechanism_powers, relative_kinematics, sphere_arms
from agglo.materials import M_E, M_E0, M_GAMMA, M_MU, M_NU, M_RHO, M_XI
from agglo.materials import effective_pair
from agglo.partition import PB, min_image
from agglo.state import (NSLIP, R_HYST, R_SPRING, RULE_BREAK_OVERLAP, RULE_DAMP_FACTOR, S_ROLL, S_SLIDE, S_STIFF,
                         S_TWIST, TOT_SLIDE)


@hot
def form_contact(p, h, g, r1, m1, r2, m2, wall_radius, rules):
    """Fill p for a new contact (r2 = inf: wall; wall_radius > 0: cylinder) with the field's ``rules`` (the
    break point, the damping-mass factor) and reset its history."""
    R, meff, E, G, gam, e0, mu, xi = effective_pair(
        r1, m1[M_E], m1[M_NU], m1[M_RHO], m1[M_GAMMA], m1[M_E0], m1[M_MU], m1[M_XI],
        r2, m2[M_E], m2[M_NU], m2[M_RHO], m2[M_GAMMA], m2[M_E0], m2[M_MU], m2[M_XI])
    if wall_radius > 0.0:
        R = r1 * wall_radius / (r1 + wall_radius)
    fill_params(p, R, meff, E, G, gam, mu, xi, alpha_of_e(e0) * rules[RULE_DAMP_FACTOR],
                rules[RULE_BREAK_OVERLAP] != 0.0)
    h[:] = 0.0
    g[:] = 0.0
    h[L.H_BOND] = 1.0
    h[L.H_A] = p[L.P_ATOUCH]


@inlined
def evaluate(p, h, g, delta, n, ai, aj, vi_p, vj_p, wi_p, wj_p, vi_d, vj_d, wi_d, wj_d, dt, new, rel, sc):
    """One contact with torque arms ai, aj: law (or first touch), then the break test. Returns 1 if the bond
    broke. The arms are kept in g with the forces (their power is taken with them). ``sc`` (4, 3) is the
    caller's scratch (no allocation per contact)."""
    vs, wr, vsd, wrd = sc[0], sc[1], sc[2], sc[3]
    relative_kinematics(n, ai, aj, vi_d, vj_d, wi_d, wj_d, vsd, wrd)
    vn = relative_kinematics(n, ai, aj, vi_p, vj_p, wi_p, wj_p, vs, wr)
    g[L.G_ARM], g[L.G_ARM + 1] = ai, aj
    law(p, h, delta, n, vn, vs, vsd, wr, wrd, 0.0 if new else dt, g)     # one call: one inlined copy
    if new:
        h[L.H_UOFF] = g[L.G_UN]          # the bond formed here: its stored energy starts at zero
        g[L.G_UN] = 0.0
        return 0
    if delta <= p[L.P_DBREAK]:
        rel[R_HYST] += g[L.G_UN]
        rel[R_SPRING] += g[L.G_UT] + g[L.G_UR] + g[L.G_UQ]
        h[L.H_BOND] = 0.0
        g[:] = 0.0
        return 1
    return 0


@hot
def boundary_velocity(a, b, v, F, invm, i, out):
    """out = a v + b F/m for particle i (the half-kick velocity sums of the energy tally, formed from the
    stored velocity and force)."""
    for k in range(3):
        out[k] = a * v[i, k] + b * F[i, k] * invm[i]


@njit(cache=True, parallel=True, error_model="numpy")
def pair_pass(P, C, E, h, dt, power):
    """Contacts of the listed pairs C of the particles P (field E). v, w hold the drift velocities v_n+1/2
    and F, T the forces of the previous evaluation (state n); the dampers' predictor v + F/m h is formed
    here, only for pairs in contact.

    Before a pair is re-evaluated, the power of its state-n forces is taken: ``power`` 1 is the opening half
    kick of the first step of a call, against v_n + v_n+1/2 = 2 v - h F/m; 2 is a step boundary inside a
    call, the previous closing half kick plus this opening one, against 4 v_n = 4 v - 4 h F/m (powers are
    linear in the velocities); 0 (initial forces) none. The pairs go in fixed blocks of PB (prange over
    blocks); each block's power sum and its slip dissipation and stiffness work of this step (S_* order)
    go to ``part[block]`` and the blocks are summed in order: the same result for any thread count.
    ``pbond`` (P,) bool mirrors ph[:, H_BOND] (set here when a bond forms or breaks): most listed pairs are
    apart, and one byte per pair is all they cost to skip. Returns the summed powers (NMECH) followed by
    the step's slip and stiffness work (NSLIP)."""
    x, v, w, F, T, invm, invI, r, mat = P.x, P.v, P.w, P.F, P.T, P.invm, P.invI, P.r, P.mat
    pairs, ph, pp, pg, pn, pf, pti, ptj = C.ij, C.h, C.p, C.g, C.n, C.f, C.ti, C.tj
    prel, part = C.rel, C.part
    pbond = C.bond      # a 1-D array stored in the prange: bound alone (tests/test_kernels.py)
    mp, Lb, periodic, rules = E.mp, E.Lb, E.periodic, E.rules
    a, b = (2.0, -h) if power == 1 else (4.0, -4.0 * h)
    L0, L1, L2, per0, per1, per2 = Lb[0], Lb[1], Lb[2], periodic[0], periodic[1], periodic[2]   # (see many.py particle_pass)
    NQ = pairs.shape[0]
    nb = (NQ + PB - 1) // PB
    for blk in prange(nb):
        acc = np.zeros(NMECH)
        slip = np.zeros(NSLIP)
        pw = np.empty(NMECH)
        sc = np.empty((13, 3))           # scratch for the block: no allocation per pair
        vi, vj, wi, wj, vs, wr, n = sc[4], sc[5], sc[6], sc[7], sc[8], sc[9], sc[10]
        vip, vjp, wip, wjp = sc[4], sc[5], sc[6], sc[7]
        for q in range(blk * PB, min(NQ, (blk + 1) * PB)):
            i, j = pairs[q, 0], pairs[q, 1]
            bonded = pbond[q]
            # a pair bonded after the last evaluation is one whose state-n forces do work (a break zeroes them)
            if power > 0 and bonded:
                g = pg[q]
                boundary_velocity(a, b, v, F, invm, i, vi)
                boundary_velocity(a, b, v, F, invm, j, vj)
                boundary_velocity(a, b, w, T, invI, i, wi)
                boundary_velocity(a, b, w, T, invI, j, wj)
                vn = relative_kinematics(pn[q], g[L.G_ARM], g[L.G_ARM + 1], vi, vj, wi, wj, vs, wr)
                mechanism_powers(g, pn[q], vn, vs, wr, pw)
                for k in range(NMECH):
                    acc[k] += pw[k]
            d0 = min_image(x[j, 0] - x[i, 0], L0, per0)
            d1 = min_image(x[j, 1] - x[i, 1], L1, per1)
            d2 = min_image(x[j, 2] - x[i, 2], L2, per2)
            d2sum = d0 * d0 + d1 * d1 + d2 * d2
            rs = r[i] + r[j]
            new = False
            if not bonded:
                if d2sum > rs * rs:
                    continue        # apart (no square root); pf, pti, ptj of an unbonded pair are zero
                form_contact(pp[q], ph[q], pg[q], r[i], mp[mat[i]], r[j], mp[mat[j]], 0.0, rules)
                new = True
                pbond[q] = True
            dist = math.sqrt(d2sum)
            delta = rs - dist
            hh, g, p = ph[q], pg[q], pp[q]
            n[0], n[1], n[2] = d0 / dist, d1 / dist, d2 / dist
            for k in range(3):
                vip[k] = v[i, k] + F[i, k] * invm[i] * h
                vjp[k] = v[j, k] + F[j, k] * invm[j] * h
                wip[k] = w[i, k] + T[i, k] * invI[i] * h
                wjp[k] = w[j, k] + T[j, k] * invI[j] * h
            ai, aj = sphere_arms(r[i], r[j], delta)
            if evaluate(p, hh, g, delta, n, ai, aj, vip, vjp, wip, wjp, v[i], v[j], w[i], w[j], dt, new, prel[q],
                        sc[:4]):
                pbond[q] = False
            slip[S_SLIDE] += g[L.G_DSLIDE]
            slip[S_ROLL] += g[L.G_DROLL]
            slip[S_TWIST] += g[L.G_DTWIST]
            slip[S_STIFF] += g[L.G_ST] + g[L.G_SR] + g[L.G_SQ]
            body_wrench(g, n, ai, aj, pf[q], pti[q], ptj[q])
            pn[q, 0], pn[q, 1], pn[q, 2] = n[0], n[1], n[2]
        for k in range(NMECH):
            part[blk, k] = acc[k]
        for k in range(NSLIP):
            part[blk, NMECH + k] = slip[k]
    tot = np.zeros(NMECH + NSLIP)
    for blk in range(nb):
        if power > 0:
            for k in range(NMECH):
                tot[k] += part[blk, k]
        for k in range(NSLIP):
            tot[NMECH + k] += part[blk, NMECH + k]
    return tot


@hot
def add_pair_pass(tp, work, totals, dt):
    """Add the result ``tp`` of a pair_pass to the tallies: its powers times dt/4 to the work (each is taken
    against a sum of four half-kick velocities, see pair_pass), its slip and stiffness work to the totals."""
    for k in range(NMECH):
        work[k] += tp[k] * 0.25 * dt
    for k in range(NSLIP):
        totals[TOT_SLIDE + k] += tp[NMECH + k]


@hot
def wrap(xk, lo, L, periodic):
    """A coordinate back into [lo, lo + L) on a periodic axis (a particle moves far less than an edge per
    step). Scalars only (see partition.min_image)."""
    if periodic:
        if xk >= lo + L:
            xk -= L
        elif xk < lo:
            xk += L
    return xk


@njit(cache=True, parallel=True, error_model="numpy")
def pair_power(P, C, c):
    """Sum over contacts of each mechanism's power against the half-kick velocity sums ``2 v + c F/m``
    (here c = -dt/2 after the closing kick of a call's last step: v_h + v_n+1), in the blocks of pair_pass."""
    v, w, F, T, invm, invI = P.v, P.w, P.F, P.T, P.invm, P.invI
    pairs, pg, pn, part = C.ij, C.g, C.n, C.part
    NQ = pairs.shape[0]
    nb = (NQ + PB - 1) // PB
    for blk in prange(nb):
        acc = np.zeros(NMECH)
        pw = np.empty(NMECH)
        sc = np.empty((6, 3))
        vi, vj, wi, wj, vs, wr = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5]
        for q in range(blk * PB, min(NQ, (blk + 1) * PB)):
            g = pg[q]
            if g[L.G_A] == 0.0 and g[L.G_FNE] == 0.0:
                continue
            i, j = pairs[q, 0], pairs[q, 1]
            boundary_velocity(2.0, c, v, F, invm, i, vi)
            boundary_velocity(2.0, c, v, F, invm, j, vj)
            boundary_velocity(2.0, c, w, T, invI, i, wi)
            boundary_velocity(2.0, c, w, T, invI, j, wj)
            vn = relative_kinematics(pn[q], g[L.G_ARM], g[L.G_ARM + 1], vi, vj, wi, wj, vs, wr)
            mechanism_powers(g, pn[q], vn, vs, wr, pw)
            for k in range(NMECH):
                acc[k] += pw[k]
        for k in range(NMECH):
            part[blk, k] = acc[k]
    tot = np.zeros(NMECH)
    for blk in range(nb):
        for k in range(NMECH):
            tot[k] += part[blk, k]
    return tot


@njit(cache=True, parallel=True, error_model="numpy")
def kick_drift(P, E, dt, dbuf, busy):
    """The first step of a call: half kick in place (v, w become the drift velocities) and drift x
    (periodic wrap); sets busy (F or T not zero, see many.py particle_pass); returns the largest |v|^2."""
    x, v, w, F, T, invm, invI, alive = P.x, P.v, P.w, P.F, P.T, P.invm, P.invI, P.alive
    lo, Lb, periodic = E.lo, E.Lb, E.periodic
    for i in prange(x.shape[0]):
        v2 = 0.0
        busy[i] = False
        if alive[i]:
            for k in range(3):
                busy[i] = busy[i] or F[i, k] != 0.0 or T[i, k] != 0.0
                v[i, k] += F[i, k] * invm[i] * 0.5 * dt
                w[i, k] += T[i, k] * invI[i] * 0.5 * dt
                x[i, k] = wrap(x[i, k] + v[i, k] * dt, lo[k], Lb[k], periodic[k])
                v2 += v[i, k] * v[i, k]
        dbuf[i] = v2
    return dbuf.max() if x.shape[0] else 0.0


@njit(cache=True, parallel=True, error_model="numpy")
def max_displacement2(P, E, dbuf):
    """The largest squared displacement since the last list build (minimum image)."""
    x, xref, alive, Lb, periodic = P.x, P.xref, P.alive, E.Lb, E.periodic
    for i in prange(x.shape[0]):
        d2 = 0.0
        if alive[i]:
            for k in range(3):
                dd = min_image(x[i, k] - xref[i, k], Lb[k], periodic[k])
                d2 += dd * dd
        dbuf[i] = d2
    return dbuf.max() if x.shape[0] else 0.0
