"""Twisting resistance (Marshall 2009; DESIGN.md section 2).

Twist angle ``phi = int (omega_i - omega_j).n dt``; moment on i ``M_Q = -(k_Q phi + eta_Q dphi/dt) n`` with
``k_Q = k_T a^2/2 = 4 G* a^3``, ``eta_Q = eta_T a^2/2``, limited at ``(2/3) a mu_f |F_ne + 2 F_C|``;
on slip spring and dashpot are scaled onto the limit as in :mod:`.sliding`. Stored energy ``k_Q phi^2/2``; stiffness-change
work tallied (G_SQ).
"""
from ..jit import hot

from .sliding import spring_step_energy

from .layout import P_GEFF, P_FC, P_MU, H_PHI, H_A, G_FNE, G_ETA, G_MQS, G_MQD, G_UQ, G_DTWIST, G_SQ


@hot
def twisting_spring(p, h, a, n, wrel, wrel_drift, dt, g):
    k = 4.0 * p[P_GEFF] * a ** 3
    k_old = 4.0 * p[P_GEFF] * h[H_A] ** 3
    phi = h[H_PHI]
    rate = wrel[0] * n[0] + wrel[1] * n[1] + wrel[2] * n[2]
    rate_d = wrel_drift[0] * n[0] + wrel_drift[1] * n[1] + wrel_drift[2] * n[2]
    phi_old = phi
    phi += rate_d * dt
    ms = -k * phi
    md = -g[G_ETA] * a * a / 2.0 * rate
    m = ms + md
    lim = 2.0 / 3.0 * a * p[P_MU] * abs(g[G_FNE] + 2.0 * p[P_FC])
    phi_tr = phi
    if abs(m) > lim and k > 0.0:
        s = lim / abs(m)                      # same slip rule as sliding
        ms *= s
        md *= s
        phi *= s
    elif k == 0.0:
        phi = 0.0
    g[G_SQ], g[G_DTWIST] = spring_step_energy(k_old, k, phi_old, 0.0, 0.0, phi_tr, 0.0, 0.0, phi, 0.0, 0.0)
    h[H_PHI] = phi
    g[G_MQS] = ms
    g[G_MQD] = md
    g[G_UQ] = 0.5 * k * phi * phi


@hot
def twisting_none(p, h, a, n, wrel, wrel_drift, dt, g):
    pass
