"""The generalized sticking criterion: public API over the numba kernel (criteria.kernel).

    criteria.sticks(vn, vt, r1, r2, material=None, material2=None)    -> bool array
    criteria.outcome(vn, vt, r1, r2, ...)                            -> (stick, vn_out, vt_out)
    criteria.vcn(theta_deg, r1, r2, ...)                             -> V_CN(theta)

vn, vt: normal and tangential relative impact speeds (m/s, >= 0); r2 = inf (or 'wall') for a wall;
materials default to the reference material (agglo.Material()). Arrays broadcast. A warning
(CriterionDomainWarning) is issued for inputs outside the fitted domain (criteria.sweep.DOMAIN).
"""
from __future__ import annotations

import functools
import json
import warnings

import numpy as np

from .analytic import DATA, phi_table
from .kernel import C_B, NCOEF, boundary_factor, groups, outcome_arrays


class CriterionDomainWarning(UserWarning):
    """An input lies outside the domain the criterion was fitted and validated on."""


@functools.lru_cache(maxsize=None)
def coefficients():
    """The shipped fit (data/coefficients.json): coefficient array, domain, provenance, fit statistics."""
    d = json.loads((DATA / "coefficients.json").read_text())
    c = np.array(d["coef"], dtype=np.float64)
    assert c.shape == (NCOEF,)
    return c, d


def material_array(m):
    from agglo.materials import MATERIAL_FIELDS, Material
    m = m or Material()
    return np.array([getattr(m, k) for k in MATERIAL_FIELDS], dtype=np.float64)


def _radius2(r2):
    if isinstance(r2, str):
        if r2.strip().lower() != "wall":
            from agglo import InputError
            raise InputError(f"r2 = {r2!r}: give a radius in m or 'wall'")
        return np.inf
    return r2


def _check(vn, vt, r1, r2, m1, m2):
    from agglo import InputError
    for name, x in (("vn", vn), ("vt", vt)):
        if not np.all(np.isfinite(x)) or np.any(x < 0):
            raise InputError(f"{name} must be finite and >= 0 (normal/tangential impact speeds in m/s)")
    if not np.all(np.isfinite(r1)) or np.any(r1 <= 0):
        raise InputError("r1 must be finite and > 0 (m)")
    if np.any(~(r2 > 0)) or np.any(np.isnan(r2)):
        raise InputError("r2 must be > 0 (m) or inf/'wall'")
    _, d = coefficients()
    dom = d["domain"]
    rr = np.concatenate([np.ravel(r1), np.ravel(r2)[np.isfinite(np.ravel(r2))]])
    out = []
    if rr.size and (rr.min() < dom["radius"][0] * 0.999 or rr.max() > dom["radius"][1] * 1.001):
        out.append(f"radius outside {dom['radius']} m")
    fin = np.isfinite(r2)
    if np.any(fin):
        ratio = np.minimum(r1, np.where(fin, r2, np.inf)) / np.maximum(r1, np.where(fin, r2, 0))
        if np.min(ratio[np.broadcast_to(fin, ratio.shape)]) < dom["ratio"][0] * 0.999:
            out.append(f"size ratio below {dom['ratio'][0]}")
    for k, lo_hi in (("E", dom["E"]), ("gamma", dom["gamma"]), ("e0", dom["e0"]), ("mu", dom["mu"])):
        for m in (m1, m2):
            v = getattr(m, k)
            if not lo_hi[0] * 0.999 <= v <= lo_hi[1] * 1.001:
                out.append(f"{k} = {v:g} outside {lo_hi}")
    from .analytic import pair, scales
    r2s = np.ravel(r2)
    for a, b in {(float(x), float(y)) for x, y in zip(np.ravel(r1)[:64], r2s[:64])}:
        pp = pair(a, b, m1, m2)
        a0R = float(scales(pp.R, pp.m_eff, pp.E_eff, pp.gamma)[1] / pp.R)
        if a0R > dom.get("a0_over_R_max", np.inf):
            out.append(f"JKR contact radius a0/R = {a0R:.3g} above {dom['a0_over_R_max']}")
    if out:
        warnings.warn("criterion used outside its fitted domain: " + "; ".join(sorted(set(out))),
                      CriterionDomainWarning, stacklevel=3)


def outcome(vn, vt, r1, r2=np.inf, material=None, material2=None, check=True):
    """(stick, vn_out, vt_out) arrays for impacts (vn, vt) of pairs (r1, r2); see the module docstring."""
    from agglo import Material
    m1 = material or Material()
    m2 = material2 or m1
    r2 = _radius2(r2) if not isinstance(r2, np.ndarray) else r2
    vn, vt, r1, r2 = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (vn, vt, r1, r2)))
    if check:
        _check(vn, vt, r1, r2, m1, m2)
    shape = vn.shape
    flat = [np.ascontiguousarray(x).ravel() for x in (vn, vt, r1, r2)]
    a, p, e = phi_table("overlap")
    c, _ = coefficients()
    stick = np.zeros(flat[0].size, dtype=np.bool_)
    vno = np.zeros(flat[0].size)
    vto = np.zeros(flat[0].size)
    outcome_arrays(*flat, material_array(m1), material_array(m2), a, p, e, c, stick, vno, vto)
    return stick.reshape(shape), vno.reshape(shape), vto.reshape(shape)


def sticks(vn, vt, r1, r2=np.inf, material=None, material2=None):
    """True where the impact sticks."""
    return outcome(vn, vt, r1, r2, material, material2)[0]


def pair_groups(r1, r2=np.inf, material=None, material2=None):
    """dict(v_cn0, v_tmax, e_dry, mu) of one pair."""
    from agglo import Material
    m1 = material or Material()
    a, p, e = phi_table("overlap")
    c, _ = coefficients()
    v0, vt, ed, mu = groups(float(r1), float(_radius2(r2)), material_array(m1), material_array(material2 or m1),
                            a, p, e, c)
    return dict(v_cn0=v0, v_tmax=vt, e_dry=ed, mu=mu)


def vcn(theta_deg, r1, r2=np.inf, material=None, material2=None, coef=None):
    """Critical normal velocity V_CN at impact angle theta (deg): the ray vt = vn tan(theta) meets s = 1."""
    g = pair_groups(r1, r2, material, material2)
    c = coefficients()[0] if coef is None else coef
    t = np.tan(np.radians(np.asarray(theta_deg, dtype=float)))
    X = t * g["v_cn0"] / g["v_tmax"] if np.isfinite(g["v_tmax"]) else np.zeros_like(t)
    return g["v_cn0"] * boundary_factor(X, c[C_B])


def head_on_vcn0_of(r1, r2, material=None, material2=None):
    """The exact head-on V_CN0 = Phi(alpha) V_s (no fitted coefficient involved)."""
    from .analytic import head_on_vcn0, pair
    from agglo.contact.damping import effective_alpha
    pp = pair(r1, np.inf if _radius2(r2) == np.inf else r2, material, material2)
    return float(head_on_vcn0(pp.R, pp.m_eff, pp.E_eff, pp.gamma, effective_alpha(pp.e0)))


def wall_groups(material=None, wall_material=None):
    """The size-independent groups of a particle/wall material pair that the OpenFOAM plugin needs
    (coupling/openfoam_plugin/AggloCriterion.H): dict(Estar, gamma, Phi, eDry, mu). With them,
    V_CN0(d) = Phi sqrt(F_C delta_C / m) for any diameter; the same functions as :func:`groups`."""
    from agglo.contact.damping import alpha_of_e
    from agglo.materials import effective_pair
    m1 = material_array(material)
    m2 = material_array(wall_material or material)
    _, _, E, _, gam, e0, mu, _ = effective_pair(1.0, *m1, np.inf, *m2)
    a, p, e = phi_table("overlap")
    alpha = alpha_of_e(e0)
    return dict(Estar=float(E), gamma=float(gam), Phi=float(np.interp(alpha, a, p)),
                eDry=float(np.interp(alpha, a, e)), mu=float(mu))
