"""Criterion speed: evaluations per second through criteria.sticks/outcome on one core when every impact has
its own radii (the tracker's and the plugin's case; target >= 1e7/s), against the implementation before the
material groups were hoisted out of the per-impact path (BASELINE below, kept here only as the yardstick)
and the full DEM (agglo.collide), all in the same invocation.

    python benchmarks/criterion.py [--n 2000000] [--repeat 5] [--json]

Rates are n over the median CPU time of ``--repeat`` calls after a JIT warm-up (one thread).
"""
import argparse
import json
import math
import os
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np

from agglo.contact.damping import alpha_of_e
from agglo.contact.params import jkr_scales
from agglo.jit import njit
from agglo.materials import effective_pair


# ---- BASELINE: the per-impact path as it was (every material-pair quantity recomputed for every impact) ----
@njit(cache=True)
def _baseline_groups(r1, r2, m1, m2, phi_a, phi_v, edry_v, coef):
    R, meff, E, G, gam, e0, mu, xi = effective_pair(r1, m1[0], m1[1], m1[2], m1[3], m1[4], m1[5], m1[6],
                                                    r2, m2[0], m2[1], m2[2], m2[3], m2[4], m2[5], m2[6])
    alpha = alpha_of_e(e0)
    FC, a0, dC = jkr_scales(R, E, gam)
    e_dry = np.interp(alpha, phi_a, edry_v)
    v0 = np.interp(alpha, phi_a, phi_v) * math.sqrt(FC * dC / meff)
    vorb = math.sqrt(FC * (r1 + r2) / meff)
    vt = coef[0] * mu ** coef[1] * e_dry ** coef[2] * (v0 / vorb) ** coef[3] * vorb
    return v0, vt, e_dry, mu


@njit(cache=True)
def _baseline(vn, vt, r1, r2, m1, m2, phi_a, phi_v, edry_v, coef, stick):
    for i in range(vn.shape[0]):
        v0, vtm, e_dry, mu = _baseline_groups(r1[i], r2[i], m1, m2, phi_a, phi_v, edry_v, coef)
        X = vt[i] * v0 / (vn[i] * vtm)
        X2 = X * X
        stick[i] = vn[i] / (v0 * (1.0 + coef[4] * X2 / (1.0 + X2)) / (1.0 + X2) ** 0.5) < 1.0


def _median_rate(f, n, repeat):
    """n / median CPU time of this process over ``repeat`` calls (CPU time, not wall time: on a shared
    machine a descheduled process would otherwise be charged for the others' work)."""
    times = []
    for _ in range(repeat):
        t = time.process_time()
        f()
        times.append(time.process_time() - t)
    return n / statistics.median(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    import agglo
    import criteria
    from criteria.analytic import phi_table
    from criteria.formula import coefficients, material_array
    rng = np.random.default_rng(0)
    n = a.n
    vn = rng.uniform(0.0, 0.5, n)
    vt = rng.uniform(0.0, 2.0, n)
    r1 = np.exp(rng.uniform(np.log(0.5e-6), np.log(20e-6), n))        # every impact its own radii
    r2 = np.exp(rng.uniform(np.log(0.5e-6), np.log(20e-6), n))
    ash, steel = agglo.Material(), agglo.Material(E=2e11, gamma=0.02, e0=0.8, mu=0.2)
    for f in (criteria.sticks, criteria.outcome):                  # JIT warm-up
        f(vn[:10], vt[:10], r1[:10], r2[:10], ash)
    rates = dict(
        sticks_pairs=_median_rate(lambda: criteria.sticks(vn, vt, r1, r2, ash), n, a.repeat),
        outcome_pairs=_median_rate(lambda: criteria.outcome(vn, vt, r1, r2, ash), n, a.repeat),
        sticks_wall=_median_rate(lambda: criteria.sticks(vn, vt, r1, "wall", ash, steel), n, a.repeat),
        sticks_fibre=_median_rate(lambda: criteria.sticks(vn, vt, r1, criteria.Fibre(r2), ash, steel), n,
                                  a.repeat))
    pa, pv, pe = phi_table("overlap")
    c, _ = coefficients()
    m = material_array(ash)
    st = np.empty(n, np.bool_)
    base = lambda: _baseline(vn, vt, r1, r2, m, m, pa, pv, pe, c, st)
    base()
    rates["baseline_pairs"] = _median_rate(base, n, a.repeat)
    agglo.collide(v=0.2, theta=30)
    t = time.perf_counter()
    for k in range(20):
        agglo.collide(v=0.1 + 0.01 * k, theta=30)
    dem = 20 / (time.perf_counter() - t)
    res = dict(n=n, repeat=a.repeat, evals_per_s=rates, ratio_to_baseline=rates["sticks_pairs"] / rates["baseline_pairs"],
               dem_collisions_per_s=dem, target_evals_per_s=1e7)
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{n} impacts, every one with its own r1, r2; median of {a.repeat}; one core")
    for k, v in rates.items():
        print(f"  {k:16s} {v:10.3g} evaluations/s")
    print(f"  criteria.sticks / baseline = {res['ratio_to_baseline']:.2f}x   target >= 1e7/s: "
          f"{'met' if min(rates['sticks_pairs'], rates['outcome_pairs']) >= 1e7 else 'NOT met'}")
    print(f"  full DEM collide {dem:.3g} collisions/s -> criteria.sticks is {rates['sticks_pairs'] / dem:.3g}x faster")


if __name__ == "__main__":
    main()
