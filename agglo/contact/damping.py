"""Viscoelastic normal damping (the seed's Eq. 3, after Tsuji et al. 1992 and Marshall 2009).

``F_nd = eta_N d(delta)/dt``, ``eta_N = alpha(e0) sqrt(m k_N)``, ``k_N = (4/3) E* a`` with::

    alpha(e) = 1.2728 - 4.2783 e + 11.087 e^2 - 22.348 e^3 + 27.467 e^4 - 18.022 e^5 + 4.8218 e^6

Mass convention (``damping_mass``):
- ``"effective"`` (default, the seed used literally): m = m*. For two equal spheres a nominal e0 = 0.6
  then gives a realized dry (gamma = 0) restitution of 0.70, because the alpha fit was made with the
  particle mass.
- ``"particle"``: m = 2 m* (the particle mass for equal spheres, eta larger by sqrt(2)). The realized
  restitution depends only on eta/sqrt(m* k), so this is the convention under which the fit realizes
  e0 (0.6006 for e0 = 0.6) for every pair, walls included.
Either way :func:`dry_restitution` reports the realized value. e0 = 1 means no damping (alpha = 0).
"""
import functools
import math

from ..jit import hot

from . import layout as L

L.declare('damping', params=('EEFF', 'MEFF', 'ALPHA'),
          history=(),
          output=('FND', 'ETA'))

DAMPING_MASS = ("effective", "particle")


@hot
def alpha_of_e(e0):
    """alpha(e0) of the seed's sixth-order fit; exactly 0 for e0 = 1 (the fit gives 3e-4 there)."""
    if e0 >= 1.0:
        return 0.0
    e = e0
    return max(0.0, 1.2728 - 4.2783 * e + 11.087 * e ** 2 - 22.348 * e ** 3 + 27.467 * e ** 4
               - 18.022 * e ** 5 + 4.8218 * e ** 6)


def mass_factor(damping_mass="effective"):
    """The factor of the mass convention on alpha: sqrt(2) for "particle" (m = 2 m*), 1 for "effective"."""
    if damping_mass not in DAMPING_MASS:
        raise ValueError(damping_mass)
    return math.sqrt(2.0) if damping_mass == "particle" else 1.0


def effective_alpha(e0, damping_mass="effective"):
    """alpha in eta_N = alpha sqrt(m* k_N), with the mass convention folded in (:func:`mass_factor`)."""
    return alpha_of_e(e0) * mass_factor(damping_mass)


@functools.lru_cache(maxsize=256)
def dry_restitution(alpha_eff):
    """Realized restitution of the damped Hertz law (gamma = 0), which depends on alpha_eff alone.

    Scaled form (delta = L y, t = T tau): ``y'' = -y^1.5 - alpha y^0.25 y'``, y(0) = 0, y'(0) = 1;
    e = -y'(exit). Integrated with scipy's DOP853 to rtol 1e-11, once per alpha and machine: the value is
    kept in ``dry_restitution.json`` of the kernel cache folder, so a later process (one ``agglo
    collide``) does not import scipy.integrate for it (about a quarter of its start-up).
    """
    if alpha_eff == 0.0:
        return 1.0
    from ..io import write_json
    from ..kernels import cache_dir
    path, key = cache_dir() / "dry_restitution.json", repr(float(alpha_eff))
    stored = _read_store(path)
    e = stored.get(key)
    if isinstance(e, float) and 0.0 < e <= 1.0:
        return e
    e = _integrate_dry(alpha_eff)
    try:
        write_json(path, {**stored, key: e})
    except OSError:                     # a read-only cache only costs the integration next time
        pass
    return e


def _read_store(path):
    import json
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return d if isinstance(d, dict) else {}


def _integrate_dry(alpha_eff):
    from scipy.integrate import solve_ivp

    def rhs(t, s):
        y = max(s[0], 0.0)
        return [s[1], -y ** 1.5 - alpha_eff * y ** 0.25 * s[1]]

    def exit_(t, s):
        return s[0]
    exit_.terminal, exit_.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 100.0), [0.0, 1.0], method="DOP853", rtol=1e-11, atol=1e-14,
                    events=exit_, first_step=1e-6)
    return float(-sol.y_events[0][0][1])


@hot
def damping_viscous(p, a, vn, g):
    eta = p[L.P_ALPHA] * math.sqrt(p[L.P_MEFF] * 4.0 / 3.0 * p[L.P_EEFF] * a)
    g[L.G_ETA] = eta
    g[L.G_FND] = eta * vn


@hot
def damping_none(p, a, vn, g):
    pass
