"""Rolling resistance (Marshall 2009, J. Comput. Phys. 228, 1541, after Dominik & Tielens 1995; DESIGN.md
section 2).

Rolling displacement ``xi_R = int v_L dt`` with the rolling velocity ``v_L = R (n x (omega_i - omega_j))``
(R the effective radius; this is the objective form of Wang et al. 2015 used by LAMMPS. Marshall used the
Kuhn & Bagi 2004 form, which adds a term in (r_j - r_i) and equals this one for equal spheres). Resistance
``k_R = 4 F_C (a/a0)^(3/2)`` [N] (= 4 sqrt(pi gamma E*) a^1.5, finite as gamma -> 0) acts on the rolling
displacement: a force-like ``F_R = -(k_R/R) xi_R - eta_R v_L`` applied as the moment ``M_i = R F_R x n``
(``M_j = -M_i``), ``|M| = R |F_R|``. Rolling damping ``eta_R = eta_N`` is our choice (the seed and DESIGN
leave it open; it mirrors ``eta_T = eta_N``) and is zero when damping is off.

Limit (Marshall 2009; DESIGN "limited at xi_crit"): the whole moment, spring and dashpot together, never
exceeds ``k_R xi_crit``, i.e. ``|F_R| <= (k_R/R) xi_crit``. The slip rule is the sliding law's spring
reset (:mod:`.sliding`): with the trial ``xi* = xi_old + v_L dt`` and ``F* = -(k_R/R) xi* - eta_R v_L``,
a contact within the limit takes spring and dashpot; beyond it the moment is the limit along the trial,
``F_R = (k_R/R) xi_crit F*/|F*|``, carried by the spring reset to ``xi_R = -F_R R/k_R`` (length xi_crit)
when the trial spring reaches xi_crit; otherwise the spring keeps its trial and the rest of the limit
moment sits in the dashpot slot (a reset must not lengthen the spring: that would create energy). A bonded sphere therefore rolls on against a bounded moment (it
decelerates at ``k_R xi_crit/(1.4 m r)`` on a wall). Stored energy ``(k_R/R)|xi_R|^2/2``; the slip
dissipation and the stiffness-change work (G_SR) follow :func:`.sliding.spring_step_energy`; all of it,
the dashpot's work included, is tallied as ``rolling``. With gamma = 0 (Hertz) k_R = 0: no rolling moment.
"""
import math

from ..jit import hot, hot_large

from . import layout as L

L.declare('rolling', params=('R', 'K2', 'XICRIT'),
          history=('A', ('XR', 3)),
          output=('ETA', ('MRS', 3), ('MRD', 3), 'UR', 'DROLL', 'SR'))
from .sliding import keep_in_plane, spring_step_energy


@hot_large
def rolling_spring(p, h, a, n, wrel, wrel_drift, dt, g):
    R = p[L.P_R]
    kap = p[L.P_K2] * a * math.sqrt(a) / R       # k_R/R (a^1.5 as a sqrt(a): no pow call)
    kap_old = p[L.P_K2] * h[L.H_A] * math.sqrt(h[L.H_A]) / R
    keep_in_plane(h, L.H_XR, n)
    o0, o1, o2 = h[L.H_XR], h[L.H_XR + 1], h[L.H_XR + 2]
    # trial spring: advanced with v_L = R n x w of the drift
    t0 = o0 + R * (n[1] * wrel_drift[2] - n[2] * wrel_drift[1]) * dt
    t1 = o1 + R * (n[2] * wrel_drift[0] - n[0] * wrel_drift[2]) * dt
    t2 = o2 + R * (n[0] * wrel_drift[1] - n[1] * wrel_drift[0]) * dt
    eta = g[L.G_ETA]
    fd0 = -eta * R * (n[1] * wrel[2] - n[2] * wrel[1])
    fd1 = -eta * R * (n[2] * wrel[0] - n[0] * wrel[2])
    fd2 = -eta * R * (n[0] * wrel[1] - n[1] * wrel[0])
    fs0, fs1, fs2 = -kap * t0, -kap * t1, -kap * t2
    f0, f1, f2 = fs0 + fd0, fs1 + fd1, fs2 + fd2
    fmag = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    lim = kap * p[L.P_XICRIT]
    x0, x1, x2 = t0, t1, t2
    if kap == 0.0:                             # Hertz: no rolling resistance
        x0 = x1 = x2 = fs0 = fs1 = fs2 = fd0 = fd1 = fd2 = 0.0
    elif fmag > lim:
        # slip: the limit moment along the trial force
        s = lim / fmag
        if math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) >= p[L.P_XICRIT]:   # carried by the reset spring
            fs0, fs1, fs2 = f0 * s, f1 * s, f2 * s
            fd0 = fd1 = fd2 = 0.0
            x0, x1, x2 = -fs0 / kap, -fs1 / kap, -fs2 / kap
        else:                                  # the spring keeps its trial; the rest of the limit
            fd0, fd1, fd2 = f0 * s - fs0, f1 * s - fs1, f2 * s - fs2
    g[L.G_SR], g[L.G_DROLL] = spring_step_energy(kap_old, kap, o0, o1, o2, t0, t1, t2, x0, x1, x2)
    h[L.H_XR], h[L.H_XR + 1], h[L.H_XR + 2] = x0, x1, x2
    # M = R F x n
    g[L.G_MRS] = R * (fs1 * n[2] - fs2 * n[1])
    g[L.G_MRS + 1] = R * (fs2 * n[0] - fs0 * n[2])
    g[L.G_MRS + 2] = R * (fs0 * n[1] - fs1 * n[0])
    g[L.G_MRD] = R * (fd1 * n[2] - fd2 * n[1])
    g[L.G_MRD + 1] = R * (fd2 * n[0] - fd0 * n[2])
    g[L.G_MRD + 2] = R * (fd0 * n[1] - fd1 * n[0])
    g[L.G_UR] = 0.5 * kap * (x0 * x0 + x1 * x1 + x2 * x2)


@hot
def rolling_none(p, h, a, n, wrel, wrel_drift, dt, g):
    pass
