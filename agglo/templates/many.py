"""TEMPLATE of the many-body step (see agglo/engine.py for the method): the particle pass and the step loop.
agglo.kernels.generate() replaces the ``BOUND_BY_GENERATOR`` import with the bindings of ``flow`` (the
selected flow; a stub when there is no fluid), of the contact passes (the module generated from
templates/contacts.py for the scene's contact models: pair_pass and the functions named with it) and the
compile-time constants HAS_WALLS, HAS_GRAVITY, HAS_DRAG, HAS_BROWNIAN, HAS_BODY (any of the three),
FINITE_RE. A piece that is off is a False constant, so numba removes its code: it costs nothing. What only
changes the values a contact is formed with (where a bond breaks, the damping mass, LAMMPS 2025's region
walls: the field's ``rules``, agglo/state.py) is read at formation, as a material's values are: it does not
make another kernel.

State: the named containers of agglo/state.py, as arguments ``P`` (Particles), ``C`` (Pairs), ``W``
(Walls), ``T`` (Tallies: in advance only; elsewhere ``T`` is the torque array P.T), ``E`` (Field). The kernels take
their fields into locals first, so the loops read and write plain arrays (numba lost stores made
inside a prange through a field of a container: tests/test_kernels.py). Energy: ``work`` (NMECH + 1) accumulates
the kick-drift-kick work of every mechanism and of the body forces (W_BODY); a contact's ``rel`` row the
JKR hysteresis and the energy left in its springs at a break.
"""
import math

import numpy as np
from agglo.jit import hot, njit, prange

from BOUND_BY_GENERATOR import (FINITE_RE, HAS_BODY, HAS_BROWNIAN, HAS_DRAG, HAS_GRAVITY, HAS_WALLS,
                                add_pair_pass, boundary_velocity, evaluate, flow,
                                form_contact, kick_drift, max_displacement2, pair_pass, pair_power, wrap)
from agglo.contact import layout as L
from agglo.contact.wrench import NW as NMECH, body_wrench, mechanism_powers, relative_kinematics, wall_arm
from agglo.fluid import K_B, cunningham, normal_deviate
from agglo.partition import PB
from agglo.state import (GAS_MFP, GAS_MU, GAS_RHO, GAS_T, RULE_REGION_WALLS, S_ROLL, S_SLIDE, S_STIFF, S_TWIST,
                         TRAV_BOUND, TRAV_REBUILD, W_BODY)
from agglo.walls import CYLINDER, lammps_region_wall, wall_contact, wall_gap


@hot
def break_at_zero_overlap(p):
    """A wall contact as LAMMPS 22 Jul 2025's fix wall/gran/region has it (agglo.walls.lammps_region_wall: the
    fix searches contacts within radius + GranSubModNormalJKR::pulloff_distance(radius, 0) = radius): the bond
    ends where the surfaces part, delta_break = 0, at a_break = a_touch (delta(a_touch) = 0), where the
    stored energy U(a_touch) = 0 (U_break = 0): no neck, and no hysteresis beyond the step's overshoot."""
    p[L.P_DBREAK] = 0.0
    p[L.P_ABREAK] = p[L.P_ATOUCH]
    p[L.P_UBREAK] = 0.0


@njit(cache=True, parallel=True, error_model="numpy")
def particle_pass(P, C, W, dbuf, busy, E, step, dt, drift, power):
    """Per particle of P: gather its pair forces, its wall contacts, body forces, then (in a step, power > 0;
    power 0 is the initial forces) the closing half kick v += F/m dt/2 in place (v, w hold the drift velocities on entry; the dampers' predictor
    v + F_old/m dt/2 is formed first, as scalars); then (if drift) the next step's opening half kick and
    drift (periodic wrap). One pass over the particles per step. Walls and body forces: the power of
    their state-n forces is taken first, as in pair_pass (``power``).

    The particles go in fixed blocks of PB (prange over blocks): each block has its scratch (no allocation
    per particle or contact), puts its power sum in ``wpart[block]`` and its largest |v|^2 after the drift in
    ``dbuf[block]``; the blocks are summed in order (the same for any thread count). Each particle writes
    only its own rows. ``busy`` (N) bool holds "F or T not zero" on entry (kick_drift sets it) and on exit:
    with no bonded pair now and busy down, a particle only drifts, without reading its F and T rows.
    Returns (the summed wall and body-force powers, the largest |v|^2)."""
    x, v, w, F, T, fb, r, invm, invI = P.x, P.v, P.w, P.F, P.T, P.fb, P.r, P.invm, P.invI
    mat, alive = P.mat, P.alive
    csr_start, csr_idx, csr_sgn, csr_own, pf, pti, ptj, pbond = C.start, C.idx, C.sgn, C.own, C.f, C.ti, C.tj, C.bond
    wgeom, wmat, wh, wpp, wg, wn, wrel, wslip, wpart = W.geom, W.mat, W.h, W.p, W.g, W.n, W.rel, W.slip, W.part
    mp, lo, Lb, periodic, gvec, fp, grid, gas, seed = E.mp, E.lo, E.Lb, E.periodic, E.gvec, E.fp, E.grid, E.gas, E.seed
    rules = E.rules
    zero = np.zeros(3)
    h = 0.5 * dt
    a, b = (2.0, -h) if power == 1 else (4.0, -4.0 * h)
    # closing plus next opening half kick. (The closing kick goes with power > 0 and is not an argument of its
    # own: the step loop passed it as the constant True, and numba compiled the pass twice, for the literal
    # and for the bool of the initial forces' call from Python.)
    ck = (h if power > 0 else 0.0) + (h if drift else 0.0)
    cx = dt if drift else 0.0
    # the domain's scalars as locals: read from arrays after the stores of each particle, they were loaded
    # again for every particle (the compiler cannot rule out that a store changed them)
    lo0, lo1, lo2, L0, L1, L2 = lo[0], lo[1], lo[2], Lb[0], Lb[1], Lb[2]
    per0, per1, per2 = periodic[0], periodic[1], periodic[2]
    N = x.shape[0]
    nb = (N + PB - 1) // PB
    for blk in prange(nb):
        sc = np.empty((16, 3))
        u, n, vpi, wpi, Fw, Tw, Tj = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5], sc[6]
        esc = sc[7:11]
        acc = np.zeros(NMECH + 1)
        pw = np.empty(NMECH)
        vmax2 = 0.0
        i0, i1 = blk * PB, min(N, (blk + 1) * PB)
        # the block's pair forces and torques, gathered in one flat walk over its CSR entries (each
        # particle's in pair order, as a loop per particle would add them): columns f, t, bond count
        fsum = np.zeros((PB, 7))
        for t in range(csr_start[i0], csr_start[i1]):
            q = csr_idx[t]
            if not pbond[q]:
                continue        # apart: its pf, pti, ptj are zero (one byte read instead of three rows)
            ib = csr_own[t] - i0
            if csr_sgn[t] > 0:
                for c in range(3):
                    fsum[ib, c] += pf[q, c]
                    fsum[ib, 3 + c] += pti[q, c]
            else:
                for c in range(3):
                    fsum[ib, c] -= pf[q, c]
                    fsum[ib, 3 + c] += ptj[q, c]
            fsum[ib, 6] += 1.0
        for i in range(i0, i1):
            if HAS_WALLS or HAS_BODY:
                if power > 0 and alive[i]:
                    old_state_power(i, a, b, wg, wn, r, v, w, F, T, invm, invI, fb, acc, pw, sc[11:16])
            vp0 = v[i, 0] + F[i, 0] * invm[i] * h
            vp1 = v[i, 1] + F[i, 1] * invm[i] * h
            vp2 = v[i, 2] + F[i, 2] * invm[i] * h
            wp0 = w[i, 0] + T[i, 0] * invI[i] * h
            wp1 = w[i, 1] + T[i, 1] * invI[i] * h
            wp2 = w[i, 2] + T[i, 2] * invI[i] * h
            # the new force and torque accumulate in scalars and are stored once
            ib = i - i0
            f0, f1, f2, t0, t1, t2 = fsum[ib, 0], fsum[ib, 1], fsum[ib, 2], fsum[ib, 3], fsum[ib, 4], fsum[ib, 5]
            if HAS_BODY:  # (no body forces: fb is never touched)
                for k in range(3):
                    fb[i, k] = 0.0
            if not alive[i]:
                for k in range(3):
                    F[i, k] = 0.0
                    T[i, k] = 0.0
                busy[i] = False
                continue
            if not (HAS_WALLS or HAS_BODY) and fsum[ib, 6] == 0.0 and not busy[i]:
                # no force now and none the step before (busy down: F = T = 0): v and w do not change, F = T
                # = 0 stay; only the drift (the same numbers as the full kick, without writing v, w, F, T), which
                # reads x, v and the flag: most particles of a dilute or contact-poor scene.
                v0, v1, v2 = v[i, 0], v[i, 1], v[i, 2]
                x[i, 0] = wrap(x[i, 0] + v0 * cx, lo0, L0, per0)
                x[i, 1] = wrap(x[i, 1] + v1 * cx, lo1, L1, per1)
                x[i, 2] = wrap(x[i, 2] + v2 * cx, lo2, L2, per2)
                vmax2 = max(vmax2, v0 * v0 + v1 * v1 + v2 * v2)
                continue
            if HAS_WALLS:
                for s in range(wgeom.shape[0]):
                    hh = wh[i, s]
                    if hh[L.H_BOND] == 0.0 and wall_gap(wgeom[s], x[i], r[i]) > 0.0:
                        continue                    # cheap test first; arrays only for a real contact
                    delta = wall_contact(wgeom[s], x[i], r[i], n)
                    g, p = wg[i, s], wpp[i, s]
                    new = False
                    rc = wgeom[s, 7] if wgeom[s, 0] == CYLINDER else 0.0
                    if hh[L.H_BOND] == 0.0:
                        if delta < 0.0:
                            continue
                        form_contact(p, hh, g, r[i], mp[mat[i]], math.inf, mp[wmat[s]], rc, rules)
                        if rules[RULE_REGION_WALLS] != 0.0 and lammps_region_wall(wgeom[s]):
                            break_at_zero_overlap(p)
                        new = True
                    ai = wall_arm(r[i], rc, delta)
                    vpi[0], vpi[1], vpi[2] = vp0, vp1, vp2
                    wpi[0], wpi[1], wpi[2] = wp0, wp1, wp2
                    evaluate(p, hh, g, delta, n, ai, 0.0, vpi, zero, wpi, zero, v[i], zero, w[i], zero, dt,
                             new, wrel[i, s], esc)
                    wslip[i, s, S_SLIDE] += g[L.G_DSLIDE]
                    wslip[i, s, S_ROLL] += g[L.G_DROLL]
                    wslip[i, s, S_TWIST] += g[L.G_DTWIST]
                    wslip[i, s, S_STIFF] += g[L.G_ST] + g[L.G_SR] + g[L.G_SQ]
                    body_wrench(g, n, ai, 0.0, Fw, Tw, Tj)
                    f0, f1, f2 = f0 + Fw[0], f1 + Fw[1], f2 + Fw[2]
                    t0, t1, t2 = t0 + Tw[0], t1 + Tw[1], t2 + Tw[2]
                    for k in range(3):
                        wn[i, s, k] = n[k]
            m = 1.0 / invm[i]
            if HAS_GRAVITY:
                for k in range(3):
                    fb[i, k] += m * gvec[k]
            if HAS_DRAG:
                flow(x[i], fp, grid, u)
                cc = cunningham(r[i], gas[GAS_MFP])
                f = 1.0
                if FINITE_RE:
                    rel = math.sqrt((u[0] - vp0) ** 2 + (u[1] - vp1) ** 2 + (u[2] - vp2) ** 2)
                    f = 1.0 + 0.15 * (2.0 * r[i] * gas[GAS_RHO] * rel / gas[GAS_MU]) ** 0.687
                zeta = 6.0 * math.pi * gas[GAS_MU] * r[i] / cc
                fb[i, 0] += zeta * f * (u[0] - vp0)
                fb[i, 1] += zeta * f * (u[1] - vp1)
                fb[i, 2] += zeta * f * (u[2] - vp2)
            if HAS_BROWNIAN:
                cc = cunningham(r[i], gas[GAS_MFP])
                amp = math.sqrt(2.0 * K_B * gas[GAS_T] * 6.0 * math.pi * gas[GAS_MU] * r[i] / cc / dt)
                for k in range(3):
                    fb[i, k] += amp * normal_deviate(seed, step, i, k)
            if HAS_BODY:
                f0, f1, f2 = f0 + fb[i, 0], f1 + fb[i, 1], f2 + fb[i, 2]
            F[i, 0], F[i, 1], F[i, 2] = f0, f1, f2
            T[i, 0], T[i, 1], T[i, 2] = t0, t1, t2
            busy[i] = (f0 != 0.0 or f1 != 0.0 or f2 != 0.0 or t0 != 0.0 or t1 != 0.0 or t2 != 0.0)
            # kicks and drift as coefficients (no branch), in locals: each row read once, written once
            im, iI = invm[i], invI[i]
            v0, v1, v2 = v[i, 0] + f0 * im * ck, v[i, 1] + f1 * im * ck, v[i, 2] + f2 * im * ck
            v[i, 0], v[i, 1], v[i, 2] = v0, v1, v2
            w[i, 0], w[i, 1], w[i, 2] = w[i, 0] + t0 * iI * ck, w[i, 1] + t1 * iI * ck, w[i, 2] + t2 * iI * ck
            x[i, 0] = wrap(x[i, 0] + v0 * cx, lo0, L0, per0)
            x[i, 1] = wrap(x[i, 1] + v1 * cx, lo1, L1, per1)
            x[i, 2] = wrap(x[i, 2] + v2 * cx, lo2, L2, per2)
            vmax2 = max(vmax2, v0 * v0 + v1 * v1 + v2 * v2)
        if HAS_WALLS or HAS_BODY:  # (wpart has no rows otherwise)
            for k in range(NMECH + 1):
                wpart[blk, k] = acc[k]
        dbuf[blk] = vmax2
    tot = np.zeros(NMECH + 1)
    if HAS_WALLS or HAS_BODY:
        if power > 0:
            for blk in range(nb):               # in block order: the same whatever the thread count
                for k in range(NMECH + 1):
                    tot[k] += wpart[blk, k]
    vmax2 = 0.0
    for blk in range(nb):
        vmax2 = max(vmax2, dbuf[blk])
    return tot, vmax2


@hot
def old_state_power(i, a, b, wg, wn, r, v, w, F, T, invm, invI, fb, acc, P, sc):
    """Add particle i's wall-contact and body-force powers against a v + b F/m (see pair_pass) to acc;
    P (NMECH) and sc (5, 3) are scratch."""
    vi, wi, vs, wr, zero = sc[0], sc[1], sc[2], sc[3], sc[4]
    boundary_velocity(a, b, v, F, invm, i, vi)
    boundary_velocity(a, b, w, T, invI, i, wi)
    for k in range(3):
        acc[W_BODY] += fb[i, k] * vi[k]
    if HAS_WALLS:
        zero[0] = zero[1] = zero[2] = 0.0
        for s in range(wg.shape[1]):
            g = wg[i, s]
            if g[L.G_A] == 0.0 and g[L.G_FNE] == 0.0:
                continue
            vn = relative_kinematics(wn[i, s], g[L.G_ARM], 0.0, vi, zero, wi, zero, vs, wr)
            mechanism_powers(g, wn[i, s], vn, vs, wr, P)
            for k in range(NMECH):
                acc[k] += P[k]


@njit(cache=True)
def wall_power(P, W, c):
    """Power of the wall contacts and of the body forces against ``2 v + c F/m`` (the closing half kick of a
    call's last step); nothing to do when the scene has neither."""
    tot = np.zeros(NMECH + 1)
    if not (HAS_WALLS or HAS_BODY):
        return tot
    pw = np.empty(NMECH)
    sc = np.empty((5, 3))
    alive = P.alive
    for i in range(alive.shape[0]):
        if alive[i]:
            old_state_power(i, 2.0, c, W.g, W.n, P.r, P.v, P.w, P.F, P.T, P.invm, P.invI, P.fb, tot, pw, sc)
    return tot


@njit(cache=True)
def advance(nsteps, step0, dt, skin, P, C, W, T, E):
    """Up to nsteps kick-drift-kick steps of the particles P, pairs C, wall contacts W, tallies T in the
    field E (agglo/state.py); stops early (returns steps done, trav[TRAV_REBUILD] = 1) when the list needs a
    rebuild. Only x, v, w, F, T are stepped: every velocity the energy work and the dampers need is linear
    in v and F and is formed where it is used. Two passes per step: pair_pass, then particle_pass (gather,
    closing kick, and the next step's opening kick and drift).

    Neighbour-list check: trav[TRAV_BOUND] bounds every particle's displacement since the last build by the
    sum of max|v| dt over the steps; only when that bound passes skin/2 is the exact displacement computed
    (and the bound reset to it). The rebuild step is the same as with an exact check every step."""
    h = 0.5 * dt
    half = 0.5 * skin
    work, totals, trav, dbuf, busy = T.work, T.totals, T.trav, T.dbuf, T.busy
    trav[TRAV_REBUILD] = 0.0
    vmax2 = kick_drift(P, E, dt, dbuf, busy)
    for s in range(nsteps):
        trav[TRAV_BOUND] += math.sqrt(vmax2) * dt
        if trav[TRAV_BOUND] > half:
            trav[TRAV_BOUND] = math.sqrt(max_displacement2(P, E, dbuf))
        last = s == nsteps - 1 or trav[TRAV_BOUND] > half
        pw = 1 if s == 0 else 2
        tp = pair_pass(P, C, E, h, dt, pw)
        add_pair_pass(tp, work, totals, dt)
        wp, vmax2 = particle_pass(P, C, W, dbuf, busy, E, step0 + s, dt, not last, pw)
        work += wp * 0.25 * dt
        if last:                          # the closing half kick's power of the last step
            work[:NMECH] += pair_power(P, C, -h) * 0.25 * dt
            work += wall_power(P, W, -h) * 0.25 * dt
            trav[TRAV_REBUILD] = 1.0 if trav[TRAV_BOUND] > half else 0.0
            return s + 1
    return nsteps
