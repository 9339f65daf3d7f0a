"""The generalized sticking criterion: public API over the numba kernel (criteria.kernel).

    criteria.sticks(vn, vt, r1, r2, material=None, material2=None)    -> bool array
    criteria.outcome(vn, vt, r1, r2, ...)                            -> (stick, vn_out, vt_out)
    criteria.vcn(theta_deg, r1, r2, ...)                             -> V_CN(theta)

vn, vt: normal (> 0 approaching; vn <= 0 is no contact, returned untouched) and tangential (>= 0) relative
impact speeds in m/s; r1 the radius of body 1; r2 the radius of a second sphere, ``"wall"`` or inf for a flat
wall, or a fibre: ``Fibre(radius)`` or the text ``"fibre:5e-6"`` (:func:`parse_r2`; a fixed cylinder, impacts
in the plane normal to its axis). ``material2`` is the second sphere's, wall's or fibre's material (default:
body 1's); both default to the reference material (agglo.Material()). Arrays broadcast; every impact may have
its own radii. Bad input raises agglo.errors.InputError (one line); inputs outside the fitted domain
(:func:`domain`) give one CriterionDomainWarning per kind of excursion and process, naming the variable and
the range.
"""
from __future__ import annotations

import functools
import json
import math
import warnings
from dataclasses import dataclass

import numpy as np

from agglo.errors import InputError, allowed_range, real_array
from agglo.jit import compiled

from .analytic import DATA, phi_table
from .kernel import (BAD_R1, BAD_R2, BAD_VN, BAD_VT, COEF_NAMES, FIBRE, G_ALPHA, G_EDRY, G_ESTAR, G_GAMMA, G_MU,
                     G_RHO1, G_RHO2, GROUP_NAMES, KIND_NAMES, R_MAX, R_MIN, SPHERE, V_MAX, WALL, check_one, geometry,
                     material_groups, new_ranges, outcome_arrays, speeds, vcn_of)

_SPEEDS = f"[{-V_MAX:g}, {V_MAX:g}] m/s"
_RADII = allowed_range(R_MIN, R_MAX, False, False, "m")

# calls of up to this many impacts run criteria.kernel.outcome_arrays as plain Python (about 10 us an impact):
# loading numba and the compiled loop costs about 0.6 s, so a single decision takes milliseconds, not a second
PLAIN_IMPACTS = 64


class CriterionDomainWarning(UserWarning):
    """An input lies outside the domain the criterion was fitted and validated on."""


@dataclass(frozen=True)
class Fibre:
    """A fibre (fixed cylinder) of radius ``radius`` (m; a number or an array, one per impact) as body 2."""
    radius: object


def parse_fibre_radii(items):
    """{patch: RC} from command-line items ``PATCH=RC`` (RC a fibre radius in m; the value is range-checked
    where it is used); a malformed item raises a one-line InputError."""
    out = {}
    for item in items or []:
        patch, sep, rc = str(item).partition("=")
        if not (sep and patch):
            raise InputError(f"--fibre-radius {item!r}: give PATCH=RC (RC the fibre radius in m)")
        try:
            out[patch] = float(rc)
        except ValueError:
            raise InputError(f"--fibre-radius {item!r}: RC must be a number, the fibre radius in {_RADII}") from None
    return out


def check_fibre_radius(label, rc):
    """``rc`` as a float if it is a fibre radius in [R_MIN, R_MAX] (the radii of spheres); else a one-line
    InputError that starts with ``label`` and names the range (the one check of a fibre radius: r2 = fibre:RC, the
    plugin's and the tracker's --fibre-radius)."""
    if not (isinstance(rc, (int, float)) and not isinstance(rc, bool) and R_MIN <= rc <= R_MAX):
        raise InputError(f"{label}: the fibre radius is outside the allowed range {_RADII}")
    return float(rc)


def parse_r2(text):
    """The command-line form of r2: a radius in m, ``wall`` (flat wall) or ``fibre:RC`` (a fibre of radius RC
    in m). Returns a float (inf for a wall) or a :class:`Fibre`; bad text raises a one-line InputError."""
    t = str(text).strip().lower()
    if t == "wall":
        return math.inf
    kind, sep, val = t.partition(":")
    if sep and kind in ("fibre", "fiber"):
        try:
            rc = float(val)
        except ValueError:
            raise InputError(f"r2 = {text!r}: the fibre radius RC of 'fibre:RC' must be a number in m") from None
        return Fibre(check_fibre_radius(f"r2 = {text!r}", rc))
    try:
        r = float(t)
    except ValueError:
        raise InputError(f"r2 = {text!r}: give a radius in m, 'wall' or 'fibre:RC' (RC the fibre radius in m)") \
            from None
    from agglo.errors import check_range
    from agglo.materials import RANGES
    try:                                 # the sphere radii the model represents, as agglo.materials.check_radius
        return check_range("r2", r, *RANGES["radius"][:5])
    except InputError as e:
        raise InputError(f"{e}; or give 'wall' or 'fibre:RC'") from None


def body2(r2):
    """(kind, radii) of an r2 argument: KIND sphere/wall/fibre and the radius array (inf for a wall)."""
    if isinstance(r2, str):
        r2 = parse_r2(r2)
    if isinstance(r2, Fibre):
        return FIBRE, real_array(r2.radius, f"Fibre({r2.radius!r}): give the fibre radius in m (a number or an "
                                            "array, one per impact)")
    a = real_array(r2, f"r2 = {r2!r}: give radii in m, 'wall', a criteria.Fibre or 'fibre:RC'")
    if a.size and np.all(a == np.inf):
        return WALL, a
    if np.any(a == np.inf):
        raise InputError("r2 mixes walls (inf) and spheres in one call: make one call per kind")
    return SPHERE, a


@functools.lru_cache(maxsize=None)
def coefficient_document():
    """The shipped fit (data/coefficients.json): coefficients by name, domain, provenance, statistics."""
    return json.loads((DATA / "coefficients.json").read_text())


def coefficients():
    """(coefficient array in kernel order COEF_NAMES, document)."""
    d = coefficient_document()
    return np.array([d["coef"][k] for k in COEF_NAMES], dtype=np.float64), d


def coefficient_array(coef):
    """``coef`` (None: the shipped fit) as the kernel's coefficient array: len(COEF_NAMES) finite numbers in
    the order of COEF_NAMES; else InputError."""
    if coef is None:
        return coefficients()[0]
    c = real_array(coef, f"coef = {coef!r}: give {len(COEF_NAMES)} numbers in the order of criteria.formula.COEF_NAMES")
    if c.shape != (len(COEF_NAMES),) or not np.isfinite(c).all():
        raise InputError(f"coef: {c.size} values, need {len(COEF_NAMES)} finite numbers in the order of "
                         "criteria.formula.COEF_NAMES")
    return c


def material_array(m, name="material"):
    """The 7-array (agglo.materials.MATERIAL_FIELDS) of an agglo.Material (None: the reference material);
    ``name``: the argument, for the refusal."""
    from agglo.materials import MATERIAL_FIELDS, Material, check_material
    m = check_material(name, Material() if m is None else m)
    return np.array([getattr(m, k) for k in MATERIAL_FIELDS], dtype=np.float64)


def groups_of(material=None, material2=None, kind2=SPHERE, coef=None):
    """criteria.kernel.material_groups of two materials (with the shipped coefficients unless ``coef``);
    refuses an e0 whose alpha is outside the Phi table."""
    m1 = material_array(material)
    m2 = material_array(material2, "material2") if material2 is not None else m1
    a, p, e = phi_table("overlap")
    c = coefficient_array(coef)
    g = material_groups(m1, m2, kind2, a, p, e, c)
    if not a[0] <= g[G_ALPHA] <= a[-1]:
        raise InputError(f"effective e0 gives alpha = {g[G_ALPHA]:.4g}, outside the Phi table "
                         f"[{a[0]}, {a[-1]}] (criteria/data/phi_table.json)")
    return g


def domain():
    """The fitted domain (dict of (lo, hi) by variable; see criteria.sweep.DOMAIN)."""
    return coefficient_document()["domain"]


_WARNED = set()


def _warn(key, text):
    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(f"criterion used outside its fitted domain: {text}", CriterionDomainWarning, stacklevel=4)


def _domain_warnings(kind2, rmin, rmax, qmin, Rmin, m1, m2, g):
    dom = domain()
    lo, hi = dom["radius"]
    if rmin < lo * 0.999 or rmax > hi * 1.001:
        _warn("radius", f"radius {rmin:.3g}-{rmax:.3g} m outside [{lo:g}, {hi:g}] m")
    if kind2 != WALL and qmin < dom["ratio"][0] * 0.999:
        _warn("ratio", f"size ratio {qmin:.3g} below the fitted {dom['ratio'][0]:g}")
    from agglo import Material
    for k in ("E", "gamma", "e0", "mu", "xi_crit"):
        for who, m in (("material", m1), ("material2", m2)):
            v = getattr(m or Material(), k)
            a, b = dom[k]
            if not (a * 0.999 <= v <= b * 1.001):
                _warn(f"{who}.{k}", f"{who}.{k} = {v:g} outside [{a:g}, {b:g}]")
    if math.isfinite(Rmin):
        from agglo.contact.params import jkr_scales
        a0R = jkr_scales(Rmin, g[G_ESTAR], g[G_GAMMA])[1] / Rmin
        if a0R > dom["a0_over_R_max"]:
            _warn("a0R", f"JKR contact radius a0/R = {a0R:.3g} above {dom['a0_over_R_max']}")


_BAD = {BAD_VN: "vn = {} is outside the allowed range " + _SPEEDS + " (<= 0 means no contact)",
        BAD_VT: "vt = {} is outside the allowed range " + f"[0, {V_MAX:g}] m/s",
        BAD_R1: "r1 = {} is outside the allowed range " + _RADII,
        BAD_R2: "r2 = {} is outside the allowed range " + _RADII + " for a sphere or fibre"}


def _raise_bad(code, i, flat):
    if code:
        raise InputError(_BAD[code].format(flat[code - 1][i]))


def outcome(vn, vt, r1, r2=np.inf, material=None, material2=None, check=True, speeds_out=True):
    """(stick, vn_out, vt_out) arrays for impacts (vn, vt) of body 1 (r1) on body 2 (r2); see the module
    docstring. ``check=False`` skips the domain warnings (never the input validation)."""
    kind2, r2a = body2(r2)
    arrs = [real_array(x, f"{name} = {x!r:.60} must be a number or an array of (real) numbers")
            for name, x in (("vn", vn), ("vt", vt), ("r1", r1))] + [r2a]
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrs))
    except ValueError:
        raise InputError("vn, vt, r1, r2 have shapes " + ", ".join(str(a.shape) for a in arrs)
                         + " that do not broadcast to one") from None
    # full-shape arrays are used as they are, the others expanded into new arrays: one compiled signature
    # whether an argument is a scalar or an array
    flat = [np.ascontiguousarray(a if a.shape == shape else np.broadcast_to(a, shape)).ravel() for a in arrs]
    c, _ = coefficients()
    g = groups_of(material, material2, kind2, c)
    n = flat[0].size
    acc = new_ranges()
    stick = np.empty(n, dtype=np.bool_)
    vno, vto = np.empty(n if speeds_out else 0), np.empty(n if speeds_out else 0)
    run = outcome_arrays if n <= PLAIN_IMPACTS else compiled(outcome_arrays)
    # plain Python warns where numba does not: for vt near 0 the tangential ratio overflows to inf, which the
    # criterion's min() with k_r takes away
    with np.errstate(over="ignore"):
        _raise_bad(*run(*flat, kind2, g, c, bool(speeds_out), stick, vno, vto, acc), flat)
    if check and n:
        _domain_warnings(kind2, *acc, material, material2, g)
    if not speeds_out:
        return stick.reshape(shape), None, None
    return stick.reshape(shape), vno.reshape(shape), vto.reshape(shape)


def sticks(vn, vt, r1, r2=np.inf, material=None, material2=None, check=True):
    """True where the impact sticks (the decision of :func:`outcome` without the outgoing speeds)."""
    return outcome(vn, vt, r1, r2, material, material2, check, speeds_out=False)[0]


def pair_groups(r1, r2=np.inf, material=None, material2=None, coef=None):
    """dict(v_cn0, v_tmax, e_dry, mu) of one impact geometry (r2 as in :func:`outcome`)."""
    kind2, r2a = body2(r2)
    r1a = real_array(r1, f"r1 = {r1!r} must be a number (m)")
    if r1a.size != 1 or r2a.size != 1:
        raise InputError(f"r1 = {r1!r}, r2 = {r2!r}: one geometry at a time (one radius each; criteria.outcome "
                         "takes arrays)")
    r1 = float(r1a.ravel()[0])
    one = [np.ones(1), np.zeros(1), np.array([r1]), r2a.ravel()]
    _raise_bad(check_one(*(x[0] for x in one), kind2, new_ranges()), 0, one)
    c = coefficient_array(coef)
    g = groups_of(material, material2, kind2, c)
    R, meff, L = geometry(r1, float(r2a), kind2, g[G_RHO1], g[G_RHO2])
    v0, vtm = speeds(R, meff, L, g, c)
    return dict(v_cn0=v0, v_tmax=vtm, e_dry=g[G_EDRY], mu=g[G_MU])


def vcn(theta_deg, r1, r2=np.inf, material=None, material2=None, coef=None):
    """Critical normal velocity V_CN at impact angle theta (deg): the ray vt = vn tan(theta) meets s = 1
    (criteria.kernel.vcn_of); theta in [0, 90] deg, one geometry (r1, r2) a call."""
    c = coefficient_array(coef)
    g = pair_groups(r1, r2, material, material2, c)
    theta = real_array(theta_deg, f"theta_deg = {theta_deg!r}: give impact angles in degrees, numbers in [0, 90]")
    if not ((theta >= 0.0) & (theta <= 90.0)).all():
        bad = float(theta[~((theta >= 0.0) & (theta <= 90.0))].ravel()[0])
        raise InputError(f"theta_deg = {bad!r} deg is outside [0, 90] (0: head-on, 90: grazing)")
    th = np.radians(theta)
    out = np.array([vcn_of(t, g["v_cn0"], g["v_tmax"], c) for t in th.ravel()]).reshape(th.shape)
    return out if out.ndim else float(out)


def head_on_vcn0_of(r1, r2, material=None, material2=None):
    """The exact head-on V_CN0 = Phi(alpha) V_s (no fitted coefficient involved)."""
    return pair_groups(r1, r2, material, material2)["v_cn0"]


def wall_groups(material=None, wall_material=None):
    """The size-independent groups of a particle/wall (or fibre) material pair that the OpenFOAM plugin needs
    (the fields of agglo_groups in criteria/c/agglo_criterion.h): dict(Estar, gamma, Phi, eDry, mu, kStick)."""
    g = groups_of(material, wall_material, WALL)
    return {k: float(g[GROUP_NAMES.index(k)]) for k in ("Estar", "gamma", "Phi", "eDry", "mu", "kStick")}


def c_header():
    """Path of the plain-C criterion header (criteria/c/agglo_criterion.h) shipped with the package."""
    return str(DATA.parent / "c" / "agglo_criterion.h")


__all__ = ["CriterionDomainWarning", "Fibre", "parse_r2", "outcome", "sticks", "vcn", "pair_groups",
           "wall_groups", "coefficients", "domain", "c_header", "KIND_NAMES"]
