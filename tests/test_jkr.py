"""JKR normal law: landmarks, a(delta) against numpy's quartic roots, the potential, the Hertz limit."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from agglo.contact.jkr import contact_radius, delta_of_a, force_of_a, landmarks, potential_raw
from agglo.materials import Material, pair_properties
from conftest import REF, REF_TABLE, jkr_scales


@pytest.fixture(scope="module")
def ref_pair():
    m = Material()
    pp = pair_properties(REF["r"], m, REF["r"], m)
    return pp, landmarks(pp.R, pp.E_eff, pp.gamma)


def test_pair_properties_match_reference(ref_pair):
    pp, lm = ref_pair
    for key, got in (("R", pp.R), ("m_eff", pp.m_eff), ("E_eff", pp.E_eff), ("G_eff", pp.G_eff),
                     ("F_C", lm["F_C"]), ("a0", lm["a0"]), ("delta_C", lm["delta_C"])):
        assert got == pytest.approx(REF_TABLE[key], rel=2e-5), key


def x_numpy(d_over_dC):
    """Largest real a/a0 from the seed's Eq. (1) with numpy.roots on the quartic in y = sqrt(x)."""
    d = d_over_dC / 6 ** (1 / 3)
    roots = np.roots([2.0, 0.0, 0.0, -4.0 / 3.0, -d])
    real = roots[np.abs(roots.imag) < 1e-7].real
    return float(real.max()) ** 2


def test_contact_radius_against_numpy_roots(ref_pair):
    pp, lm = ref_pair
    a0, dC = lm["a0"], lm["delta_C"]
    rng = np.random.default_rng(1)
    for d in np.concatenate([[-0.999, -0.9, -0.4807, 0.0, 1e-9, 1.0, 10.0, 1e3, 1e5],
                             rng.uniform(-0.99, 50, 200)]):
        a = contact_radius(d * dC, pp.R, lm["c"], lm["s_b"], 0.0)
        assert np.isfinite(a)
        assert a / a0 == pytest.approx(x_numpy(d), rel=1e-9, abs=1e-12)
        # round trip to round-off
        assert delta_of_a(a, pp.R, lm["c"]) == pytest.approx(d * dC, rel=1e-12, abs=1e-12 * dC)


def test_contact_radius_warm_start_and_beyond_break(ref_pair):
    pp, lm = ref_pair
    for guess in (0.0, 1e-12, lm["a0"], 1e-5):
        a = contact_radius(0.3 * lm["delta_C"], pp.R, lm["c"], lm["s_b"], guess)
        assert a / lm["a0"] == pytest.approx(x_numpy(0.3), rel=1e-12)
    # beyond the turning point the radius is clamped at the break radius, never NaN
    a = contact_radius(-3.0 * lm["delta_C"], pp.R, lm["c"], lm["s_b"], 0.0)
    assert a / lm["a0"] == pytest.approx(REF_TABLE["x_break"], rel=1e-5)


def root_decimal(delta, R, c):
    """The largest root a of delta = a^2/R - c sqrt(a) by bisection in s = sqrt(a) with 50-digit decimals
    (independent of the Newton solve and of float rounding)."""
    from decimal import Decimal, localcontext
    with localcontext() as ctx:                        # 50 digits here only, not for the rest of the process
        ctx.prec = 50
        D, Rd, cd = Decimal(delta), Decimal(R), Decimal(c)
        f = lambda s: s ** 4 / Rd - cd * s - D
        lo = (cd * Rd / 4) ** (Decimal(1) / 3)         # s_b: f increases right of it
        hi = lo + 1
        while f(hi) < 0:
            hi *= 2
        for _ in range(200):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
        return float(((lo + hi) / 2) ** 2)


@pytest.mark.parametrize("rel_guess", [0.0, -1e-2, -1e-6, -1e-9, 1e-12, 1e-6, 1e-2, 0.5])
def test_contact_radius_to_round_off_from_any_warm_start(ref_pair, rel_guess):
    """The root to round-off (against 50-digit bisection), for a start from the stored a of a previous step
    (just below or above the new root) and a cold one (0), across the bonded branch up to near the turning
    point. A looser stop fails it (tried: stopping once Newton's error bound is below 1e-9 s fails
    at -0.9999 and -0.999 delta_C)."""
    pp, lm = ref_pair
    for d in (-0.9999, -0.999, -0.99, -0.9, -0.4807, -0.1, 0.0, 0.3, 1.0, 10.0, 1e3):
        delta = d * lm["delta_C"]
        exact = root_decimal(delta, pp.R, lm["c"])
        guess = exact * (1.0 + rel_guess) if rel_guess else 0.0
        a = contact_radius(delta, pp.R, lm["c"], lm["s_b"], guess)
        # round-off of the quartic's terms moves its root by (their size)/(s f'): near the turning point,
        # where f' -> 0, the root itself is that ill-conditioned, whatever the solve
        sq, cR = math.sqrt(exact), lm["c"] * pp.R
        cond = (sq ** 4 + cR * sq + pp.R * abs(delta)) / (sq * (4.0 * sq ** 3 - cR))
        assert abs(a / exact - 1.0) <= 8 * 2.2e-16 * max(cond, 1.0), (d, rel_guess, a / exact - 1.0, cond)


def test_landmarks(ref_pair):
    pp, lm = ref_pair
    FC, a0, dC = jkr_scales(pp.R, pp.E_eff, pp.gamma)
    assert lm["a_touch"] / a0 == pytest.approx(REF_TABLE["x_touch"], rel=1e-6)
    assert lm["a_break"] / a0 == pytest.approx(REF_TABLE["x_break"], rel=1e-5)
    assert force_of_a(lm["a_touch"], pp.R, pp.E_eff, lm["K2"]) == pytest.approx(-8 / 9 * FC, rel=1e-12)
    assert force_of_a(lm["a_break"], pp.R, pp.E_eff, lm["K2"]) == pytest.approx(-5 / 9 * FC, rel=1e-12)
    lp = landmarks(pp.R, pp.E_eff, pp.gamma, "pulloff_force")
    assert lp["delta_break"] / dC == pytest.approx(REF_TABLE["d_pulloff"], rel=1e-5)
    assert force_of_a(lp["a_break"], pp.R, pp.E_eff, lm["K2"]) == pytest.approx(-FC, rel=1e-12)


def test_potential_is_the_integral_of_the_force(ref_pair):
    pp, lm = ref_pair
    FC, a0, dC = jkr_scales(pp.R, pp.E_eff, pp.gamma)
    F = lambda d: force_of_a(contact_radius(d, pp.R, lm["c"], lm["s_b"], 0.0), pp.R, pp.E_eff, lm["K2"])
    # energy of a touch-break cycle, by quadrature of the force law
    W = -quad(F, -dC, 0.0, limit=200)[0]
    assert W / (FC * dC) == pytest.approx(REF_TABLE["W_cycle"], rel=1e-4)
    assert lm["U_break"] == pytest.approx(W, rel=1e-7)
    for d in (0.5 * dC, 3 * dC, 40 * dC):
        U = potential_raw(contact_radius(d, pp.R, lm["c"], lm["s_b"], 0.0), pp.R, pp.E_eff, pp.gamma) - lm["U0"]
        assert U == pytest.approx(quad(F, 0.0, d, limit=200)[0], rel=1e-7)


def test_hertz_limit():
    m = Material(gamma=0.0)
    pp = pair_properties(1e-6, m, 1e-6, m)
    lm = landmarks(pp.R, pp.E_eff, 0.0)
    assert lm["delta_break"] == 0.0 and lm["U_break"] == 0.0
    for d in (1e-12, 1e-9, 1e-7):
        a = contact_radius(d, pp.R, lm["c"], lm["s_b"], 0.0)
        assert a == pytest.approx(math.sqrt(pp.R * d), rel=1e-14)
        assert force_of_a(a, pp.R, pp.E_eff, lm["K2"]) == pytest.approx(
            4 / 3 * pp.E_eff * math.sqrt(pp.R) * d ** 1.5, rel=1e-12)
    assert contact_radius(-1e-9, pp.R, lm["c"], lm["s_b"], 0.0) == 0.0
