"""Per-particle fates of the criterion collision model against the full DEM, same seed, same injection.

    python benchmarks/surrogate.py --scene fibre --seeds 1,2 --count 120 --out fates_out

The ensemble comparison itself is ``agglo report surrogate`` (criteria.surrogate); this script is its
diagnosis: for each seed it runs both models on the same scene (the particles of a source are drawn from
a generator seeded by (seed, source, n) in both, so particle n has the same radius and first draw of its
injection point) and classifies each injected particle at the end:

    wall     stuck on the wall itself (DEM: bonded to the wall; criterion: its contact is the wall)
    deposit  stuck on deposited particles only (DEM: bonded into a wall-bonded agglomerate, not to the wall)
    free     still in flight (DEM: alive, not in a deposit; also a free agglomerate)
    escaped  left the domain (or, criterion, blocked at injection)

and prints the fate-against-fate table (rows DEM, columns criterion) and, for the DEM, how many deposit
particles sit in wall-bonded agglomerates against those bonded to free particles first. Writes
fates.csv (seed, n, radius, dem, criterion) and fates.json (the tables) into --out.

    python benchmarks/surrogate.py --isolated 40 --seeds 1 --out iso_out

runs particles 0..K-1 of the fibre scene's seed each on its own: all start at t = 0 at their injection
point with the local gas velocity, each in its own 10 um slice of a longer periodic fibre (the flow has no
component along the fibre and the impact normals are radial, so no two particles can meet). Their fates
compare the single-particle physics of the two models (flight in the flow, impact, rebound, re-impact)
with no free-free encounter and no deposit to land on.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
FATES = ("wall", "deposit", "free", "escaped")


def dem_fates(scene, tmp):
    from agglo.analysis import deposited_mask
    from agglo.contact import layout as L
    from agglo.run import Runner
    t0 = time.perf_counter()
    rn = Runner(scene, tmp, progress=False)
    summ = rn.run()
    s = rn.sysm
    n = s.count
    dep = deposited_mask(s)[:n]
    on_wall = (s.wh[:n, :, L.H_BOND].sum(1) > 0) & s.alive[:n]
    fate = np.where(~s.alive[:n], "escaped", np.where(on_wall, "wall", np.where(dep, "deposit", "free")))
    return fate, s.r[:n].copy(), summ, time.perf_counter() - t0


def criterion_fates(scene, tmp):
    from criteria.collisions import CriterionRun
    from criteria import collisions_kernel as K
    t0 = time.perf_counter()
    run = CriterionRun(scene, tmp, progress=False)
    summ = run.run()
    m = run.model
    n = int(m.n_next[0])
    fate = np.full(n, "free", dtype=object)
    fate[(m.state[:n] == K.ESCAPED) | (m.state[:n] == K.BLOCKED)] = "escaped"
    nc = int(m.ncon[0])
    for i, j in zip(m.ci[:nc], m.cj[:nc]):
        fate[i] = "wall" if j < 0 else "deposit"
    return fate.astype(str), m.r[:n].copy(), summ, time.perf_counter() - t0


def table(a, b):
    return {fa: {fb: int(((a == fa) & (b == fb)).sum()) for fb in FATES} for fa in FATES}


def scene_for(name, seed, count, rate=None):
    """The report's scene; with ``rate`` the source injects at that rate and the run lasts 60 us past the
    last injection (the flight through the domain takes about 50 us at 1 m/s)."""
    from agglo.scene import Scene
    from criteria.surrogate import scene_dict
    d = scene_dict(name, seed, count)
    if rate:
        d["sources"][0]["rate"] = rate
        d["stop"]["time"] = count / rate + 6e-5
    return Scene(d, source=f"<{name} scene>")


def isolated_scene(seed, k):
    """The fibre scene's particles 0..k-1 of ``seed`` (the source's draws), each alone in a 10 um slice."""
    from agglo.fluid import FLOWS
    from agglo.scene import Scene
    from criteria.surrogate import scene_dict
    d = scene_dict("fibre", seed, k)
    src = d.pop("sources")[0]
    lo, hi = np.array(src["region"]["lo"]), np.array(src["region"]["hi"])
    slab = hi[2] - lo[2]
    pos, vel, rad = [], [], []
    flow = Scene(scene_dict("fibre", seed, k), source="<fibre>")
    for j in range(k):
        rng = np.random.default_rng([seed, 0, j])
        r = src["size"]["median"] * float(np.exp(np.log(src["size"]["gsd"]) * rng.standard_normal()))
        x = lo + rng.uniform(size=3) * (hi - lo)
        x[2] += j * slab
        u = np.zeros(3)
        FLOWS["cylinder"](x, np.asarray(flow.flow_params, float), np.zeros((2, 2, 2, 3)), u)
        pos.append(x.tolist()), vel.append(u.tolist()), rad.append(r)
    d["domain"]["hi"][2] = k * slab
    d["particles"] = [dict(positions=pos, velocity=vel, radius=rad, material="ash")]
    d["stop"] = {"time": 1.2e-4, "settled": True}
    return Scene(d, source="<isolated fibre particles>")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="fibre", choices=("fibre", "plate"))
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--count", type=int, default=120)
    ap.add_argument("--out", default="fates_out")
    ap.add_argument("--isolated", type=int, default=0, help="K: particles 0..K-1 of the fibre scene, each alone")
    ap.add_argument("--rate", type=float, help="source rate (1/s; the scene's 4e6 by default): at 1.6e4 one "
                    "particle is in flight at a time (no free-free encounters; deposits are landed on)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    import tempfile
    out, csv = {}, ["seed,n,radius,dem,criterion"]
    for seed in [int(s) for s in a.seeds.split(",")]:
        sc = isolated_scene(seed, a.isolated) if a.isolated else scene_for(a.scene, seed, a.count, a.rate)
        with tempfile.TemporaryDirectory() as t1, tempfile.TemporaryDirectory() as t2:
            fd, rd, sd, wd = dem_fates(sc, t1)
            fc, rc, scs, wc = criterion_fates(sc, t2)
        n = min(len(fd), len(fc))
        assert np.allclose(rd[:n], rc[:n], rtol=1e-12), "particle n differs between the two models"
        tab = table(fd[:n], fc[:n])
        out[seed] = dict(table=tab, dem=dict(capture=sd["capture_efficiency"], wall_s=wd,
                                             counts={f: int((fd == f).sum()) for f in FATES}),
                         criterion=dict(capture=scs["capture_efficiency"], wall_s=wc, events=scs["events"],
                                        counts={f: int((fc == f).sum()) for f in FATES}),
                         mean_radius={f"dem_{f}": float(rd[fd == f].mean()) if (fd == f).any() else None
                                      for f in FATES} | {f"criterion_{f}": float(rc[fc == f].mean())
                                                         if (fc == f).any() else None for f in FATES})
        csv += [f"{seed},{i},{rd[i]:.6e},{fd[i]},{fc[i]}" for i in range(n)]
        print(f"seed {seed}: DEM capture {sd['capture_efficiency']:.3f} ({wd:.1f} s), criterion "
              f"{scs['capture_efficiency']:.3f} ({wc:.2f} s); rows DEM, columns criterion:")
        print("          " + " ".join(f"{f:>8s}" for f in FATES))
        for fa in FATES:
            print(f"{fa:>9s} " + " ".join(f"{tab[fa][fb]:8d}" for fb in FATES))
        print(f"criterion events: {scs['events']}", flush=True)
        with open(os.path.join(a.out, "fates.json"), "w") as f:
            json.dump(out, f, indent=1)
        with open(os.path.join(a.out, "fates.csv"), "w") as f:
            f.write("\n".join(csv) + "\n")


if __name__ == "__main__":
    main()
