"""Why the per-contact helpers are registered with ``agglo.jit.hot`` (``register_jitable(_nrt=False)``):
the cost of calling a compiled helper that takes arrays, with and without numba's reference counting, in a
parallel and a serial loop (a periodic wrap of 20000 x 3 coordinates, the helper taking the box arrays).

    python benchmarks/call_overhead.py

Prints ns per call for: a plain njit helper (reference counting on), njit(_nrt=False), inline="always",
and a plain function registered as agglo.jit.hot does it.
"""
import time

import numba
import numpy as np
from numba import njit, prange
from numba.extending import register_jitable


def make(registered=False, **options):
    def wrap(xk, k, lo, L, periodic):
        if periodic[k]:
            if xk >= lo[k] + L[k]:
                xk -= L[k]
            elif xk < lo[k]:
                xk += L[k]
        return xk
    if registered:
        register_jitable(**options)(wrap)
    else:
        wrap = njit(**options)(wrap)

    @njit(parallel=True)
    def par(x, v, dt, lo, L, periodic):
        for i in prange(x.shape[0]):
            for k in range(3):
                x[i, k] = wrap(x[i, k] + v[i, k] * dt, k, lo, L, periodic)

    @njit
    def ser(x, v, dt, lo, L, periodic):
        for i in range(x.shape[0]):
            for k in range(3):
                x[i, k] = wrap(x[i, k] + v[i, k] * dt, k, lo, L, periodic)
    return par, ser


def per_call_ns(f, args, reps=300):
    f(*args)
    t = time.perf_counter()
    for _ in range(reps):
        f(*args)
    return (time.perf_counter() - t) / reps / (3 * args[0].shape[0]) * 1e9


def main():
    numba.set_num_threads(1)
    rng = np.random.default_rng(0)
    n = 20000
    args = (rng.uniform(0, 2e-4, (n, 3)), rng.normal(0, 0.05, (n, 3)), 1e-9, np.zeros(3), np.full(3, 2.3e-4),
            np.ones(3, bool))
    base = None
    for name, opts in (("njit (reference counting)", {}), ("njit(_nrt=False)", {"_nrt": False}),
                       ('inline="always"', {"inline": "always"}),
                       ("hot (registered, _nrt=False)", {"registered": True, "_nrt": False})):
        par, ser = make(**opts)
        p, s = per_call_ns(par, args), per_call_ns(ser, args)
        base = base or (p, s)
        print(f"{name:28s} parallel loop {p:6.2f} ns/call (x{base[0] / p:5.1f})   serial loop {s:6.2f} ns/call "
              f"(x{base[1] / s:5.1f})")


if __name__ == "__main__":
    main()
