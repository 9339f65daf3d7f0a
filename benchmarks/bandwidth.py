"""Memory bandwidth of this machine, one process and two at once: is it what limits two threads?

    python benchmarks/bandwidth.py [--mb 256] [--repeat 10]

Each process copies a float64 array of --mb megabytes into another, --repeat times (after one untimed
copy), and prints bytes read plus written per second. Run alone, then two processes started together;
if two processes each keep the rate of one, a kernel bound by DRAM bandwidth could still run twice as fast
on two cores.
"""
import argparse
import subprocess
import sys
import time

import numpy as np


def rate(mb, repeat):
    a = np.ones(mb * 2 ** 20 // 8)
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
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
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
