"""Rolling resistance (Marshall 2009 after Dominik & Tielens 1995; DESIGN.md section 2).

Rolling displacement ``xi_R = int v_L dt`` with the rolling velocity ``v_L = R (n x (omega_i - omega_j))``
(R the effective radius; this is the objective form of Wang et al. 2015 used by LAMMPS. Marshall used the
Kuhn & Bagi 2004 form, which adds a term in (r_j - r_i) and equals this one for equal spheres). Resistance
``k_R = 4 F_C (a/a0)^(3/2)`` [N] gives the moment ``|M| = k_R |xi_R|``, i.e. a force-like
``F_R = -(k_R/R) xi_R - eta_R v_L`` applied as ``M_i = R F_R x n`` (``M_j = -M_i``). The spring slips at
``|xi_R| = xi_crit`` (max moment ``k_R xi_crit``). Rolling damping ``eta_R = eta_N`` is our choice (the seed
and DESIGN leave it open; it mirrors ``eta_T = eta_N``) and is zero when damping is off.
Stored energy ``(k_R/R)|xi_R|^2/2``; stiffness-change work tallied (G_SR).
"""
import math

from ..jit import hot

from .layout import P_R, P_K2, P_XICRIT, H_XR, H_A, G_ETA, G_MRS, G_MRD, G_UR, G_DROLL, G_SR
from .sliding import keep_in_plane, spring_step_energy


@hot
def rolling_spring(p, h, a, n, wrel, wrel_drift, dt, g):
    R = p[P_R]
    # k_R/R with k_R = 4 F_C (a/a0)^1.5 = 4 sqrt(pi gamma E*) a^1.5 (finite as gamma -> 0)
    kap = p[P_K2] * a ** 1.5 / R
    kap_old = p[P_K2] * h[H_A] ** 1.5 / R
    keep_in_plane(h, H_XR, n)
    # v_L = R n x w
    vl0 = R * (n[1] * wrel[2] - n[2] * wrel[1])
    vl1 = R * (n[2] * wrel[0] - n[0] * wrel[2])
    vl2 = R * (n[0] * wrel[1] - n[1] * wrel[0])
    d0 = R * (n[1] * wrel_drift[2] - n[2] * wrel_drift[1])
    d1 = R * (n[2] * wrel_drift[0] - n[0] * wrel_drift[2])
    d2 = R * (n[0] * wrel_drift[1] - n[1] * wrel_drift[0])
    o0, o1, o2 = h[H_XR], h[H_XR + 1], h[H_XR + 2]
    x0 = h[H_XR] + d0 * dt
    x1 = h[H_XR + 1] + d1 * dt
    x2 = h[H_XR + 2] + d2 * dt
    xm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    t0, t1, t2 = x0, x1, x2
    xc = p[P_XICRIT]
    if xm > xc:
        s = xc / xm
        x0, x1, x2 = x0 * s, x1 * s, x2 * s
    g[G_SR], g[G_DROLL] = spring_step_energy(kap_old, kap, o0, o1, o2, t0, t1, t2, x0, x1, x2)
    h[H_XR], h[H_XR + 1], h[H_XR + 2] = x0, x1, x2
    eta = g[G_ETA]
    fs0, fs1, fs2 = -kap * x0, -kap * x1, -kap * x2
    fd0, fd1, fd2 = -eta * vl0, -eta * vl1, -eta * vl2
    # M = R F x n
    g[G_MRS] = R * (fs1 * n[2] - fs2 * n[1])
    g[G_MRS + 1] = R * (fs2 * n[0] - fs0 * n[2])
    g[G_MRS + 2] = R * (fs0 * n[1] - fs1 * n[0])
    g[G_MRD] = R * (fd1 * n[2] - fd2 * n[1])
    g[G_MRD + 1] = R * (fd2 * n[0] - fd0 * n[2])
    g[G_MRD + 2] = R * (fd0 * n[1] - fd1 * n[0])
    g[G_UR] = 0.5 * kap * (x0 * x0 + x1 * x1 + x2 * x2)


@hot
def rolling_none(p, h, a, n, wrel, wrel_drift, dt, g):
    pass
