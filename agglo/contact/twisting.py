"""Twisting resistance (Marshall 2009, J. Comput. Phys. 228, 1541; DESIGN.md section 2).

Twist angle ``phi = int (omega_i - omega_j).n dt``; moment on i ``M_Q = -(k_Q phi + eta_Q dphi/dt) n`` with
``k_Q = k_T a^2/2 = 4 G* a^3``, ``eta_Q = eta_T a^2/2``, limited at ``M_lim = (2/3) a mu_f |F_ne + 2 F_C|``
(the critical normal force is the normal law's, ``g[G_FCRIT]``). Slip rule as in :mod:`.sliding`: with the
trial ``phi* = phi_old + dphi/dt dt`` and ``M* = -k_Q phi* - eta_Q dphi/dt``, within the limit spring and
dashpot act; beyond it the moment is ``M_lim sign(M*)``, carried by the spring reset to
``phi = -M/k_Q`` when the trial spring reaches the limit (``k_Q |phi*| >= M_lim``), else the spring keeps
its trial and the rest of the limit sits in the dashpot slot (a reset never lengthens the spring). Stored energy ``k_Q phi^2/2``; slip dissipation and
stiffness-change work (G_SQ) from :func:`.sliding.spring_step_energy`; all of it, the dashpot's work
included, is tallied as ``twisting``.
"""
from ..jit import hot

from .sliding import spring_step_energy

from . import layout as L

L.declare('twisting', params=('GEFF', 'MU'),
          history=('A', 'PHI'),
          output=('FCRIT', 'ETA', 'MQS', 'MQD', 'UQ', 'DTWIST', 'SQ'))


@hot
def twisting_spring(p, h, a, n, wrel, wrel_drift, dt, g):
    k = 4.0 * p[L.P_GEFF] * a ** 3
    k_old = 4.0 * p[L.P_GEFF] * h[L.H_A] ** 3
    phi_old = h[L.H_PHI]
    rate = wrel[0] * n[0] + wrel[1] * n[1] + wrel[2] * n[2]
    rate_d = wrel_drift[0] * n[0] + wrel_drift[1] * n[1] + wrel_drift[2] * n[2]
    phi_tr = phi_old + rate_d * dt
    ms = -k * phi_tr
    md = -g[L.G_ETA] * a * a / 2.0 * rate
    m = ms + md
    lim = 2.0 / 3.0 * a * p[L.P_MU] * g[L.G_FCRIT]
    phi = phi_tr
    if k == 0.0:
        phi = ms = md = 0.0
    elif abs(m) > lim:
        ml = lim if m > 0.0 else -lim          # the limit
        if k * abs(phi_tr) >= lim:             # carried by the reset spring
            ms, md = ml, 0.0
            phi = -ms / k
        else:                                  # the spring keeps its trial; the rest of the limit
            md = ml - ms
    g[L.G_SQ], g[L.G_DTWIST] = spring_step_energy(k_old, k, phi_old, 0.0, 0.0, phi_tr, 0.0, 0.0, phi, 0.0, 0.0)
    h[L.H_PHI] = phi
    g[L.G_MQS] = ms
    g[L.G_MQD] = md
    g[L.G_UQ] = 0.5 * k * phi * phi


@hot
def twisting_none(p, h, a, n, wrel, wrel_drift, dt, g):
    pass
