"""JKR elastic-adhesive normal contact with hysteresis (Johnson, Kendall & Roberts 1971; the seed's Eq. 1-2).

With ``x = a/a0``::

    F_ne/F_C = 4 x^3 - 4 x^(3/2),   delta/delta_C = 6^(1/3) (2 x^2 - (4/3) x^(1/2)),
    F_C = 3 pi gamma R,  a0 = (9 pi gamma R^2/E*)^(1/3),  delta_C = a0^2/(2 6^(1/3) R).

We use the equivalent dimensional form, which stays finite as gamma -> 0 (Hertz)::

    delta(a) = a^2/R - c sqrt(a),        c  = 2 sqrt(pi gamma/E*)
    F(a)     = 4 E* a^3/(3R) - K2 a^1.5,  K2 = 4 sqrt(pi gamma E*)

and the potential of the bonded branch, ``U(a) = int_0^delta F d delta'`` (zero at first touch)::

    U(a) = 8 E* a^5/(15 R^2) - (8/3) sqrt(pi gamma E*) a^3.5/R + 2 pi gamma a^2 - U(a_touch)

(dU/da = F d delta/da, checked in the tests). Hysteresis (DESIGN.md): no force until the surfaces touch
(delta = 0, a jumps to a_touch = a0 (2/3)^(2/3), F = -8/9 F_C); the bond then holds while
delta > delta_break: -delta_C by default (a = a0 6^(-2/3), F = -5/9 F_C), or the force minimum
-0.4807 delta_C (F = -F_C, LAMMPS). U(a_break) is the energy a touch-break cycle leaves behind.

a(delta) solves the quartic ``s^4/R - c s - delta = 0`` in ``s = sqrt(a)`` for its largest real root:
f is convex for s > 0 and increasing right of s_b, ``s_b^3 = c R/4`` (the break point at -delta_C),
so Newton started at or above s_b converges monotonically from above -- never NaN, exact to round-off.

The normal law owns its facts (as LAMMPS's GranSubModNormal does); the other laws and the engines ask it:
:func:`jkr_scales`, the touch (delta = 0) and break (delta_break, :func:`landmarks`) points and
:func:`bond_reach` (the widest gap a bond survives, for the neighbour list), :func:`potential_raw` (the one
JKR potential), :func:`normal_stiffness` (dF/d delta, for the time step), and the critical normal force of
the friction limits ``|F_ne + 2 F_C|`` that :func:`normal_jkr` writes into ``g[G_FCRIT]`` for the sliding
and twisting laws.
"""
import math

from ..jit import hot, hot_large

from . import layout as L

L.declare('normal', params=('R', 'EEFF', 'GAMMA', 'FC', 'A0', 'DC', 'C', 'K2', 'ABREAK', 'DBREAK', 'ATOUCH', 'U0',
                          'UBREAK', 'SB'),
          history=('A', 'UOFF'),
          output=('A', 'FNE', 'FCRIT', 'UN'))

BREAK_MODES = ("overlap", "pulloff_force")


@hot
def jkr_scales(R, E, gamma):
    """JKR scales (the seed's Eq. 2): F_C = 3 pi gamma R, a0 = (9 pi gamma R^2/E*)^(1/3),
    delta_C = a0^2/(2 6^(1/3) R). Plain arithmetic: works on floats, numpy arrays and under numba."""
    FC = 3.0 * math.pi * gamma * R
    a0 = (9.0 * math.pi * gamma * R * R / E) ** (1.0 / 3.0)
    return FC, a0, a0 * a0 / (2.0 * 6.0 ** (1.0 / 3.0) * R)



def bond_reach(R, E, gamma):
    """The widest gap (m) a bond survives: delta_C, the seed's break point, which lies beyond the
    pull-off-force break of LAMMPS (0.4807 delta_C); 0 for Hertz (gamma = 0)."""
    return jkr_scales(R, E, gamma)[2] if gamma > 0.0 else 0.0


def normal_stiffness(a, R, E, gamma):
    """dF/d delta of the bonded branch at contact radius a: (4 E* a^2/R - 6 sqrt(pi gamma E*) a^0.5) /
    (2 a/R - sqrt(pi gamma/E*) a^-0.5), from F(a) and delta(a) above; 2 E* a for Hertz."""
    return (4.0 * E * a * a / R - 6.0 * math.sqrt(math.pi * gamma * E * a)) / \
        (2.0 * a / R - math.sqrt(math.pi * gamma / (E * a)))


@hot
def delta_of_a(a, R, c):
    return a * a / R - c * math.sqrt(a)


@hot
def force_of_a(a, R, E, K2):
    return 4.0 * E * a ** 3 / (3.0 * R) - K2 * a * math.sqrt(a)     # a^1.5 as a sqrt(a): no pow call


@hot
def potential_raw(a, R, E, gamma):
    return (8.0 * E * a ** 5 / (15.0 * R * R)
            - 8.0 / 3.0 * math.sqrt(math.pi * gamma * E) * a ** 3 * math.sqrt(a) / R
            + 2.0 * math.pi * gamma * a * a)


@hot
def turning_root(R, c):
    """s_b = sqrt(a) at the turning point of delta(a) (delta = -delta_C): s_b^3 = c R/4. Stored once per
    contact (P_SB), so the per-step solve has no cube root."""
    return (c * R / 4.0) ** (1.0 / 3.0)


@hot
def contact_radius(delta, R, c, sb, a_guess):
    """Largest real root a of delta = a^2/R - c sqrt(a); a_break-clamped below the turning point
    (sb = :func:`turning_root`)."""
    if c == 0.0:                               # Hertz: closed form
        return math.sqrt(R * delta) if delta > 0.0 else 0.0
    if delta <= sb ** 4 / R - c * sb:           # at or beyond the turning point
        return sb * sb
    s = math.sqrt(a_guess) if a_guess > 0.0 else 0.0
    if s <= sb:                                 # start from an upper bound (see module docstring)
        s = max((2.0 * R * max(delta, 0.0)) ** 0.25, (2.0 * c * R) ** (1.0 / 3.0))
    for _ in range(200):
        f = s ** 4 / R - c * s - delta
        fp = 4.0 * s ** 3 / R - c
        if fp <= 0.0:
            break
        step = f / fp
        s_new = s - step
        if s_new <= sb:                         # guard: stay on the convex increasing branch
            s_new = 0.5 * (s + sb)
        if abs(s_new - s) <= 4e-16 * s:
            s = s_new
            break
        s = s_new
    return s * s


def landmarks(R, E, gamma, break_at="overlap"):
    """JKR scales and branch end points of one contact (plain Python floats), read off the one
    implementation of the contact parameters (:func:`agglo.contact.params.fill_params`)."""
    import numpy as np
    from . import layout as L
    from .params import fill_params
    if break_at not in BREAK_MODES:
        raise ValueError(break_at)
    p = np.zeros(L.NP)
    fill_params(p, R, 1.0, E, 1.0, gamma, 0.0, 1.0, 0.0, break_at == "overlap")
    return dict(c=p[L.P_C], K2=p[L.P_K2], F_C=p[L.P_FC], a0=p[L.P_A0], delta_C=p[L.P_DC], a_touch=p[L.P_ATOUCH],
                a_break=p[L.P_ABREAK], delta_break=p[L.P_DBREAK], U0=p[L.P_U0], U_break=p[L.P_UBREAK], s_b=p[L.P_SB])


@hot_large
def normal_jkr(p, h, delta, g):
    """Normal slot: contact radius, elastic force (repulsive > 0), the critical normal force of the
    friction limits |F_ne + 2 F_C| (Marshall 2009: adhesion lets a contact carry friction at zero load) and
    the stored energy of the bonded branch.

    Past the turning point (delta < -delta_C, reachable only inside a fixed step) a stays at its turning
    value and the force with it; the potential continues linearly, U = U_t + F_t (delta - delta_t), so the
    work that force does there is stored, not lost."""
    R = p[L.P_R]
    E = p[L.P_EEFF]
    a = contact_radius(delta, R, p[L.P_C], p[L.P_SB], h[L.H_A])
    g[L.G_A] = a
    f = force_of_a(a, R, E, p[L.P_K2])
    g[L.G_FNE] = f
    g[L.G_FCRIT] = abs(f + 2.0 * p[L.P_FC])
    U = potential_raw(a, R, E, p[L.P_GAMMA]) - p[L.P_U0] - h[L.H_UOFF]
    d_a = delta_of_a(a, R, p[L.P_C])
    if delta < d_a:
        U += f * (delta - d_a)
    g[L.G_UN] = U
    return a
