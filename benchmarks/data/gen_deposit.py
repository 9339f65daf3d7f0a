#!/usr/bin/env python3
"""Make the loaded state of a real deposit: the fibre of examples/fibre_loading.toml after N injected particles.

Recipe (deterministic: the criterion collision model and the sources are seeded):
  the scene examples/fibre_loading.toml with ``sources[0].count = N`` (default 60000; the scene has
  100000) runs with its own model (``[models] collisions = "criterion"``: the fitted sticking criterion at
  every touch; stuck spheres placed at touch) until every particle is injected and settled; the deposited
  particles of the last frame (``timeseries.h5``: positions, radii, densities; a deposited sphere is at
  rest) are the state, with radii smaller by SHRINK = 1e-10 (round-off overlaps at touch); a sphere that
  overlaps an earlier one (the criterion model leaves a few, up to 78 nm deep: 14 of 5163 here) is left
  out, since a scene refuses overlaps. Written: ``deposit_fibre.npz`` (x, v, radius, density, and the
  fibre: fibre_point, fibre_axis, fibre_radius) and ``deposit_fibre.json`` (the provenance: the scene,
  N, the agglo version and source stamp that made it, counts, and the npz's SHA-256).

    python3 gen_deposit.py [--count 60000]

``benchmarks/deposit.py`` runs this state with agglo's full DEM and with LAMMPS.
"""
import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SCENE = os.path.join(REPO, "examples", "fibre_loading.toml")
NPZ = os.path.join(HERE, "deposit_fibre.npz")
# the criterion model places a stuck sphere at touch, up to round-off of the coordinates (gaps down to
# -1e-21 m); a scene refuses any overlap, so the radii are made smaller by this fraction (8e-17 m for
# 0.8 um, far below the JKR reach of a bond, about 1e-9 m)
SHRINK = 1e-10
LZ = 40e-6           # the scene's periodic z extent


def overlapping(x, r, Lz):
    """Spheres that overlap an earlier kept one beyond round-off (z periodic, period Lz): their indices and
    the deepest such overlap (m)."""
    drop, deepest = [], 0.0
    keep = np.ones(len(r), bool)
    for j in range(1, len(r)):
        d = x[:j] - x[j]
        d[:, 2] -= Lz * np.round(d[:, 2] / Lz)
        gap = np.where(keep[:j], np.sqrt((d * d).sum(1)) - r[:j] - r[j], np.inf)
        if gap.min() < -1e-15:
            drop.append(j)
            keep[j] = False
            deepest = min(deepest, float(gap.min()))
    return np.array(drop, dtype=np.int64), deepest


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=60000, help="particles injected (the scene has 100000)")
    a = ap.parse_args()
    import agglo
    from agglo.kernels import SOURCE_STAMP
    from agglo.output import read_h5
    text = open(SCENE).read()
    text, n = re.subn(r"(?m)^count = 100000$", f"count = {a.count}", text)
    assert n == 1, "examples/fibre_loading.toml changed: its source count line is not 'count = 100000'"
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "fibre_loading.toml")
        with open(scene, "w") as f:
            f.write(text)
        out = os.path.join(tmp, "run")
        subprocess.run([sys.executable, "-m", "agglo", "run", scene, "--out", out], check=True)
        frames = read_h5(os.path.join(out, "timeseries.h5"))
        last = frames[sorted(frames)[-1]]
        summary = json.load(open(os.path.join(out, "summary.json")))
    dep = np.asarray(last["deposited"], bool)
    x, r, rho = np.asarray(last["x"])[dep], np.asarray(last["r"])[dep], np.asarray(last["rho"])[dep]
    order = np.argsort(np.asarray(last["id"])[dep], kind="stable")          # in injection order
    x, r, rho = x[order], r[order], rho[order]
    drop, deepest = overlapping(x, r, LZ)
    x, r, rho = (np.delete(a, drop, axis=0) for a in (x, r, rho))
    rho = rho * (1.0 + SHRINK) ** 3                                    # the same masses
    r = r * (1.0 - SHRINK)
    np.savez(NPZ, x=x, v=np.zeros_like(x), radius=r, density=rho, fibre_point=np.zeros(3),
             fibre_axis=np.array([0.0, 0.0, 1.0]), fibre_radius=5e-6)
    sha = hashlib.sha256(open(NPZ, "rb").read()).hexdigest()
    prov = dict(scene="examples/fibre_loading.toml", sources_count=a.count, agglo_version=agglo.__version__,
                agglo_source_stamp=SOURCE_STAMP, deposited=int(dep.sum()), kept=len(r),
                dropped_overlapping=len(drop), deepest_overlap_m=deepest, time_s=float(last["_attrs"]["time"]),
                capture_efficiency=summary.get("capture_efficiency"), npz_sha256=sha,
                command=f"python3 benchmarks/data/gen_deposit.py --count {a.count}")
    with open(os.path.join(HERE, "deposit_fibre.json"), "w") as f:
        json.dump(prov, f, indent=2)
    print(json.dumps(prov, indent=2))


if __name__ == "__main__":
    main()
