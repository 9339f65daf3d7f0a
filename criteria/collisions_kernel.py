"""numba kernels of the criterion collision model (criteria.collisions): free flight under the scene's
forces, swept-sphere contact events against walls, deposited spheres and other free bodies, the criterion
at each event, rigid-body merges and rebounds.

Free flight over a step h with the local gas velocity u (taken at the start of the step and held
constant), gravity g and the Stokes-Cunningham relaxation time tau = m C_c / (6 pi mu r) (agglo.fluid)::

    v_inf = u + g tau,   E = exp(-h/tau)
    v(h)  = v_inf + (v0 - v_inf) E
    x(h)  = x0 + v_inf h + (v0 - v_inf) tau (1 - E)

the exact solution of m dv/dt = 6 pi mu r (u - v)/C_c + m g for constant u (with finite_re the
Schiller-Naumann factor is taken at the start of the step). Brownian motion: the velocity of the
Ornstein-Uhlenbeck process gets its exact conditional spread, sqrt(kT/m (1 - E^2)) N(0,1) per component
(Uhlenbeck & Ornstein 1930); the position follows the velocity (first order in h/tau). Without drag the
flight is ballistic, x(h) = x0 + v0 h + g h^2/2.

Bodies: a free sphere or a rigid agglomerate, by the index of its first member (bid, mnext list),
with centre of mass X, velocity V, spin W, inertia tensor I (world frame), mass M, member offsets q. In a
step each free body flies from X, V (the exact flight above for its centre, its rotation by W h); each
member moves along the straight chord from its start to its end position. Events are found in closed
form on these chords, against walls (a linear equation for a plane, the smaller root of a quadratic for a
cylinder), deposited spheres (a quadratic; a sphere deposited during the step is there from its deposit
time on) and the members of other free bodies (the relative position of two members is linear in time:
the smaller root of a quadratic), only for approaching pairs, so nothing tunnels. The events are taken
in time order: the body (bodies) of the earliest is moved to its time on its flight, placed exactly at
touch, the criterion (criteria.kernel.outcome_scalar) decides, the body flies the rest of the step anew,
and the events of the bodies it may have changed (its partners, its neighbours in the grid of free
members) are found again. At most MAX_EVENTS events per body and step: past them the rest of the body's
step is dropped (counted as truncated).

Deposited spheres are held in a linked-cell grid (head/next arrays, insertion in O(1)); cell edges divide
the domain exactly on every axis (a periodic image falls in the same cell); the search reach grows with
the largest deposited radius, so any size distribution is safe.
"""
import math

import numpy as np
from agglo.jit import njit

from agglo.fluid import K_B, cunningham, flow_numbered, normal_deviate
from agglo.walls import PLANE
from criteria.kernel import FIBRE, SPHERE, WALL, outcome_scalar

FREE, DEPOSITED, ESCAPED, BLOCKED, WAITING = 1, 2, 3, 4, 0
MAX_EVENTS = 8
TOUCH_TOL = 1e-9        # relative overlap (of the squared contact distance) below which a pair is touching
# counters
(C_EVENTS, C_STICK_WALL, C_STICK_PART, C_REBOUND, C_ESCAPED, C_BLOCKED, C_TRUNCATED, C_INJECTED, C_OVERLAP,
 C_MERGE) = range(10)
NCOUNT = 10
# kinds of event
EV_WALL, EV_DEPOSIT, EV_FREE, EV_OVERLAP, EV_WALL_OVERLAP = 1, 2, 3, 4, 5


@njit(cache=True)
def sweep_plane(wg, x0, dx, r):
    """Fraction s in [0, 1] of the chord x0 + s dx where the sphere touches the plane, or 2 (no touch)."""
    g0 = (x0[0] - wg[1]) * wg[4] + (x0[1] - wg[2]) * wg[5] + (x0[2] - wg[3]) * wg[6] - r
    dg = dx[0] * wg[4] + dx[1] * wg[5] + dx[2] * wg[6]
    if dg >= 0.0 or g0 + dg > 0.0:
        return 2.0
    return max(0.0, g0 / -dg)


@njit(cache=True)
def sweep_quadratic(q0, dq, reach):
    """First s in [0, 1] with |q0 + s dq| = reach for an approaching pair, or 2; -1 for a pair that already
    overlaps (a member of a rotating agglomerate whose chord cut into a deposited sphere). Such a sphere is
    put at touch along the centre line and stuck there (push_out resolves several overlaps): counted as an
    overlap event."""
    A = dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2]
    B = q0[0] * dq[0] + q0[1] * dq[1] + q0[2] * dq[2]
    C = q0[0] * q0[0] + q0[1] * q0[1] + q0[2] * q0[2] - reach * reach
    if C < -TOUCH_TOL * reach * reach:
        return -1.0
    if B >= 0.0 or A == 0.0:                # apart or touching (to round-off) and not approaching
        return 2.0
    disc = B * B - A * C
    if disc < 0.0:
        return 2.0
    s = C / (-B + math.sqrt(disc))          # = (-B - sqrt(disc))/A without cancellation
    return max(s, 0.0) if s <= 1.0 else 2.0


@njit(cache=True)
def sweep_cylinder(wg, x0, dx, r, q0, dq):
    d0, d1, d2 = x0[0] - wg[1], x0[1] - wg[2], x0[2] - wg[3]
    al = d0 * wg[4] + d1 * wg[5] + d2 * wg[6]
    q0[0], q0[1], q0[2] = d0 - al * wg[4], d1 - al * wg[5], d2 - al * wg[6]
    be = dx[0] * wg[4] + dx[1] * wg[5] + dx[2] * wg[6]
    dq[0], dq[1], dq[2] = dx[0] - be * wg[4], dx[1] - be * wg[5], dx[2] - be * wg[6]
    return sweep_quadratic(q0, dq, wg[7] + r)


@njit(cache=True)
def min_image(d, periodic, Lb):
    for k in range(3):
        if periodic[k]:
            d[k] -= Lb[k] * math.floor(d[k] / Lb[k] + 0.5)


@njit(cache=True)
def cell_of(x, glo, cell, nc):
    c = np.empty(3, np.int64)
    for k in range(3):
        c[k] = min(max(int(math.floor((x[k] - glo[k]) / cell[k])), 0), nc[k] - 1)
    return c


@njit(cache=True)
def grid_insert(i, x, head, nxt, glo, cell, nc):
    c = cell_of(x[i], glo, cell, nc)
    f = (c[0] * nc[1] + c[1]) * nc[2] + c[2]
    nxt[i] = head[f]
    head[f] = i


@njit(cache=True)
def axis_range(a, b, k, glo, cell, nc, periodic):
    lo = int(math.floor((a - glo[k]) / cell[k]))
    hi = int(math.floor((b - glo[k]) / cell[k]))
    if periodic[k]:
        if hi - lo + 1 >= nc[k]:
            return 0, nc[k] - 1, False
        return lo, hi, True
    return max(lo, 0), min(hi, nc[k] - 1), False


@njit(cache=True)
def flight(x0, v0, tau, m, h, u, gvec, T, brownian, seed, step, idx, x1, v1):
    """Exact free flight over h of a body of mass m and drag relaxation time tau (inf: no drag) in the gas
    velocity u (see the module docstring); fills x1, v1."""
    if tau == math.inf:
        for k in range(3):
            x1[k] = x0[k] + v0[k] * h + 0.5 * gvec[k] * h * h
            v1[k] = v0[k] + gvec[k] * h
        return
    E = math.exp(-h / tau)
    for k in range(3):
        vinf = u[k] + gvec[k] * tau
        x1[k] = x0[k] + vinf * h + (v0[k] - vinf) * tau * (1.0 - E)
        v1[k] = vinf + (v0[k] - vinf) * E
    if brownian:
        sd = math.sqrt(K_B * T / m * (1.0 - E * E))
        for k in range(3):
            v1[k] += sd * normal_deviate(seed, step, idx, k)


@njit(cache=True)
def velocity_at(s, h, tau, v0, v1, gvec, u, vt):
    """Velocity at the fraction s of the step: the exact drag relaxation (or ballistic) plus the fraction s
    of the step's Brownian kick (v1 minus its deterministic part)."""
    for k in range(3):
        if tau == math.inf:
            vt[k] = v0[k] + gvec[k] * s * h
        else:
            vinf = u[k] + gvec[k] * tau
            E1 = math.exp(-h / tau)
            kick = v1[k] - (vinf + (v0[k] - vinf) * E1)
            vt[k] = vinf + (v0[k] - vinf) * math.exp(-s * h / tau) + s * kick


# ------------------------------------------------------------------------------------- rigid bodies
@njit(cache=True)
def rotation(w, t, R):
    """R = exp(t [w]x), the rotation by the angle |w| t about w (Rodrigues)."""
    wn = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    th = wn * t
    for a in range(3):
        for b in range(3):
            R[a, b] = 1.0 if a == b else 0.0
    if th == 0.0:
        return
    kx, ky, kz = w[0] / wn, w[1] / wn, w[2] / wn
    c, s = math.cos(th), math.sin(th)
    C = 1.0 - c
    R[0, 0], R[0, 1], R[0, 2] = c + kx * kx * C, kx * ky * C - kz * s, kx * kz * C + ky * s
    R[1, 0], R[1, 1], R[1, 2] = ky * kx * C + kz * s, c + ky * ky * C, ky * kz * C - kx * s
    R[2, 0], R[2, 1], R[2, 2] = kz * kx * C - ky * s, kz * ky * C + kx * s, c + kz * kz * C


@njit(cache=True)
def solve3(A, b, out):
    """out = A^-1 b for a 3x3 matrix (Cramer's rule)."""
    det = (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
           + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))
    x0 = (b[0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) - A[0, 1] * (b[1] * A[2, 2] - A[1, 2] * b[2])
          + A[0, 2] * (b[1] * A[2, 1] - A[1, 1] * b[2])) / det
    x1 = (A[0, 0] * (b[1] * A[2, 2] - A[1, 2] * b[2]) - b[0] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
          + A[0, 2] * (A[1, 0] * b[2] - b[1] * A[2, 0])) / det
    x2 = (A[0, 0] * (A[1, 1] * b[2] - b[1] * A[2, 1]) - A[0, 1] * (A[1, 0] * b[2] - b[1] * A[2, 0])
          + b[0] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])) / det
    out[0], out[1], out[2] = x0, x1, x2


@njit(cache=True)
def cross(a, b, out):
    out[0], out[1], out[2] = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def rotate_inertia(R, I0, I1):
    """I1 = R I0 R^T."""
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for c in range(3):
                for d in range(3):
                    acc += R[a, c] * I0[c, d] * R[b, d]
            I1[a, b] = acc


@njit(cache=True)
def body_tau(b, mnext, r, M, gas, has_drag, finite_re, speed):
    """Drag relaxation time of body b: M / sum_k 6 pi mu r_k / C_c(r_k) over its member spheres (no
    shielding); a single sphere with finite_re gets the Schiller-Naumann factor at its slip speed."""
    if not has_drag:
        return math.inf
    mu, mfp, rho_g = gas[0], gas[1], gas[2]
    beta = 0.0
    k = b
    n = 0
    while k >= 0:
        beta += 6.0 * math.pi * mu * r[k] / cunningham(r[k], mfp)
        k = mnext[k]
        n += 1
    tau = M[b] / beta
    if finite_re and n == 1:
        tau /= 1.0 + 0.15 * (2.0 * r[b] * rho_g * speed / mu) ** 0.687
    return tau


@njit(cache=True)
def start_flight(b, s, step, h, X, V, W, I, q, bid, mnext, r, M, gas, has_drag, finite_re, brownian, seed, flow_k,
                 fp, grid, gvec, ch, chI, chR, chs, xs, xe, nev, u, x1, v1):
    """The body's flight from the fraction s of the step to its end: the chord of its centre of mass
    (ch[b] = start, end, v start, v end, gas velocity, spin at start), its rotation over the flight (chR),
    its inertia at start (chI), the members' chords xs -> xe; chs[b] = (s, flight time, tau)."""
    hs = (1.0 - s) * h
    flow_numbered(flow_k, X[b], fp, grid, u)
    du = math.sqrt((u[0] - V[b, 0]) ** 2 + (u[1] - V[b, 1]) ** 2 + (u[2] - V[b, 2]) ** 2)
    tau = body_tau(b, mnext, r, M, gas, has_drag, finite_re, du)
    flight(X[b], V[b], tau, M[b], hs, u, gvec, gas[3], brownian and has_drag, seed, step,
           b * (MAX_EVENTS + 2) + min(nev[b], MAX_EVENTS + 1), x1, v1)
    for k in range(3):
        ch[b, 0, k], ch[b, 1, k], ch[b, 2, k], ch[b, 3, k] = X[b, k], x1[k], V[b, k], v1[k]
        ch[b, 4, k], ch[b, 5, k] = u[k], W[b, k]
    chs[b, 0], chs[b, 1], chs[b, 2] = s, hs, tau
    chI[b] = I[b]
    rotation(W[b], hs, chR[b])
    R = chR[b]
    k = b
    while k >= 0:
        for a in range(3):
            xs[k, a] = X[b, a] + q[k, a]
            xe[k, a] = x1[a] + R[a, 0] * q[k, 0] + R[a, 1] * q[k, 1] + R[a, 2] * q[k, 2]
        k = mnext[k]


@njit(cache=True)
def freeze(b, mnext, ch, chR, xs, xe):
    """The rest of the step is dropped for a body past MAX_EVENTS events: its chord becomes a point."""
    for k in range(3):
        ch[b, 1, k] = ch[b, 0, k]
        ch[b, 3, k] = ch[b, 2, k]
        ch[b, 5, k] = 0.0
    for a in range(3):
        for c in range(3):
            chR[b, a, c] = 1.0 if a == c else 0.0
    k = b
    while k >= 0:
        for a in range(3):
            xe[k, a] = xs[k, a]
        k = mnext[k]


@njit(cache=True)
def body_at(b, s, X, V, W, I, q, mnext, ch, chI, chs, gvec, Rt, I1, L, vt):
    """Move body b along its flight to the fraction s of the step (centre on the chord, exact velocity,
    rotated by its spin; torque-free rotation conserves L = I W: W = I(s)^-1 L)."""
    s0, hs, tau = chs[b, 0], chs[b, 1], chs[b, 2]
    sig = (s - s0) / (1.0 - s0) if s0 < 1.0 else 0.0
    velocity_at(sig, hs, tau, ch[b, 2], ch[b, 3], gvec, ch[b, 4], vt)
    for k in range(3):
        if sig == 1.0:                              # the end of the flight, exactly
            X[b, k], V[b, k] = ch[b, 1, k], ch[b, 3, k]
        else:
            X[b, k] = ch[b, 0, k] + sig * (ch[b, 1, k] - ch[b, 0, k])
            V[b, k] = vt[k]
    rotation(ch[b, 5], sig * hs, Rt)
    finish_rotation(b, Rt, W, I, q, mnext, ch, chI, I1, L)


@njit(cache=True)
def finish_rotation(b, Rt, W, I, q, mnext, ch, chI, I1, L):
    rotate_inertia(Rt, chI[b], I1)
    I0 = chI[b]
    w0 = ch[b, 5]
    for a in range(3):
        L[a] = I0[a, 0] * w0[0] + I0[a, 1] * w0[1] + I0[a, 2] * w0[2]
    I[b] = I1
    solve3(I1, L, W[b])
    k = b
    while k >= 0:
        a0, a1, a2 = q[k, 0], q[k, 1], q[k, 2]
        for a in range(3):
            q[k, a] = Rt[a, 0] * a0 + Rt[a, 1] * a1 + Rt[a, 2] * a2
        k = mnext[k]


@njit(cache=True)
def rotational_drag(b, hs, W, I, q, mnext, r, gas, has_drag, D, L):
    """Implicit rotational Stokes drag over hs: (I + hs D) W' = I W with D = sum_k [beta_k (|q_k|^2 1 -
    q_k q_k^T) + 8 pi mu r_k^3 / C_c 1], the members' translational and rotational drag (no shielding)."""
    if not has_drag:
        return
    mu, mfp = gas[0], gas[1]
    for a in range(3):
        for c in range(3):
            D[a, c] = 0.0
    k = b
    while k >= 0:
        cc = cunningham(r[k], mfp)
        beta = 6.0 * math.pi * mu * r[k] / cc
        q2 = q[k, 0] ** 2 + q[k, 1] ** 2 + q[k, 2] ** 2
        for a in range(3):
            for c in range(3):
                D[a, c] -= beta * q[k, a] * q[k, c]
            D[a, a] += beta * q2 + 8.0 * math.pi * mu * r[k] ** 3 / cc
        k = mnext[k]
    for a in range(3):
        L[a] = I[b, a, 0] * W[b, 0] + I[b, a, 1] * W[b, 1] + I[b, a, 2] * W[b, 2]
        for c in range(3):
            D[a, c] = I[b, a, c] + hs * D[a, c]
    solve3(D, L, W[b])


# ------------------------------------------------------------------------------------- event search
@njit(cache=True)
def point_on_chord(k, b, s, chs, xs, xe, p):
    s0 = chs[b, 0]
    sig = (s - s0) / (1.0 - s0) if s0 < 1.0 else 0.0
    for a in range(3):
        p[a] = xs[k, a] + sig * (xe[k, a] - xs[k, a])


@njit(cache=True)
def sweep_pair(a, A, c, C, chs, xs, xe, r, periodic, Lb, pa, pc, d0, dd):
    """First fraction s of the step at which member a (body A) touches member c (body C), both moving along
    their chords (the relative position is linear in s): the smaller root of a quadratic, only for an
    approaching pair; a pair found overlapping (to round-off of the chords) and approaching meets at once;
    2 for no touch."""
    slo = max(chs[A, 0], chs[C, 0])
    if slo >= 1.0:
        return 2.0
    point_on_chord(a, A, slo, chs, xs, xe, pa)
    point_on_chord(c, C, slo, chs, xs, xe, pc)
    fa = (1.0 - slo) / (1.0 - chs[A, 0])
    fc = (1.0 - slo) / (1.0 - chs[C, 0])
    for k in range(3):
        d0[k] = pa[k] - pc[k]
        dd[k] = (xe[a, k] - xs[a, k]) * fa - (xe[c, k] - xs[c, k]) * fc
    min_image(d0, periodic, Lb)
    reach = r[a] + r[c]
    Aq = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]
    B = d0[0] * dd[0] + d0[1] * dd[1] + d0[2] * dd[2]
    Cq = d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2] - reach * reach
    if B >= 0.0 or Aq == 0.0:
        return 2.0
    if Cq < -TOUCH_TOL * reach * reach:
        return slo
    disc = B * B - Aq * Cq
    if disc < 0.0:
        return 2.0
    sig = Cq / (-B + math.sqrt(disc))
    return slo + max(sig, 0.0) * (1.0 - slo) if sig <= 1.0 else 2.0


@njit(cache=True)
def sweep_deposit(k, b, step, chs, xs, xe, x, r, tdep, head, nxt, glo, cell, nc, periodic, Lb, rdep, p, d0, dq,
                  best_j):
    """First touch of member k (body b) along its chord with a deposited sphere j, which is there from the
    fraction tdep[j] - step of this step on: (s, j), or (2, -1); (-1, j) for a member found inside j."""
    s0 = chs[b, 0]
    reach = r[k] + rdep
    best = 2.0
    best_j[0] = -1
    lo0, hi0, w0 = axis_range(min(xs[k, 0], xe[k, 0]) - reach, max(xs[k, 0], xe[k, 0]) + reach, 0, glo, cell, nc,
                              periodic)
    lo1, hi1, w1 = axis_range(min(xs[k, 1], xe[k, 1]) - reach, max(xs[k, 1], xe[k, 1]) + reach, 1, glo, cell, nc,
                              periodic)
    lo2, hi2, w2 = axis_range(min(xs[k, 2], xe[k, 2]) - reach, max(xs[k, 2], xe[k, 2]) + reach, 2, glo, cell, nc,
                              periodic)
    for a in range(lo0, hi0 + 1):
        ca = a % nc[0] if w0 else a
        for bb in range(lo1, hi1 + 1):
            cb = bb % nc[1] if w1 else bb
            for c in range(lo2, hi2 + 1):
                cc = c % nc[2] if w2 else c
                j = head[(ca * nc[1] + cb) * nc[2] + cc]
                while j >= 0:
                    slo = max(s0, tdep[j] - step)
                    if slo < 1.0:
                        point_on_chord(k, b, slo, chs, xs, xe, p)
                        f = (1.0 - slo) / (1.0 - s0)
                        for e in range(3):
                            d0[e] = p[e] - x[j, e]
                            dq[e] = (xe[k, e] - xs[k, e]) * f
                        min_image(d0, periodic, Lb)
                        sg = sweep_quadratic(d0, dq, r[k] + r[j])
                        s = -1.0 if sg < 0.0 else (slo + sg * (1.0 - slo) if sg <= 1.0 else 2.0)
                        if s < best:
                            best = s
                            best_j[0] = j
                    j = nxt[j]
    return best


@njit(cache=True)
def find_event(b, step, chs, xs, xe, x, r, bid, mnext, state, tdep, head, nxt, fhead, fnext, glo, cell, nc,
               periodic, Lb, rdep, rmax, cmax, wgeom, evt, evk, evp, evm, p, pc, d0, dq, q0, best_j):
    """The earliest event of body b in the rest of its flight: evt (fraction of the step, 2 for none), evk
    (EV_WALL, EV_DEPOSIT, EV_FREE; EV_WALL_OVERLAP, EV_OVERLAP: found inside a fibre, a deposited sphere),
    evp (wall, deposited sphere, or the other body's member), evm (b's member)."""
    best, kind, part, own = 2.0, 0, -1, -1
    s0 = chs[b, 0]
    k = b
    while k >= 0:
        for e in range(3):
            dq[e] = xe[k, e] - xs[k, e]
        for w in range(wgeom.shape[0]):
            if wgeom[w, 0] == PLANE:
                sg = sweep_plane(wgeom[w], xs[k], dq, r[k])
            else:
                sg = sweep_cylinder(wgeom[w], xs[k], dq, r[k], q0, d0)
            s = s0 if sg < 0.0 else (s0 + sg * (1.0 - s0) if sg <= 1.0 else 2.0)
            if s < best:
                best, kind, part, own = s, EV_WALL_OVERLAP if sg < 0.0 else EV_WALL, w, k
        if rdep[0] > 0.0:
            s = sweep_deposit(k, b, step, chs, xs, xe, x, r, tdep, head, nxt, glo, cell, nc, periodic, Lb, rdep[0],
                              p, d0, q0, best_j)
            if s < best:
                ov = s < 0.0
                best, kind, part, own = (s0 if ov else s), EV_OVERLAP if ov else EV_DEPOSIT, best_j[0], k
        reach = r[k] + rmax + cmax[0]
        lo0, hi0, w0 = axis_range(min(xs[k, 0], xe[k, 0]) - reach, max(xs[k, 0], xe[k, 0]) + reach, 0, glo, cell,
                                  nc, periodic)
        lo1, hi1, w1 = axis_range(min(xs[k, 1], xe[k, 1]) - reach, max(xs[k, 1], xe[k, 1]) + reach, 1, glo, cell,
                                  nc, periodic)
        lo2, hi2, w2 = axis_range(min(xs[k, 2], xe[k, 2]) - reach, max(xs[k, 2], xe[k, 2]) + reach, 2, glo, cell,
                                  nc, periodic)
        for a in range(lo0, hi0 + 1):
            ca = a % nc[0] if w0 else a
            for bb in range(lo1, hi1 + 1):
                cb = bb % nc[1] if w1 else bb
                for c in range(lo2, hi2 + 1):
                    cc = c % nc[2] if w2 else c
                    j = fhead[(ca * nc[1] + cb) * nc[2] + cc]
                    while j >= 0:
                        if state[j] == FREE and bid[j] != b:
                            s = sweep_pair(k, b, j, bid[j], chs, xs, xe, r, periodic, Lb, p, pc, d0, dq)
                            if s < best:
                                best, kind, part, own = s, EV_FREE, j, k
                        j = fnext[j]
        k = mnext[k]
    evt[b], evk[b], evp[b], evm[b] = best, kind, part, own




@njit(cache=True)
def merge(A, C, X, V, W, I, M, q, bid, mnext, nmem, periodic, Lb, L, In, d, tmp):
    """Join bodies A and C (touching) into one rigid body; returns its id (the smaller of the two).
    Conserves linear and angular momentum exactly: M = M_A + M_C, X = (M_A X_A + M_C X_C)/M, V = P/M,
    I = sum over both of I_B + M_B (|d_B|^2 1 - d_B d_B^T) (parallel axes, d_B = X_B - X),
    L = sum of I_B W_B + M_B d_B x V_B, W = I^-1 L."""
    for k in range(3):
        d[k] = X[C, k] - X[A, k]
    min_image(d, periodic, Lb)
    MA, MC = M[A], M[C]
    Mt = MA + MC
    for a in range(3):
        L[a] = 0.0
        for c in range(3):
            In[a, c] = I[A, a, c] + I[C, a, c]
    dA, dC = np.empty(3), np.empty(3)
    for k in range(3):
        dA[k] = -MC / Mt * d[k]                 # X_A - X
        dC[k] = MA / Mt * d[k]                  # X_C - X
    for B, dB in ((A, dA), (C, dC)):
        cross(dB, V[B], tmp)
        d2 = dB[0] ** 2 + dB[1] ** 2 + dB[2] ** 2
        for a in range(3):
            L[a] += I[B, a, 0] * W[B, 0] + I[B, a, 1] * W[B, 1] + I[B, a, 2] * W[B, 2] + M[B] * tmp[a]
            for c in range(3):
                In[a, c] += M[B] * ((d2 if a == c else 0.0) - dB[a] * dB[c])
    nr, other = min(A, C), max(A, C)
    tail = nr
    for k in range(3):
        X[nr, k] = X[A, k] - dA[k]
        V[nr, k] = (MA * V[A, k] + MC * V[C, k]) / Mt
    for B, dB in ((A, dA), (C, dC)):
        k = B
        while k >= 0:
            for a in range(3):
                q[k, a] += dB[a]
            bid[k] = nr
            last = k
            k = mnext[k]
        if B == nr:
            tail = last
    mnext[tail] = other
    M[nr] = Mt
    nmem[nr] = nmem[A] + nmem[C]
    I[nr] = In
    solve3(In, L, W[nr])
    return nr


@njit(cache=True)
def rebound(A, C, a, c, n, ra, rc, vn, gt, vn_out, vt_out, V, W, I, M, q, J, K, arm, tmp, tmp2, dg):
    """Impulse J at the contact point (on A; -J on C, C < 0 for a wall or a deposit, which does not move)
    that turns the relative velocity of the two touching spheres' centres, g = v_a - v_c (each centre's
    velocity V + W x q of its body), into -vn_out n + vt_out t (the criterion's outgoing speeds, t the
    incoming tangential direction). dg = K J with K = (1/M_A + 1/M_C) 1 - [q_a]x I_A^-1 [q_a + r_a n]x -
    [q_c]x I_C^-1 [q_c - r_c n]x; linear and angular momentum of the two bodies are conserved."""
    vt = math.sqrt(gt[0] ** 2 + gt[1] ** 2 + gt[2] ** 2)
    f = vt_out / vt if vt > 0.0 else 0.0
    for k in range(3):
        dg[k] = -vn_out * n[k] + f * gt[k] - (vn * n[k] + gt[k])
    for col in range(3):
        for k in range(3):
            J[k] = 1.0 if k == col else 0.0
        response(A, C, a, c, n, ra, rc, V, W, I, M, q, J, arm, tmp, tmp2, False)
        for k in range(3):
            K[k, col] = tmp2[k]
    solve3(K, dg, J)
    response(A, C, a, c, n, ra, rc, V, W, I, M, q, J, arm, tmp, tmp2, True)


@njit(cache=True)
def response(A, C, a, c, n, ra, rc, V, W, I, M, q, J, arm, tmp, out, apply):
    """out = change of v_a - v_c caused by the impulse J at the contact point; apply=True applies it."""
    for k in range(3):
        out[k] = 0.0
    for B, mb, sgn, rb in ((A, a, 1.0, ra), (C, c, -1.0, -rc)):
        if B < 0:
            continue
        for k in range(3):
            arm[k] = q[mb, k] + rb * n[k]
        cross(arm, J, tmp)
        w = np.empty(3)
        solve3(I[B], tmp, w)                   # I^-1 (arm x J): spin change per unit sgn
        cross(w, q[mb], tmp)
        for k in range(3):
            out[k] += J[k] / M[B] + tmp[k]
            if apply:
                V[B, k] += sgn * J[k] / M[B]
                W[B, k] += sgn * w[k]


@njit(cache=True)
def advance(nsteps, step, h, t_inject, n_next, x, v, r, m, mat, state, free, nfree, head, nxt, tdep, fhead, fnext,
            fcells, nfc, glo, cell, nc, rdep, periodic, lo, hi, Lb, outflow, wgeom, wmat, flow_k, fp, grid, gas, gvec,
            has_drag, finite_re, brownian, seed, gpart, gwall, coef, always_stick, ci, cj, ncon, counts,
            X, V, W, I, M, q, bid, mnext, nmem, ch, chI, chR, chs, xs, xe, xg, evt, evk, evp, evm, nev, mark):
    """Advance nsteps steps of length h from step number `step` (see the module docstring). Particles
    n_next[0].. are injected when the time reaches t_inject (one inside a deposited sphere is counted as
    blocked, not moved). free[:nfree] lists the free bodies (by id, the smallest member index). Contacts of
    sticks are appended to ci/cj (cj = -1 - k for wall k). Returns the new step."""
    N = x.shape[0]
    rmax = r.max() if N else 0.0
    u, x1, v1, vt, n = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    p, pc, d0, dq, q0 = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    tmp, tmp2, arm, Jv, gt = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    Rt, I1, K = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    best_j = np.empty(1, np.int64)
    cmax = np.zeros(1)
    stamp = 0
    for _ in range(nsteps):
        t = step * h
        while n_next[0] < N and t_inject[n_next[0]] <= t + 1e-12 * h:      # injection
            i = n_next[0]
            n_next[0] += 1
            if rdep[0] > 0.0 and deepest_overlap(x[i], r[i], x, r, head, nxt, glo, cell, nc, periodic, Lb,
                                                 rdep[0], d0) >= 0:
                state[i] = BLOCKED
                counts[C_BLOCKED] += 1
                continue
            state[i] = FREE
            free[nfree[0]] = i
            nfree[0] += 1
            counts[C_INJECTED] += 1
            bid[i], mnext[i], nmem[i], M[i] = i, -1, 1, m[i]
            for k in range(3):
                X[i, k], V[i, k], W[i, k], q[i, k] = x[i, k], v[i, k], 0.0, 0.0
                for c in range(3):
                    I[i, k, c] = 0.4 * m[i] * r[i] ** 2 if k == c else 0.0
        nf = nfree[0]
        # the flights of the step, the free members in their grid, each body's first event
        cmax[0] = 0.0
        for f in range(nfc[0]):                 # empty the cells of the last step's free grid
            fhead[fcells[f]] = -1
        nfc[0] = 0
        for f in range(nf):
            b = free[f]
            nev[b] = 0
            start_flight(b, 0.0, step, h, X, V, W, I, q, bid, mnext, r, M, gas, has_drag, finite_re, brownian, seed,
                         flow_k, fp, grid, gvec, ch, chI, chR, chs, xs, xe, nev, u, x1, v1)
            k = b
            while k >= 0:
                for a in range(3):
                    xg[k, a] = xs[k, a]
                    if periodic[a]:
                        xg[k, a] -= Lb[a] * math.floor((xg[k, a] - lo[a]) / Lb[a])
                    d0[a] = xe[k, a] - xs[k, a]
                cmax[0] = max(cmax[0], math.sqrt(d0[0] ** 2 + d0[1] ** 2 + d0[2] ** 2))
                cc = cell_of(xg[k], glo, cell, nc)
                fcells[nfc[0]] = (cc[0] * nc[1] + cc[1]) * nc[2] + cc[2]
                nfc[0] += 1
                k = mnext[k]
        for f in range(nf):
            k = free[f]
            while k >= 0:
                grid_insert(k, xg, fhead, fnext, glo, cell, nc)
                k = mnext[k]
        for f in range(nf):
            find_event(free[f], step, chs, xs, xe, x, r, bid, mnext, state, tdep, head, nxt, fhead, fnext, glo, cell,
                       nc, periodic, Lb, rdep, rmax, cmax, wgeom, evt, evk, evp, evm, p, pc, d0, dq, q0, best_j)
        # events in time order
        nproc = 0
        while True:
            b, s = -1, 2.0
            for f in range(nf):
                e = free[f]
                if bid[e] == e and state[e] == FREE and evt[e] < s:
                    b, s = e, evt[e]
            if b < 0 or s > 1.0:
                break
            nproc += 1
            if nproc > MAX_EVENTS * (nf + 1):
                counts[C_TRUNCATED] += 1
                break
            counts[C_EVENTS] += 1
            kind, part, a = evk[b], evp[b], evm[b]
            body_at(b, s, X, V, W, I, q, mnext, ch, chI, chs, gvec, Rt, I1, q0, vt)
            C = -1
            overlap = kind == EV_OVERLAP or kind == EV_WALL_OVERLAP
            if kind == EV_FREE:
                C = bid[part]
                body_at(C, s, X, V, W, I, q, mnext, ch, chI, chs, gvec, Rt, I1, q0, vt)
            for k in range(3):
                p[k] = X[b, k] + q[a, k]                  # the touching member's centre
            if kind == EV_WALL or kind == EV_WALL_OVERLAP:
                wg = wgeom[part]
                if wg[0] == PLANE:
                    gap = (p[0] - wg[1]) * wg[4] + (p[1] - wg[2]) * wg[5] + (p[2] - wg[3]) * wg[6] - r[a]
                    n[0], n[1], n[2] = -wg[4], -wg[5], -wg[6]
                    r2, kind2 = math.inf, WALL
                else:
                    for k in range(3):
                        dq[k] = 0.0
                    sweep_cylinder(wg, p, dq, r[a], q0, d0)
                    qn = math.sqrt(q0[0] ** 2 + q0[1] ** 2 + q0[2] ** 2)
                    for k in range(3):
                        n[k] = -q0[k] / qn
                    gap = qn - wg[7] - r[a]
                    r2, kind2 = wg[7], FIBRE
                grp = gwall[mat[a], part]
                target = -1 - part
            else:
                if kind == EV_OVERLAP:
                    for k in range(3):
                        pc[k] = p[k]
                    part = push_out(pc, r[a], x, r, head, nxt, glo, cell, nc, periodic, Lb, rdep[0], d0, part)
                    for k in range(3):
                        X[b, k] += pc[k] - p[k]
                        p[k] = pc[k]
                if kind == EV_FREE:
                    for k in range(3):
                        d0[k] = X[C, k] + q[part, k] - p[k]
                else:
                    for k in range(3):
                        d0[k] = x[part, k] - p[k]
                min_image(d0, periodic, Lb)
                dn = math.sqrt(d0[0] ** 2 + d0[1] ** 2 + d0[2] ** 2)
                for k in range(3):
                    n[k] = d0[k] / dn
                gap = dn - r[a] - r[part]
                r2, kind2 = r[part], SPHERE
                grp = gpart[mat[a], mat[part]]
                target = part
            # exactly at touch: a body moves along n by the gap (two free bodies share it by mass, their
            # centre of mass stays)
            fa = M[C] / (M[b] + M[C]) if C >= 0 else 1.0
            for k in range(3):
                X[b, k] += fa * gap * n[k]
                if C >= 0:
                    X[C, k] -= (1.0 - fa) * gap * n[k]
            # the relative velocity of the touching spheres' centres
            cross(W[b], q[a], tmp)
            for k in range(3):
                vt[k] = V[b, k] + tmp[k]
            if C >= 0:
                cross(W[C], q[part], tmp)
                for k in range(3):
                    vt[k] -= V[C, k] + tmp[k]
            vn = vt[0] * n[0] + vt[1] * n[1] + vt[2] * n[2]
            for k in range(3):
                gt[k] = vt[k] - vn * n[k]
            vtan = math.sqrt(gt[0] ** 2 + gt[1] ** 2 + gt[2] ** 2)
            if always_stick or overlap or vn <= 0.0:      # no normal approach speed: below any V_CN
                stick, vn_out, vt_out = True, 0.0, 0.0
            else:
                stick, vn_out, vt_out = outcome_scalar(vn, vtan, r[a], r2, kind2, grp, coef)
            if overlap:
                counts[C_OVERLAP] += 1
            nb = b
            if stick:
                c_ = ncon[0]
                ci[c_], cj[c_] = a, target
                ncon[0] += 1
                if C >= 0:
                    counts[C_MERGE] += 1
                    nb = merge(b, C, X, V, W, I, M, q, bid, mnext, nmem, periodic, Lb, q0, I1, d0, tmp)
                    nev[nb] = max(nev[b], nev[C])
                else:
                    counts[C_STICK_WALL if target < 0 else C_STICK_PART] += 1
                    k = b
                    while k >= 0:
                        for e in range(3):
                            x[k, e] = X[b, e] + q[k, e]
                            if periodic[e]:
                                x[k, e] -= Lb[e] * math.floor((x[k, e] - lo[e]) / Lb[e])
                            v[k, e] = 0.0
                        state[k] = DEPOSITED
                        tdep[k] = step + s
                        grid_insert(k, x, head, nxt, glo, cell, nc)
                        rdep[0] = max(rdep[0], r[k])
                        k = mnext[k]
                    for e in range(3):
                        W[b, e] = 0.0
                    nb = -1
            else:
                counts[C_REBOUND] += 1
                rebound(b, C, a, part, n, r[a], r2 if C >= 0 else 0.0, vn, gt, vn_out, vt_out, V, W, I, M, q,
                        Jv, K, arm, tmp, tmp2, d0)
            # new flights from s for the bodies that changed; then the events that may have changed
            for B in (nb, C if not stick else -1):
                if B < 0:
                    continue
                nev[B] += 1
                start_flight(B, s, step, h, X, V, W, I, q, bid, mnext, r, M, gas, has_drag, finite_re, brownian,
                             seed, flow_k, fp, grid, gvec, ch, chI, chR, chs, xs, xe, nev, u, x1, v1)
                if nev[B] > MAX_EVENTS:
                    counts[C_TRUNCATED] += 1
                    freeze(B, mnext, ch, chR, xs, xe)
                k = B
                while k >= 0:
                    for e in range(3):
                        d0[e] = xe[k, e] - xg[k, e]
                        dq[e] = xs[k, e] - xg[k, e]
                    min_image(d0, periodic, Lb)
                    min_image(dq, periodic, Lb)
                    cmax[0] = max(cmax[0], math.sqrt(d0[0] ** 2 + d0[1] ** 2 + d0[2] ** 2),
                                  math.sqrt(dq[0] ** 2 + dq[1] ** 2 + dq[2] ** 2))
                    k = mnext[k]
            stamp += 1
            old = (b, C)
            for B in old:             # bodies near the changed ones (their members, moved or deposited)
                if B < 0:
                    continue
                k = B
                while k >= 0:
                    reach = r[k] + rmax + 2.0 * cmax[0]
                    lo0, hi0, w0 = axis_range(xg[k, 0] - reach, xg[k, 0] + reach, 0, glo, cell, nc, periodic)
                    lo1, hi1, w1 = axis_range(xg[k, 1] - reach, xg[k, 1] + reach, 1, glo, cell, nc, periodic)
                    lo2, hi2, w2 = axis_range(xg[k, 2] - reach, xg[k, 2] + reach, 2, glo, cell, nc, periodic)
                    for aa in range(lo0, hi0 + 1):
                        for bb in range(lo1, hi1 + 1):
                            for c2 in range(lo2, hi2 + 1):
                                j = fhead[((aa % nc[0] if w0 else aa) * nc[1] + (bb % nc[1] if w1 else bb)) * nc[2]
                                          + (c2 % nc[2] if w2 else c2)]
                                while j >= 0:
                                    if state[j] == FREE:
                                        mark[bid[j]] = stamp
                                    j = fnext[j]
                    k = mnext[k]
            for f in range(nf):
                e = free[f]
                if bid[e] != e or state[e] != FREE:
                    continue
                if mark[e] == stamp or e == b or e == C or (evk[e] == EV_FREE and (bid[evp[e]] == b or
                                                                                  bid[evp[e]] == C or
                                                                                  state[evp[e]] != FREE)):
                    find_event(e, step, chs, xs, xe, x, r, bid, mnext, state, tdep, head, nxt, fhead, fnext, glo,
                               cell, nc, periodic, Lb, rdep, rmax, cmax, wgeom, evt, evk, evp, evm, p, pc, d0, dq,
                               q0, best_j)
        # the end of the step for the bodies still free
        k_f = 0
        for f in range(nf):
            b = free[f]
            if bid[b] != b or state[b] != FREE:
                continue
            body_at(b, 1.0, X, V, W, I, q, mnext, ch, chI, chs, gvec, Rt, I1, q0, vt)
            rotational_drag(b, chs[b, 1], W, I, q, mnext, r, gas, has_drag, K, q0)
            for e in range(3):
                if periodic[e]:
                    X[b, e] -= Lb[e] * math.floor((X[b, e] - lo[e]) / Lb[e])
            gone = False
            if outflow:
                for e in range(3):
                    if not periodic[e] and (X[b, e] < lo[e] or X[b, e] > hi[e]):
                        gone = True
            k = b
            while k >= 0:
                cross(W[b], q[k], tmp)
                for e in range(3):
                    x[k, e] = X[b, e] + q[k, e]
                    if periodic[e]:
                        x[k, e] -= Lb[e] * math.floor((x[k, e] - lo[e]) / Lb[e])
                    v[k, e] = V[b, e] + tmp[e]
                if gone:
                    state[k] = ESCAPED
                k = mnext[k]
            if gone:
                counts[C_ESCAPED] += nmem[b]          # spheres
            else:
                free[k_f] = b                 # the free list keeps its order (deterministic)
                k_f += 1
        nfree[0] = k_f
        step += 1
    return step


@njit(cache=True)
def deepest_overlap(x0, ri, x, r, head, nxt, glo, cell, nc, periodic, Lb, rdep, d0):
    """The deposited sphere that overlaps a sphere (x0, ri) most (by more than TOUCH_TOL), or -1."""
    reach = ri + rdep
    lo0, hi0, w0 = axis_range(x0[0] - reach, x0[0] + reach, 0, glo, cell, nc, periodic)
    lo1, hi1, w1 = axis_range(x0[1] - reach, x0[1] + reach, 1, glo, cell, nc, periodic)
    lo2, hi2, w2 = axis_range(x0[2] - reach, x0[2] + reach, 2, glo, cell, nc, periodic)
    best, best_j = 0.0, -1
    for a in range(lo0, hi0 + 1):
        for b in range(lo1, hi1 + 1):
            for c in range(lo2, hi2 + 1):
                j = head[((a % nc[0] if w0 else a) * nc[1] + (b % nc[1] if w1 else b)) * nc[2]
                         + (c % nc[2] if w2 else c)]
                while j >= 0:
                    for k in range(3):
                        d0[k] = x0[k] - x[j, k]
                    min_image(d0, periodic, Lb)
                    q = (d0[0] ** 2 + d0[1] ** 2 + d0[2] ** 2) / (ri + r[j]) ** 2 - 1.0
                    if q < -TOUCH_TOL and q < best:
                        best, best_j = q, j
                    j = nxt[j]
    return best_j


@njit(cache=True)
def push_out(x0, ri, x, r, head, nxt, glo, cell, nc, periodic, Lb, rdep, d0, target):
    """Move a sphere found inside deposited ones out to touch, from the deepest overlap first (at most
    MAX_EVENTS pushes); returns the last sphere it was pushed from (its contact) or `target`."""
    for _ in range(MAX_EVENTS):
        j = deepest_overlap(x0, ri, x, r, head, nxt, glo, cell, nc, periodic, Lb, rdep, d0)
        if j < 0:
            break
        for k in range(3):
            d0[k] = x0[k] - x[j, k]
        min_image(d0, periodic, Lb)
        dn = math.sqrt(d0[0] ** 2 + d0[1] ** 2 + d0[2] ** 2)
        for k in range(3):
            x0[k] += (ri + r[j] - dn) * d0[k] / dn
        target = j
    return target
