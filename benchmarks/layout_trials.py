"""Two trials of benchmarks/PROFILE.md that were measured and not kept, runnable again:

    python benchmarks/layout_trials.py --layout arrays|block [--threads T] [--chunk C] [--steps 6000]

``--layout block`` puts each particle's x, r, v, 1/m, w, 1/I, F, T, fb, xref in one 192-byte row of one
array (the Particles fields become views into it), so the two particles of a pair are read in about three
cache lines instead of about nine; ``arrays`` is the engine's own layout. ``--chunk C`` hands numba's
parallel loops out in chunks of C blocks (``numba.set_parallel_chunksize``; 0, the default, is numba's
static split). DENSE20K after 320 warm-up steps, then STEPS timed; prints us per particle-step and the
contact count (the same in every variant: the arithmetic is the same). Run the variants alternately, on a
quiet machine, and compare medians.
"""
import argparse
import os
import sys
import time

import numba
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import build, scene_file  # noqa: E402

# column offset and width of each Particles field in the block layout
BLOCK = dict(x=(0, 3), r=(3, 1), v=(4, 3), invm=(7, 1), w=(8, 3), invI=(11, 1), F=(12, 3), T=(15, 3),
             fb=(18, 3), xref=(21, 3))
WIDTH = 24


def as_block(P):
    """The Particles container with its float fields as views into one 64-byte aligned (N, 24) array."""
    N = len(P.r)
    raw = np.zeros(N * WIDTH + 8)
    off = (-raw.ctypes.data % 64) // 8
    blk = raw[off:off + N * WIDTH].reshape(N, WIDTH)
    new = {}
    for name, (c, w) in BLOCK.items():
        view = blk[:, c:c + w] if w > 1 else blk[:, c]
        view[...] = getattr(P, name)
        new[name] = view
    return P._replace(**new)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--layout", choices=("arrays", "block"), default="arrays")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--chunk", type=int, default=0)
    ap.add_argument("--steps", type=int, default=6000)
    a = ap.parse_args()
    numba.set_num_threads(a.threads)
    numba.set_parallel_chunksize(a.chunk)
    s = build(dict(np.load(scene_file("dense20k"))))
    if a.layout == "block":
        s.particles = as_block(s.particles)
    s.run(320)                           # compiles (or loads) every kernel the run uses
    t = time.perf_counter()
    s.run(a.steps)
    us = (time.perf_counter() - t) / a.steps / len(s.r) * 1e6
    print(f"layout {a.layout}, {a.threads} thread(s), chunk {a.chunk}: {us:.4f} us/particle-step, "
          f"contacts {int(s.pair_list.bond.sum())}")


if __name__ == "__main__":
    main()
