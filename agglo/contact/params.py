"""The ``p`` array of one contact, as plain scalar arithmetic: the pair engine calls it from Python
(:func:`agglo.contact.contact_params`) and the many-body engine compiles this same function with numba to
fill a contact's parameters when it forms (radii differ from pair to pair). One implementation."""
import math

from ..jit import hot
from .jkr import jkr_scales, potential_raw, turning_root
from . import layout as L


__all__ = ["fill_params", "jkr_scales"]


@hot
def fill_params(p, R, meff, E, G, gamma, mu, xi, alpha, break_at_overlap):
    c = 2.0 * math.sqrt(math.pi * gamma / E)
    K2 = 4.0 * math.sqrt(math.pi * gamma * E)
    FC, a0, dC = jkr_scales(R, E, gamma)
    a_touch = a0 * (2.0 / 3.0) ** (2.0 / 3.0)
    a_break = a0 * (6.0 ** (-2.0 / 3.0) if break_at_overlap else 0.5 ** (2.0 / 3.0))
    p[L.P_R], p[L.P_EEFF], p[L.P_GEFF], p[L.P_MEFF], p[L.P_GAMMA] = R, E, G, meff, gamma
    p[L.P_FC], p[L.P_A0], p[L.P_DC], p[L.P_C], p[L.P_K2] = FC, a0, dC, c, K2
    p[L.P_ABREAK], p[L.P_DBREAK], p[L.P_ATOUCH] = a_break, a_break * a_break / R - c * math.sqrt(a_break), a_touch
    p[L.P_U0] = potential_raw(a_touch, R, E, gamma)
    p[L.P_SB] = turning_root(R, c)
    p[L.P_UBREAK] = potential_raw(a_break, R, E, gamma) - p[L.P_U0]
    p[L.P_ALPHA], p[L.P_MU], p[L.P_XICRIT] = alpha, mu, xi
