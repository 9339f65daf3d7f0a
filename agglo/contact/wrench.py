"""From a law's generalized forces to body forces/torques and to mechanism powers.

Convention: ``n`` points from body i to body j; ``arm_i``/``arm_j`` are the lever arms from each centre to
the contact point, which lies on the contact plane (:func:`sphere_arms`, :func:`wall_arm`): the arms sum
to the centre distance, so the tangential force exerts no net torque on the pair and angular momentum
about the centre of mass is conserved to round-off (DESIGN.md section 2). With
``v_ij = v_i - v_j + (arm_i w_i + arm_j w_j) x n`` the normal approach rate is ``vn = v_ij . n`` (= d delta/dt),
the sliding velocity ``vs = v_ij - vn n`` and ``wrel = w_i - w_j``. The power each mechanism delivers to the
pair is then: normal ``-F vn``; tangential ``F_t . vs`` (spring, dashpot, and the friction force of a
slipping contact, G_FTF, each in its slot); rolling ``M_R . wrel``; twisting ``M_Q (wrel . n)``.
Both engines use exactly these two functions, so the kinematics and the energy tallies cannot drift apart.
"""
from ..jit import hot

from . import layout as L

# mechanism power slots
W_NEL, W_ND, W_TS, W_TD, W_RS, W_RD, W_QS, W_QD, W_TF = range(9)
NW = 9


@hot
def sphere_arms(ri, rj, delta):
    """Torque arms (arm_i, arm_j) of two spheres of radii ri, rj at overlap delta: the distances from each
    centre to the contact plane, the plane of the circle in which the undeformed spheres intersect (the
    JKR/Hertz contact circle). With the centre distance ``d = ri + rj - delta``:
    ``arm_i = (d^2 + ri^2 - rj^2)/(2 d) = ri - delta (2 rj - delta)/(2 d)``, ``arm_j = d - arm_i``
    (r - delta/2 each for equal spheres, LAMMPS's arm)."""
    d = ri + rj - delta
    arm_i = ri - delta * (2.0 * rj - delta) / (2.0 * d)
    return arm_i, d - arm_i


@hot
def wall_arm(ri, rc, delta):
    """Torque arm of a sphere on a wall at overlap delta: ``ri - delta`` on a plane (the limit rj -> inf
    of :func:`sphere_arms`); on a cylinder of radius ``rc > 0`` the sphere's arm of :func:`sphere_arms`."""
    if rc > 0.0:
        return sphere_arms(ri, rc, delta)[0]
    return ri - delta


@hot
def relative_kinematics(n, arm_i, arm_j, vi, vj, wi, wj, vs, wrel):
    """Fill vs (sliding velocity) and wrel; return the normal approach rate vn."""
    c0 = arm_i * wi[0] + arm_j * wj[0]
    c1 = arm_i * wi[1] + arm_j * wj[1]
    c2 = arm_i * wi[2] + arm_j * wj[2]
    u0 = vi[0] - vj[0] + (c1 * n[2] - c2 * n[1])
    u1 = vi[1] - vj[1] + (c2 * n[0] - c0 * n[2])
    u2 = vi[2] - vj[2] + (c0 * n[1] - c1 * n[0])
    vn = u0 * n[0] + u1 * n[1] + u2 * n[2]
    vs[0], vs[1], vs[2] = u0 - vn * n[0], u1 - vn * n[1], u2 - vn * n[2]
    for d in range(3):
        wrel[d] = wi[d] - wj[d]
    return vn


@hot
def body_wrench(g, n, arm_i, arm_j, F, Ti, Tj):
    """Force on i (j gets -F) and the torques on i and j from the generalized forces g."""
    fn = g[L.G_FNE] + g[L.G_FND]
    ft0 = g[L.G_FTS] + g[L.G_FTD] + g[L.G_FTF]
    ft1 = g[L.G_FTS + 1] + g[L.G_FTD + 1] + g[L.G_FTF + 1]
    ft2 = g[L.G_FTS + 2] + g[L.G_FTD + 2] + g[L.G_FTF + 2]
    F[0], F[1], F[2] = -fn * n[0] + ft0, -fn * n[1] + ft1, -fn * n[2] + ft2
    c0 = n[1] * ft2 - n[2] * ft1
    c1 = n[2] * ft0 - n[0] * ft2
    c2 = n[0] * ft1 - n[1] * ft0
    mq = g[L.G_MQS] + g[L.G_MQD]
    for d, c in ((0, c0), (1, c1), (2, c2)):
        m = g[L.G_MRS + d] + g[L.G_MRD + d] + mq * n[d]
        Ti[d] = arm_i * c + m
        Tj[d] = arm_j * c - m


@hot
def mechanism_powers(g, n, vn, vs, wrel, P):
    """Power of each mechanism's generalized force against the given relative kinematics."""
    P[W_NEL] = -g[L.G_FNE] * vn
    P[W_ND] = -g[L.G_FND] * vn
    ts = 0.0
    td = 0.0
    tf = 0.0
    rs = 0.0
    rd = 0.0
    wn = 0.0
    for d in range(3):
        ts += g[L.G_FTS + d] * vs[d]
        td += g[L.G_FTD + d] * vs[d]
        tf += g[L.G_FTF + d] * vs[d]
        rs += g[L.G_MRS + d] * wrel[d]
        rd += g[L.G_MRD + d] * wrel[d]
        wn += wrel[d] * n[d]
    P[W_TS], P[W_TD], P[W_RS], P[W_RD], P[W_TF] = ts, td, rs, rd, tf
    P[W_QS] = g[L.G_MQS] * wn
    P[W_QD] = g[L.G_MQD] * wn
