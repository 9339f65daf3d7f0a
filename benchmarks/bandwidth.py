"""Memory bandwidth of this machine, one process and two at once: is it what limits two threads?

    python benchmarks/bandwidth.py [--mb 256] [--repeat 10]
    python benchmarks/bandwidth.py --sizes 1,2,4,8,16,32,64,256

Each process copies a float64 array of --mb megabytes into another, --repeat times (after one untimed
copy), and prints bytes read plus written per second. Run alone, then two processes started together;
if two processes each keep the rate of one, a kernel bound by DRAM bandwidth could still run twice as fast
on two cores.

``--sizes``: one process only, the copy rate for each size (MB copied; twice that is read and written), the
smallest first: where the rate falls from cache speed to DRAM speed is how much last-level cache this
process gets on the host (a VM's share of an L3 that other tenants use can be far below the L3 ``lscpu``
names).
"""
import argparse
import subprocess
import sys
import time

import numpy as np


def rate(mb, repeat):
    a = np.ones(int(mb * 2 ** 20) // 8)
    b = np.empty_like(a)
    np.copyto(b, a)
    t = time.perf_counter()
    for _ in range(repeat):
        np.copyto(b, a)
    return repeat * 2 * a.nbytes / (time.perf_counter() - t) / 1e9


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--sizes", help="comma-separated sizes in MB: the copy rate of each, one process")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.sizes:
        for mb in sorted(float(t) for t in a.sizes.split(",")):
            reps = max(a.repeat, int(2000 / mb))       # at least about 4 GB moved, so small sizes time well
            print(f"copy of {mb:g} MB (working set {2 * mb:g} MB): {rate(mb, reps):.1f} GB/s")
        return
    if a.child:
        print(f"{rate(a.mb, a.repeat):.2f}")
        return
    one = rate(a.mb, a.repeat)
    cmd = [sys.executable, __file__, "--mb", str(a.mb), "--repeat", str(a.repeat), "--child"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    two = [float(p.communicate()[0]) for p in procs]
    print(f"copy of {a.mb} MB: one process {one:.2f} GB/s; two at once {two[0]:.2f} and {two[1]:.2f} GB/s "
          f"(sum {sum(two):.2f}, {sum(two) / one:.2f}x one)")


if __name__ == "__main__":
    main()
