"""The ``p`` array of one contact, as plain scalar arithmetic: the pair engine calls it from Python
(:func:`agglo.contact.contact_params`) and the many-body engine compiles this same function with numba to
fill a contact's parameters when it forms (radii differ from pair to pair). One implementation."""
import math

from ..jit import hot

from .layout import (P_A0, P_ABREAK, P_ALPHA, P_ATOUCH, P_C, P_DBREAK, P_DC, P_EEFF, P_FC, P_GAMMA, P_GEFF,
                     P_K2, P_MEFF, P_MU, P_R, P_U0, P_UBREAK, P_XICRIT)


def jkr_scales(R, E, gamma):
    """JKR scales (the seed's Eq. 2): F_C = 3 pi gamma R, a0 = (9 pi gamma R^2/E*)^(1/3),
    delta_C = a0^2/(2 6^(1/3) R). Plain arithmetic: works on floats, numpy arrays and under numba."""
    FC = 3.0 * math.pi * gamma * R
    a0 = (9.0 * math.pi * gamma * R * R / E) ** (1.0 / 3.0)
    return FC, a0, a0 * a0 / (2.0 * 6.0 ** (1.0 / 3.0) * R)


jkr_scales_nb = hot(jkr_scales)      # the same function, for numba code (and fill_params)


def fill_params(p, R, meff, E, G, gamma, mu, xi, alpha, break_at_overlap):
    c = 2.0 * math.sqrt(math.pi * gamma / E)
    K2 = 4.0 * math.sqrt(math.pi * gamma * E)
    FC, a0, dC = jkr_scales_nb(R, E, gamma)
    a_touch = a0 * (2.0 / 3.0) ** (2.0 / 3.0)
    a_break = a0 * (6.0 ** (-2.0 / 3.0) if break_at_overlap else 0.5 ** (2.0 / 3.0))
    sq = math.sqrt(math.pi * gamma * E)

    def U(a):
        return 8.0 * E * a ** 5 / (15.0 * R * R) - 8.0 / 3.0 * sq * a ** 3.5 / R + 2.0 * math.pi * gamma * a * a
    p[P_R], p[P_EEFF], p[P_GEFF], p[P_MEFF], p[P_GAMMA] = R, E, G, meff, gamma
    p[P_FC], p[P_A0], p[P_DC], p[P_C], p[P_K2] = FC, a0, dC, c, K2
    p[P_ABREAK], p[P_DBREAK], p[P_ATOUCH] = a_break, a_break * a_break / R - c * math.sqrt(a_break), a_touch
    p[P_U0] = U(a_touch)
    p[P_UBREAK] = U(a_break) - p[P_U0]
    p[P_ALPHA], p[P_MU], p[P_XICRIT] = alpha, mu, xi
