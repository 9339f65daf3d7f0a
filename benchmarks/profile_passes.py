"""Where a many-body step's time goes: the pair pass, the particle pass and the list rebuilds, timed apart.

    python benchmarks/profile_passes.py --scene dense20k --steps 2000 --threads 1 [--laws all|normal]
        [--cell-order] [--renumber on|off] [--after S] [--reps K] [--json]

The scene and model are those of benchmarks/coag.py. The steps are driven from Python, one kernel call per
pass (the same calls, in the same order, as the engine's ``advance``; the Python loop adds a few us per
step, printed as ``overhead``), so each pass is timed on its own with ``time.perf_counter``; the list
rebuilds are timed around ``System.rebuild``. ``--laws normal`` switches sliding and twisting off (JKR and
damping only) to show what the tangential laws cost. ``--reps K`` runs the scene tiled K^3 times (as
``coag.py --tile K`` does). Prints us per particle-step of each part, the
number of listed pairs and of bonded pairs at the end.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from coag import build, scene_file, cell_ordered  # noqa: E402
from agglo.state import TRAV_BOUND, TRAV_REBUILD  # noqa: E402


def drive(s, steps):
    """``advance`` of templates/many.py, one pass per call, each timed. Returns the seconds per part."""
    k = s.kernel
    t = dict(pair=0.0, particle=0.0, rebuild=0.0, check=0.0, total=0.0)
    h = 0.5 * s.dt
    half = 0.5 * s.skin
    done = 0
    t_all = time.perf_counter()
    while done < steps:
        s.trav[TRAV_REBUILD] = 0.0
        vmax2 = k.kick_drift(s.particles, s.field, s.dt, s.dbuf, s.busy)
        first = True
        while done < steps:
            t0 = time.perf_counter()
            s.trav[TRAV_BOUND] += math.sqrt(vmax2) * s.dt
            if s.trav[TRAV_BOUND] > half:
                s.trav[TRAV_BOUND] = math.sqrt(k.max_displacement2(s.particles, s.field, s.dbuf))
            last = done == steps - 1 or s.trav[TRAV_BOUND] > half
            pw = 1 if first else 2
            first = False
            t1 = time.perf_counter()
            tp = k.pair_pass(s.particles, s.pair_list, s.field, h, s.dt, pw)
            k.add_pair_pass(tp, s.work, s.totals, s.dt)
            t2 = time.perf_counter()
            wp, vmax2 = k.particle_pass(s.particles, s.pair_list, s.wall_contacts, s.dbuf, s.busy, s.field, s.step,
                                        s.dt, not last, pw)
            t3 = time.perf_counter()
            s.work[:] += wp * 0.25 * s.dt
            t["check"] += t1 - t0
            t["pair"] += t2 - t1
            t["particle"] += t3 - t2
            done += 1
            s.step += 1
            if last:
                s.work[:-1] += k.pair_power(s.particles, s.pair_list, -h) * 0.25 * s.dt
                if s.trav[TRAV_BOUND] > half:
                    t4 = time.perf_counter()
                    s.rebuild()
                    t["rebuild"] += time.perf_counter() - t4
                break
    s.time = s.step * s.dt
    t["total"] = time.perf_counter() - t_all
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="dense20k")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--laws", choices=("all", "normal"), default="all")
    ap.add_argument("--cell-order", action="store_true")
    ap.add_argument("--after", type=int, default=0, help="run this many steps first, untimed (a later state)")
    ap.add_argument("--renumber", choices=("on", "off"), default="on", help="renumber in cell order at list builds")
    ap.add_argument("--bonded-first", choices=("on", "off"), default="on",
                    help="list the bonded pairs first at each build (System.bonded_first)")
    ap.add_argument("--reps", type=int, default=1, help="tile the scene reps^3 times (coag.py --tile)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    for name, v, least in (("--steps", a.steps, 1), ("--threads", a.threads, 1), ("--after", a.after, 0),
                           ("--reps", a.reps, 1)):
        if v < least:
            print(f"profile_passes: {name} {v}: must be at least {least}", file=sys.stderr)
            sys.exit(2)
    import numba
    import agglo.engine
    agglo.engine.SERIAL_BELOW = 0
    numba.set_num_threads(a.threads)
    d = dict(np.load(scene_file(a.scene)))
    if a.cell_order:
        d = cell_ordered(d)
    sel = dict(sliding="none", twisting="none") if a.laws == "normal" else {}
    build(d, sel=sel).run(5)                     # compile / load the kernels
    s = build(d, a.reps, sel=sel, renumber=a.renumber == "on")
    s.bonded_first = a.bonded_first == "on"
    s.run(1 + a.after)
    t = drive(s, a.steps)
    N = len(s.r)
    per = {k: v / a.steps / N * 1e6 for k, v in t.items()}
    per["overhead"] = per["total"] - per["pair"] - per["particle"] - per["rebuild"]
    res = dict(scene=a.scene, steps=a.steps, after=a.after, threads=a.threads, laws=a.laws,
               cell_order=a.cell_order, renumber=a.renumber,
               us_per_particle_step=per, seconds=t, listed_pairs=len(s.pairs), contacts_end=s.contacts(),
               rebuilds=s.rebuilds)
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{a.scene}: {N} particles, {a.steps} steps after {a.after}, {a.threads} thread(s), laws {a.laws}, "
          f"cell order {a.cell_order}, renumber {a.renumber}: {len(s.pairs)} listed pairs, {s.contacts()} contacts, "
          f"{s.rebuilds} builds")
    for k in ("pair", "particle", "rebuild", "overhead", "total"):
        print(f"  {k:9s} {per[k]:.4f} us/particle-step  ({t.get(k, per[k] * a.steps * N / 1e6):.2f} s)")


if __name__ == "__main__":
    main()
