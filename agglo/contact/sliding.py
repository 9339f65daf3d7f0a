"""Sliding resistance: spring-dashpot with a Coulomb limit (Marshall 2009, the seed's section 2.2).

``F_s = -k_T xi - eta_T v_s``, ``k_T = 8 G* a``, ``eta_T = eta_N``; limit ``mu_f |F_ne + 2 F_C|``
(adhesion lets a contact carry friction at zero load). The spring ``xi`` is kept in the tangent plane
every step (normal part removed, rescaled to its old length). On slip (|F_trial| > limit) spring and
dashpot are scaled by the same factor s = limit/|F_trial|, which resets the spring so the total force sits
on the limit. The sliding dissipation of a step is the slip times the mean spring force,
``(k_old xi_old + k xi_new)/2 . (xi_trial - xi_new)``; because k_T follows a, ``U = k_T |xi|^2/2`` also
changes with no work done, by ``(k - k_old)/2 xi_old . xi_new`` per step, which is tallied as stiffness
work (G_ST), not hidden in a dissipation. Both forms follow from the discrete balance of the trapezoidal
work (:func:`spring_step_energy`), so the budget converges at second order; the released spring energy
``k (|xi_trial|^2 - |xi_new|^2)/2`` would instead add a first-order error ``k |slip|^2/2`` per step.
"""
import math

from ..jit import hot

from .layout import P_GEFF, P_FC, P_MU, H_XT, H_A, G_FNE, G_ETA, G_FTS, G_FTD, G_UT, G_DSLIDE, G_ST


@hot
def keep_in_plane(h, i0, n):
    """Remove the normal part of the spring h[i0:i0+3] and rescale it to its old length."""
    x0, x1, x2 = h[i0], h[i0 + 1], h[i0 + 2]
    old = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if old == 0.0:
        return 0.0
    dn = x0 * n[0] + x1 * n[1] + x2 * n[2]
    x0 -= dn * n[0]
    x1 -= dn * n[1]
    x2 -= dn * n[2]
    new = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    s = old / new if new > 0.0 else 0.0
    h[i0], h[i0 + 1], h[i0 + 2] = x0 * s, x1 * s, x2 * s
    return old * old if new > 0.0 else 0.0


@hot
def spring_step_energy(k_old, k, o0, o1, o2, t0, t1, t2, n0, n1, n2):
    """(stiffness work, slip dissipation) of one spring step old -> trial -> new (after slip).

    From the discrete balance of a spring force -k xi whose work is taken with the trapezoidal
    (kick-drift-kick) rule: ``S = (k - k_old)/2 xi_old.xi_new`` and
    ``D = (k_old xi_old + k xi_new)/2 . (xi_trial - xi_new)`` (slip times the mean spring force).
    """
    S = 0.5 * (k - k_old) * (o0 * n0 + o1 * n1 + o2 * n2)
    D = 0.5 * ((k_old * o0 + k * n0) * (t0 - n0) + (k_old * o1 + k * n1) * (t1 - n1)
               + (k_old * o2 + k * n2) * (t2 - n2))
    return S, D


@hot
def sliding_spring(p, h, a, n, vs, vs_drift, dt, g):
    k = 8.0 * p[P_GEFF] * a
    k_old = 8.0 * p[P_GEFF] * h[H_A]
    keep_in_plane(h, H_XT, n)
    o0, o1, o2 = h[H_XT], h[H_XT + 1], h[H_XT + 2]
    for d in range(3):
        h[H_XT + d] += vs_drift[d] * dt
    eta = g[G_ETA]
    fs0 = -k * h[H_XT]
    fs1 = -k * h[H_XT + 1]
    fs2 = -k * h[H_XT + 2]
    fd0, fd1, fd2 = -eta * vs[0], -eta * vs[1], -eta * vs[2]
    f0, f1, f2 = fs0 + fd0, fs1 + fd1, fs2 + fd2
    fmag = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    lim = p[P_MU] * abs(g[G_FNE] + 2.0 * p[P_FC])
    t0, t1, t2 = h[H_XT], h[H_XT + 1], h[H_XT + 2]
    if fmag > lim and k > 0.0:
        # slip: scale spring and dashpot by the same factor so the total sits on the limit
        s = lim / fmag
        for d in range(3):
            h[H_XT + d] *= s
        fs0, fs1, fs2 = fs0 * s, fs1 * s, fs2 * s
        fd0, fd1, fd2 = fd0 * s, fd1 * s, fd2 * s
    elif k == 0.0:
        h[H_XT] = h[H_XT + 1] = h[H_XT + 2] = 0.0
    g[G_ST], g[G_DSLIDE] = spring_step_energy(k_old, k, o0, o1, o2, t0, t1, t2,
                                              h[H_XT], h[H_XT + 1], h[H_XT + 2])
    g[G_FTS], g[G_FTS + 1], g[G_FTS + 2] = fs0, fs1, fs2
    g[G_FTD], g[G_FTD + 1], g[G_FTD + 2] = fd0, fd1, fd2
    g[G_UT] = 0.5 * k * (h[H_XT] ** 2 + h[H_XT + 1] ** 2 + h[H_XT + 2] ** 2)


@hot
def sliding_none(p, h, a, n, vs, vs_drift, dt, g):
    pass
