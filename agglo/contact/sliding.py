"""Sliding resistance: spring-dashpot with a Coulomb limit (Marshall 2009, J. Comput. Phys. 228, 1541,
section 2; the seed's section 2.2; DESIGN.md section 2).

``F_s = -k_T xi - eta_T v_s``, ``k_T = 8 G* a``, ``eta_T = eta_N``; limit ``F_lim = mu_f |F_ne + 2 F_C|``
(adhesion lets a contact carry friction at zero load; the critical normal force is the normal law's,
``g[G_FCRIT]``). The spring ``xi`` is kept in the tangent plane every step (normal part removed, rescaled to
its old length).

Slip rule (Marshall 2009's spring reset, the same in the rolling and twisting laws). Each step forms the
trial spring ``xi* = xi_old + v_s dt`` and the trial force ``F* = -k_T xi* - eta_T v_s``:

- stuck, ``|F*| <= F_lim``: spring ``-k_T xi*`` and dashpot ``-eta_T v_s`` act; ``xi = xi*``;
- slipping, ``|F*| > F_lim``: the force is the Coulomb force ``F = F_lim F*/|F*|`` and the dashpot
  carries nothing. If the trial spring alone reaches the limit (``k_T |xi*| >= F_lim``) it is reset to
  carry the whole force, ``xi = -F/k_T`` (its critical stretch ``F_lim/k_T``); otherwise the reset would
  lengthen it, creating elastic energy from nothing, so it keeps its trial stretch and the rest of the
  Coulomb force, ``F + k_T xi*``, is the friction force G_FTF.

So the total never exceeds the limit, ``tangential_damping`` (the dashpot's work) accrues only while the
contact is stuck, and while it slips the work of the friction force goes to ``sliding``: the work of
G_FTF (engine mechanism W_TF) plus the slip of the spring reset times its mean force,
``(k_old xi_old + k xi_new)/2 . (xi* - xi_new)``. Because k_T follows a, ``U = k_T |xi|^2/2`` also
changes with no work done, by ``(k - k_old)/2 xi_old . xi_new`` per step, which is tallied as stiffness
work (G_ST), not hidden in a dissipation. Both forms follow from the discrete balance of the trapezoidal
work (:func:`spring_step_energy`), so the budget converges at second order.
"""
import math

from ..jit import hot, hot_large

from . import layout as L

L.declare('sliding', params=('GEFF', 'MU'),
          history=('A', ('XT', 3)),
          output=('FCRIT', 'ETA', ('FTS', 3), ('FTD', 3), ('FTF', 3), 'UT', 'DSLIDE', 'ST'))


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


@hot_large
def sliding_spring(p, h, a, n, vs, vs_drift, dt, g):
    k = 8.0 * p[L.P_GEFF] * a
    k_old = 8.0 * p[L.P_GEFF] * h[L.H_A]
    keep_in_plane(h, L.H_XT, n)
    o0, o1, o2 = h[L.H_XT], h[L.H_XT + 1], h[L.H_XT + 2]
    t0, t1, t2 = o0 + vs_drift[0] * dt, o1 + vs_drift[1] * dt, o2 + vs_drift[2] * dt
    eta = g[L.G_ETA]
    fd0, fd1, fd2 = -eta * vs[0], -eta * vs[1], -eta * vs[2]
    fs0, fs1, fs2 = -k * t0, -k * t1, -k * t2
    f0, f1, f2 = fs0 + fd0, fs1 + fd1, fs2 + fd2
    fmag = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    lim = p[L.P_MU] * g[L.G_FCRIT]
    x0, x1, x2 = t0, t1, t2
    ff0 = ff1 = ff2 = 0.0
    if k == 0.0:                               # Hertz at first touch: no contact area, no force
        x0 = x1 = x2 = fs0 = fs1 = fs2 = fd0 = fd1 = fd2 = 0.0
    elif fmag > lim:
        # slip: the Coulomb force along the trial force; no dashpot
        s = lim / fmag
        fd0 = fd1 = fd2 = 0.0
        if k * math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) >= lim:     # the spring reset carries it all
            fs0, fs1, fs2 = f0 * s, f1 * s, f2 * s
            x0, x1, x2 = -fs0 / k, -fs1 / k, -fs2 / k
        else:                                  # the spring keeps its trial stretch; the rest is friction
            ff0, ff1, ff2 = f0 * s - fs0, f1 * s - fs1, f2 * s - fs2
    g[L.G_ST], g[L.G_DSLIDE] = spring_step_energy(k_old, k, o0, o1, o2, t0, t1, t2, x0, x1, x2)
    h[L.H_XT], h[L.H_XT + 1], h[L.H_XT + 2] = x0, x1, x2
    g[L.G_FTS], g[L.G_FTS + 1], g[L.G_FTS + 2] = fs0, fs1, fs2
    g[L.G_FTD], g[L.G_FTD + 1], g[L.G_FTD + 2] = fd0, fd1, fd2
    g[L.G_FTF], g[L.G_FTF + 1], g[L.G_FTF + 2] = ff0, ff1, ff2
    g[L.G_UT] = 0.5 * k * (x0 * x0 + x1 * x1 + x2 * x2)


@hot
def sliding_none(p, h, a, n, vs, vs_drift, dt, g):
    pass
