"""Pair-engine speed: first-call compile time, one collision of the reference pair, one V_CN bisection.

Targets (issue 2): one collision <= 2 ms, V_CN to 0.1 % at one angle <= 50 ms, on one core. The baseline
run in the same process is scipy's solve_ivp integrating the same head-on collision in 1-D (the method
REFERENCE.md used), so the printed ratio does not depend on how fast this machine is today. The
collisions are timed with the numba kernel (``kernel="numba"``): under the default ``auto`` a process's first
collisions run as plain Python (no numba start-up for one collision; about 23 ms each), which this script
timed against the 2 ms target until this release.

    python benchmarks/pair.py [--repeat 20] [--json]
"""
import argparse
import json
import math
import os
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def scipy_head_on(v, pp, lm, alpha):
    """The 1-D head-on baseline: JKR + damping until the break (rtol 1e-8)."""
    from scipy.integrate import solve_ivp
    from agglo.contact.jkr import contact_radius, force_of_a
    state = {"a": lm["a_touch"]}

    def rhs(t, s):
        a = contact_radius(s[0], pp.R, lm["c"], lm["s_b"], state["a"])
        state["a"] = a
        f = force_of_a(a, pp.R, pp.E_eff, lm["K2"]) + alpha * math.sqrt(pp.m_eff * 4 / 3 * pp.E_eff * a) * s[1]
        return [s[1], -f / pp.m_eff]

    def brk(t, s):
        return s[0] - lm["delta_break"]
    brk.terminal, brk.direction = True, -1
    sol = solve_ivp(rhs, (0, 1e-6), [0.0, v], rtol=1e-8, atol=1e-20, events=brk)
    return -sol.y[1][-1] / v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    t0 = time.perf_counter()
    import agglo  # noqa: F401  (timed)
    t_import = time.perf_counter() - t0
    from agglo.critical import critical_velocity
    from agglo.pair import PairSetup, collide
    s = PairSetup.make()
    r = collide(v=0.2, theta=30, setup=s, kernel="numba")
    compile_s = r.compile_time_s
    one = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        r = collide(v=0.2, theta=30, setup=s, kernel="numba")
        one.append(time.perf_counter() - t)
    kernel = statistics.median([collide(v=0.2, theta=30, setup=s, kernel="numba").wall_time_s for _ in range(a.repeat)])
    crit = []
    for _ in range(max(3, a.repeat // 4)):
        c = critical_velocity(theta=45, rtol=1e-3)
        crit.append(c.wall_time_s)
    from agglo.contact.damping import effective_alpha
    rh = collide(v=0.2, theta=0, setup=s, kernel="numba")
    t = time.perf_counter()
    e_scipy = scipy_head_on(0.2, s.pp, s.lm, effective_alpha(s.pp.e0))
    t_scipy = time.perf_counter() - t
    t = time.perf_counter()
    rh = collide(v=0.2, theta=0, setup=s, kernel="numba")
    t_head = time.perf_counter() - t
    res = dict(import_s=t_import, compile_s=compile_s, collision_ms=1e3 * statistics.median(one),
               collision_kernel_ms=1e3 * kernel, steps=r.steps, vcn_bisection_ms=1e3 * statistics.median(crit),
               vcn_evaluations=c.evaluations, head_on_ms=1e3 * t_head, scipy_1d_head_on_ms=1e3 * t_scipy,
               speedup_vs_scipy_1d=t_scipy / t_head, e_n_agglo=rh.e_n, e_n_scipy=e_scipy,
               targets=dict(collision_ms=2.0, vcn_bisection_ms=50.0))
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"import agglo                 {t_import * 1e3:8.1f} ms")
    print(f"first-call JIT compile       {compile_s:8.2f} s   (once per sub-model selection and process)")
    print(f"one collision (REF, 30 deg)  {res['collision_ms']:8.3f} ms  (kernel {res['collision_kernel_ms']:.3f} ms, "
          f"{r.steps} steps)   target <= 2 ms")
    print(f"V_CN bisection, rtol 1e-3    {res['vcn_bisection_ms']:8.1f} ms  ({c.evaluations} collisions)"
          f"   target <= 50 ms")
    print(f"head-on: agglo 3-D {res['head_on_ms']:.3f} ms vs scipy 1-D {res['scipy_1d_head_on_ms']:.1f} ms "
          f"-> {res['speedup_vs_scipy_1d']:.0f}x faster  (e_n {rh.e_n:.5f} vs {e_scipy:.5f})")


if __name__ == "__main__":
    main()
