"""A/B of the many-body engine of two checkouts on DENSE20K, 1 and 2 threads: run it once per checkout,
alternating, with that checkout first on the path, and compare the medians.

    PYTHONPATH=ROOT_A python benchmarks/engine_ab.py ROOT_A [STEPS [AFTER]]
    PYTHONPATH=ROOT_B python benchmarks/engine_ab.py ROOT_B [STEPS [AFTER]]     # repeat both, alternating

ROOT is the checkout whose ``agglo`` and ``benchmarks/`` are used (its benchmarks/coag.py builds the scene,
so checkouts with another System API still run). The system is warmed (and its kernels compiled or loaded)
for AFTER steps (default 50; 20000 gives the late, contact-rich state), then runs STEPS (default 600) on 2
threads and STEPS more on 1; prints microseconds per
particle-step of each. Check first that no other process holds a core (niced ones included): two threads
wait for each other twice a step, so a shared core makes the 2-thread figure meaningless.
"""
import sys
import time

import numpy as np

root = sys.argv[1]
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 600
after = int(sys.argv[3]) if len(sys.argv) > 3 else 50
sys.path.insert(0, root + "/benchmarks")
sys.path.insert(0, root + "/benchmarks/data")
import numba  # noqa: E402
from coag import build  # noqa: E402
from gen_scene import scene_file  # noqa: E402

s = build(dict(np.load(scene_file("dense20k"))))
s.run(after)
out = []
for T in (2, 1):
    numba.set_num_threads(T)
    t = time.perf_counter()
    s.run(steps)
    out.append(f"{T} thread(s) {(time.perf_counter() - t) / steps / len(s.r) * 1e6:.4f} us/particle-step")
print(root, f"after {after} steps ({s.contacts()} contacts)", *out)
