"""The surrogate collision kernel: the fitted criterion as scalar functions (``agglo.jit.hot``: plain Python,
and callable from other njit code such as a particle tracker once numba is loaded) and a loop over numpy
arrays, :func:`outcome_arrays` (compiled by criteria.formula for more than a few impacts, run as Python for
a few).

The same arithmetic is written once in C, ``criteria/c/agglo_criterion.h`` (included by the OpenFOAM plugin;
``tests/test_criterion_c.py`` compiles it and checks it against these functions on a table of cases).

Body 1 (radius r1) hits body 2 of kind ``SPHERE`` (radius r2), ``WALL`` (flat) or ``FIBRE`` (a fixed cylinder
of radius r2; impacts in the plane normal to its axis), with relative normal and tangential speeds vn
(> 0: approaching) and vt >= 0::

    R = r1 r2/(r1 + r2) (sphere, fibre) or r1 (wall);   m* = m1 m2/(m1 + m2) (sphere) or m1 (wall, fibre)
    V_CN0 = Phi(alpha(e0)) sqrt(F_C delta_C / m*)              exact head-on value (criteria.analytic)
    V_orb = sqrt(F_C L / m*),  L = r1 + r2,  Ad = V_CN0/V_orb    (our adhesion parameter; no V_orb on a wall)
    V_TM  = c0 (1 + c_mu mu) e_dry^c_e Ad^c_a V_orb               (inf for a flat wall)
    s = sqrt((vn/V_CN0)^2 + (vt/V_TM)^2) / (1 + b q),  q = (vt/V_TM)^2 / ((vn/V_CN0)^2 + (vt/V_TM)^2)
    stick <=> s < 1:  vn_out = 0, vt_out = k_stick vt
    rebound: e_n = e_dry sqrt(1 - 1/s),   e_t = 1 - min(k_r, k_mu mu (1 + e_n)(vn + k_a V_CN0)/vt)
    no approach (vn <= 0): no contact; vn_out = -vn, vt_out = vt (the body leaves untouched)

Along a ray vt = vn tan(theta) the boundary is V_CN(theta) = V_CN0 B(X), X = tan(theta) V_CN0/V_TM,
B(X) = (1 + b X^2/(1 + X^2))/sqrt(1 + X^2): for b = 0 the ellipse (vn/V_CN0)^2 + (vt/V_TM)^2 = 1; with
0 <= b < 1/2 (the fit) B still falls monotonically from 1 (B = 1 - (1/2 - b) X^2 + ... near head-on), and b
only reshapes the ellipse: flatter near head-on, and V_CN -> (1 + b) V_TM/tan(theta) at grazing angles.

V_TM is the orbital speed the adhesive bond can hold against the centripetal pull m* V_T^2/L: the
mechanism behind the drop of V_CN at high impact angle for pairs and fibres (and its absence on a flat
wall). Its friction factor (1 + c_mu mu) has the central-force limit at mu = 0 (no tangential force; the
DEM with sliding off). k_stick, the outgoing tangential fraction of a stuck body: 0 for a sphere pair (an
agglomerate: the pair moves on with its centre-of-mass velocity), 5/7 on a wall or fibre with mu > 0 (the
bonded sphere rolls on: rigid-body rolling of a solid sphere, I = 2/5 m r^2, which the limited rolling moment
lets it keep), 1 with mu = 0 (no tangential force at all).

vn_out is the separating normal speed: the outgoing relative velocity is vt_out t - vn_out n for an
incoming vt t + vn n. Coefficients come from ``data/coefficients.json`` by name (:data:`COEF_NAMES`), the
Phi and e_dry tables from ``data/phi_table.json``; what depends only on the materials is computed once per
call (:func:`material_groups`), the rest per impact.
"""
import math

import numpy as np
from agglo.jit import hot

from agglo.contact.damping import alpha_of_e
from agglo.contact.params import jkr_scales
from agglo.materials import RANGES, effective_pair

COEF_NAMES = ("c0", "c_mu", "c_e", "c_a", "b", "k_r", "k_mu", "k_a")
C_C0, C_CMU, C_CE, C_CA, C_B, C_KR, C_KMU, C_KA = range(len(COEF_NAMES))
NCOEF = len(COEF_NAMES)
SPHERE, WALL, FIBRE = 0, 1, 2
KIND_NAMES = ("sphere", "wall", "fibre")
ROLL_FRACTION = 5.0 / 7.0
# what depends only on the materials (and the kind of body 2): layout of material_groups' array, the same
# fields as the C header's agglo_groups, plus the densities for the per-impact masses
# kV0 = Phi^2 F_C delta_C / R^(4/3) and kFC = F_C/R (F_C ~ R, delta_C ~ R^(1/3): JKR scales at R = 1 m),
# kAd = kV0/kFC, kTM = c0 (1 + c_mu mu) e_dry^c_e
GROUP_NAMES = ("Estar", "gamma", "Phi", "eDry", "mu", "kStick", "kV0", "kFC", "kAd", "kTM", "rho1", "rho2",
               "alpha")
(G_ESTAR, G_GAMMA, G_PHI, G_EDRY, G_MU, G_KSTICK, G_KV0, G_KFC, G_KAD, G_KTM, G_RHO1, G_RHO2,
 G_ALPHA) = range(len(GROUP_NAMES))
# error codes of check_one (criteria.formula turns them into one-line InputErrors)
OK, BAD_VN, BAD_VT, BAD_R1, BAD_R2 = range(5)
# the speeds and radii the model takes (agglo.materials.RANGES): compile-time constants of check_one
V_MAX = RANGES["speed"][1]
R_MIN, R_MAX = RANGES["radius"][:2]
# return codes of agglo_decide in the C header
AGGLO_REBOUND, AGGLO_STICK, AGGLO_NO_CONTACT = 0, 1, 2


@hot
def prepare_groups(g, coef):
    """Fill the derived groups kV0, kFC, kAd, kTM of g from its first six (agglo_prepare_groups in the C
    header)."""
    FC, _, dC = jkr_scales(1.0, g[G_ESTAR], g[G_GAMMA])
    g[G_KV0] = g[G_PHI] * g[G_PHI] * FC * dC
    g[G_KFC] = FC
    g[G_KAD] = g[G_KV0] / FC if FC > 0.0 else 0.0
    g[G_KTM] = coef[C_C0] * (1.0 + coef[C_CMU] * g[G_MU]) * g[G_EDRY] ** coef[C_CE]


def material_groups(m1, m2, kind2, phi_a, phi_v, edry_v, coef):
    """The size-independent groups (GROUP_NAMES) of a material pair (7-arrays
    ``agglo.materials.MATERIAL_FIELDS``) for body 2 of kind ``kind2``: computed once per call, not per impact.
    alpha(e0) must lie in the Phi table (G_ALPHA says; criteria.formula refuses it)."""
    _, _, E, _, gam, e0, mu, _ = effective_pair(1.0, m1[0], m1[1], m1[2], m1[3], m1[4], m1[5], m1[6],
                                                math.inf, m2[0], m2[1], m2[2], m2[3], m2[4], m2[5], m2[6])
    g = np.empty(len(GROUP_NAMES))
    alpha = alpha_of_e(e0)
    g[G_ESTAR], g[G_GAMMA], g[G_MU], g[G_ALPHA] = E, gam, mu, alpha
    g[G_PHI] = np.interp(alpha, phi_a, phi_v)
    g[G_EDRY] = np.interp(alpha, phi_a, edry_v)
    g[G_KSTICK] = 0.0 if kind2 == SPHERE else (ROLL_FRACTION if mu > 0.0 else 1.0)
    g[G_RHO1], g[G_RHO2] = m1[2], m2[2]
    prepare_groups(g, coef)
    return g


@hot
def geometry(r1, r2, kind2, rho1, rho2):
    """(R, m*, L) of one impact: contact radius, effective mass, orbit radius (inf on a flat wall)."""
    m1 = 4.0 / 3.0 * math.pi * rho1 * r1 * r1 * r1
    if kind2 == WALL:
        return r1, m1, math.inf
    R = r1 * r2 / (r1 + r2)
    if kind2 == FIBRE:
        return R, m1, r1 + r2
    m2 = 4.0 / 3.0 * math.pi * rho2 * r2 * r2 * r2
    return R, m1 * m2 / (m1 + m2), r1 + r2


@hot
def speeds(R, meff, L, g, coef):
    """(V_CN0, V_TM) of one impact geometry (agglo_speeds in the C header): V_CN0^2 = kV0 R^(4/3)/m* (that is
    Phi^2 F_C delta_C/m*), V_orb^2 = kFC R L/m* (F_C L/m*), Ad^2 = (V_CN0/V_orb)^2 = kAd R^(1/3)/L,
    V_TM = kTM (Ad^2)^(c_a/2) V_orb."""
    r3 = R ** (1.0 / 3.0)
    im = 1.0 / meff
    v0 = math.sqrt(g[G_KV0] * R * r3 * im)
    if L == math.inf or g[G_KFC] == 0.0:
        return v0, math.inf
    vorb = math.sqrt(g[G_KFC] * R * L * im)
    return v0, g[G_KTM] * (g[G_KAD] * r3 / L) ** (0.5 * coef[C_CA]) * vorb


@hot
def severity(vn, vt, v0, vtm, coef):
    """s = sqrt((vn/V_CN0)^2 + (vt/V_TM)^2)/(1 + b q), q = (vt/V_TM)^2/(...), for vn > 0 (stick <=> s < 1).
    Homogeneous of degree 1 in (vn, vt): along a ray V_CN(theta) = 1/severity(1, tan(theta), ...). Outside
    1e-150..1e150 the terms are scaled by the larger one, so no square over- or underflows (vn = 1e-170
    with vt = 1 or 0 is fine)."""
    if not v0 > 0.0:
        return math.inf
    xn = vn / v0
    xt = 0.0 if vtm == math.inf else vt / vtm
    M = max(xn, xt)
    if 1e-150 < M < 1e150:
        d = xn * xn + xt * xt
        return math.sqrt(d) / (1.0 + coef[C_B] * (xt * xt / d))
    if M == 0.0:
        return 0.0
    u = xn / M
    w = xt / M
    d = u * u + w * w
    return M * math.sqrt(d) / (1.0 + coef[C_B] * (w * w / d))


@hot
def decide(vn, vt, v0, vtm, g, coef):
    """(stick, vn_out, vt_out) of one impact (agglo_decide in the C header; see the module docstring)."""
    if not vn > 0.0:                   # no approach: no contact, the body leaves untouched
        return False, 0.0 - vn, vt     # (0 - vn: vn = 0 leaves at 0, not -0)
    s = severity(vn, vt, v0, vtm, coef)
    stick = s < 1.0
    # both outcomes are computed and one is selected (no unpredictable branch); e_n is only used for s >= 1
    e_n = g[G_EDRY] * math.sqrt(max(1.0 - 1.0 / s, 0.0))
    e_t = 1.0
    if vt > 0.0:
        e_t = 1.0 - min(coef[C_KR], coef[C_KMU] * g[G_MU] * (1.0 + e_n) * (vn + coef[C_KA] * v0) / vt)
    return stick, (0.0 if stick else e_n * vn), (g[G_KSTICK] if stick else e_t) * vt


@hot
def vcn_of(theta, v0, vtm, coef):
    """V_CN at impact angle theta (rad) of one impact geometry: the ray vt = vn tan(theta) meets s = 1."""
    return 1.0 / severity(1.0, math.tan(theta), v0, vtm, coef)


@hot
def outcome_scalar(vn, vt, r1, r2, kind2, g, coef):
    """One impact: (stick, vn_out, vt_out); ``g`` from :func:`material_groups`. Call it from your own njit
    code (coupling.track does)."""
    R, meff, L = geometry(r1, r2, kind2, g[G_RHO1], g[G_RHO2])
    v0, vtm = speeds(R, meff, L, g, coef)
    return decide(vn, vt, v0, vtm, g, coef)


@hot
def check_one(vn, vt, r1, r2, kind2, acc):
    """The error code of one impact's inputs (OK if valid); for valid ones, widens the ranges in acc
    (r_min, r_max, ratio_min, R_min) that the domain warnings need."""
    if not (-V_MAX <= vn <= V_MAX):
        return BAD_VN
    if not (0.0 <= vt <= V_MAX):
        return BAD_VT
    if not (R_MIN <= r1 <= R_MAX):
        return BAD_R1
    acc[0], acc[1] = min(acc[0], r1), max(acc[1], r1)
    if kind2 == WALL:
        acc[3] = min(acc[3], r1)
        return OK
    if not (R_MIN <= r2 <= R_MAX):
        return BAD_R2
    acc[3] = min(acc[3], r1 * r2 / (r1 + r2))
    acc[2] = min(acc[2], min(r1, r2) / max(r1, r2))
    if kind2 == SPHERE:
        acc[0], acc[1] = min(acc[0], r2), max(acc[1], r2)
    return OK


def new_ranges():
    """The acc array of check_one before the first impact."""
    return np.array([math.inf, 0.0, math.inf, math.inf])


def outcome_arrays(vn, vt, r1, r2, kind2, g, coef, speeds_out, stick, vn_out, vt_out, acc):
    """Vectorized over equal-length arrays vn, vt, r1, r2 (every impact its own radii; one material pair);
    serial, one core. ``speeds_out``: also the outgoing speeds (:func:`decide`); else only the stick flags
    (the same decision, vn > 0 and severity < 1, without the restitution; vn_out/vt_out may then be empty).
    Validates each impact in the same pass: returns (code, index) of the first bad one ((OK, -1) if none;
    the outputs are then incomplete)."""
    for i in range(vn.shape[0]):
        code = check_one(vn[i], vt[i], r1[i], r2[i], kind2, acc)
        if code != OK:
            return code, i
        R, meff, L = geometry(r1[i], r2[i], kind2, g[G_RHO1], g[G_RHO2])
        v0, vtm = speeds(R, meff, L, g, coef)
        if speeds_out:
            st, a, b = decide(vn[i], vt[i], v0, vtm, g, coef)
            stick[i] = st
            vn_out[i] = a
            vt_out[i] = b
        else:
            stick[i] = vn[i] > 0.0 and severity(vn[i], vt[i], v0, vtm, coef) < 1.0
    return OK, -1
