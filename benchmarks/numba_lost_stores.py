"""Which forms of a 1-D store inside a prange land, with the installed numba (a diagnostic for the rule that
tests/test_kernels.py::test_parallel_kernels_bind_alone_each_1d_array_they_store checks in the kernels' sources):

    python benchmarks/numba_lost_stores.py

Each kernel takes a namedtuple of arrays, binds its fields to locals in a different way and writes n[i] = 3
(1-D) or x[i, 0] = 3 (2-D) in a prange; the line says whether the stores landed. With numba 0.68.1 the 1-D
stores were lost when n came from a tuple assignment of four or more fields, and landed otherwise.
"""
from collections import namedtuple

import numba
import numpy as np
from numba import njit, prange

Box = namedtuple("Box", "a b c d n x")


@njit(parallel=True)
def alone(B):
    n = B.n
    for i in prange(n.shape[0]):
        n[i] = 3.0


@njit(parallel=True)
def with_one(B):
    a, n = B.a, B.n
    for i in prange(n.shape[0]):
        n[i] = 3.0 + 0.0 * a[i]


@njit(parallel=True)
def with_two(B):
    a, b, n = B.a, B.b, B.n
    for i in prange(n.shape[0]):
        n[i] = 3.0 + 0.0 * (a[i] + b[i])


@njit(parallel=True)
def with_three(B):
    a, b, c, n = B.a, B.b, B.c, B.n
    for i in prange(n.shape[0]):
        n[i] = 3.0 + 0.0 * (a[i] + b[i] + c[i])


@njit(parallel=True)
def with_four(B):
    a, b, c, d, n = B.a, B.b, B.c, B.d, B.n
    for i in prange(n.shape[0]):
        n[i] = 3.0 + 0.0 * (a[i] + b[i] + c[i] + d[i])


@njit(parallel=True)
def two_d_with_three(B):
    a, b, c, x = B.a, B.b, B.c, B.x
    for i in prange(x.shape[0]):
        x[i, 0] = 3.0 + 0.0 * (a[i] + b[i] + c[i])


def main():
    print(f"numba {numba.__version__}")
    for k in (alone, with_one, with_two, with_three, with_four, two_d_with_three):
        N = 100
        B = Box(*(np.zeros(N) for _ in range(5)), np.zeros((N, 3)))
        k(B)
        out = B.x[:, 0] if k is two_d_with_three else B.n
        print(f"{k.__name__:18s} {'landed' if (out == 3.0).all() else 'LOST'}")


if __name__ == "__main__":
    main()
