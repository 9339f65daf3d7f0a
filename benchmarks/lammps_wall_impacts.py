"""One sphere onto the plate scene's wall (examples/plate_deposition.toml: a 1 um sphere of the default
material onto steel), head-on and oblique, by agglo's pair engine and by LAMMPS (the deck of
``agglo export lammps``): e_n and e_t per speed, to find where the two disagree.

    python benchmarks/lammps_wall_impacts.py [--speeds 0.2,0.3,...] [--theta 0,45] [--no-damping]

Columns: agglo breaking at -delta_C (the scene's default) and at the force minimum (LAMMPS's break point,
used by every LAMMPS column); LAMMPS 2025 with the exported wall (fix wall/gran yplane), with the wall as
fix wall/gran/region (the deck edited), and LAMMPS 2021 with the wall as a free 1 mm steel sphere (its
effective radius 0.1 % from the wall's; the only adhesive wall 2021 runs; rolling and twisting off in that
column and its agglo twin, since a 1 mm sphere's per-type rolling damper is not the wall's). Cells: e_n, e_t
of the centre ("stick": bonded at the end). tests/test_lammps.py uses these functions.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

STEEL = dict(E=2e11, nu=0.29, rho=7800.0, gamma=0.03)
BIG = 1e-3


def lmp_of(gen):
    """The lmp of generation gen: beside this Python (PyPI lammps, 2025) or Debian's /usr/bin/lmp (2021)."""
    from coupling.lammps import lammps_version
    for c in (os.path.join(os.path.dirname(sys.executable), "lmp"), "/usr/bin/lmp"):
        if os.path.isfile(c) and (lammps_version(c) or ("",))[0] == gen:
            return c
    return None


def impact_scene(v, theta, wall="plane", damping=True, rolling=True, source="w.toml"):
    """A 1 um sphere 2 nm above the steel wall (or above a free 1 mm steel sphere: wall = "sphere") at speed v,
    theta degrees from the normal; break at the force minimum; 30000 steps of 20 ps."""
    from agglo.scene import Scene
    th = math.radians(theta)
    vel = [v * math.sin(th), -v * math.cos(th), 0.0]
    models = {"break_at": "pulloff_force", "damping": "viscous" if damping else "none"}
    if not rolling:
        models.update(rolling="none", twisting="none")
    p = {"positions": [[0, 1.002e-6, 0]], "radius": 1e-6, "velocity": vel, "material": "p"}
    if wall == "sphere":
        d = {"domain": {"lo": [-2 * BIG, -2.2 * BIG, -2 * BIG], "hi": [2 * BIG, 2e-5, 2 * BIG], "outflow": False},
             "particles": [p, {"positions": [[0, -BIG, 0]], "radius": BIG, "material": "steel"}]}
    else:
        d = {"domain": {"lo": [-2e-5, -1e-6, -2e-5], "hi": [2e-5, 2e-5, 2e-5], "periodic": [True, False, True],
                        "outflow": False},
             "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel"}],
             "particles": [p]}
    return Scene(dict(d, scene={"name": "w", "dt": 2e-11}, materials=[{"name": "p"}, dict(STEEL, name="steel")],
                      models=models, output={"every": 30000}, stop={"steps": 30000}), source=source)


def impact_lammps(folder, lmp, gen, v, theta, wall="plane", damping=True, rolling=True):
    """(e_n, e_t or None, stuck) of the exported impact run by ``lmp`` in ``folder``; wall "region" edits the
    deck to fix wall/gran/region."""
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    export(impact_scene(v, theta, wall, damping, rolling, os.path.join(folder, "w.toml")), folder, version=gen)
    if wall == "region":
        path = os.path.join(folder, "in.agglo")
        deck = open(path).read()
        deck = re.sub(r"(?m)^(fix\s+wall0 all wall/gran) (granular .*) yplane 0 NULL$",
                      r"region wall0 plane 0 0 0 0 1 0\n\1/region \2 region wall0", deck)
        assert "wall/gran/region" in deck
        open(path, "w").write(deck)
    p = subprocess.run([lmp, "-in", "in.agglo", "-log", "none"], cwd=folder, capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if "NATOMS_END" not in p.stdout:
        raise RuntimeError((p.stdout + p.stderr)[-1500:])
    fr = read_dump(os.path.join(folder, "dump.agglo"))[-1][1]
    k = int(np.argmin(fr["radius"]))
    th = math.radians(theta)
    en = fr["vy"][k] / (v * math.cos(th))
    return en, (fr["vx"][k] / (v * math.sin(th)) if theta else None), bool(en < 1e-3)


def impact_agglo(v, theta, damping=True, rolling=True, break_at="pulloff_force"):
    """(e_n, e_t or None, stuck) of agglo's pair engine for the same impact."""
    import agglo
    r = agglo.collide(r1=1e-6, r2="wall", wall_material=agglo.Material(**STEEL), v=v, theta=theta,
                      break_at=break_at, damping=damping, rolling=rolling, twisting=rolling)
    return r.e_n, r.e_t, r.outcome != "rebound"


def cell(r):
    en, et, stuck = r
    return f"{'stick' if stuck else f'{en:.3f}'} {'-' if et is None else f'{et:.3f}':>5}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", default="0.2,0.25,0.3,0.5,1.0,2.0")
    ap.add_argument("--theta", default="0,45")
    ap.add_argument("--no-damping", action="store_true", help="damping off in both codes")
    a = ap.parse_args()
    damp = not a.no_damping
    l25, l21 = lmp_of("2025"), lmp_of("2021")
    cols = ["agglo -dC", "agglo Fmin", "L25 plane", "L25 region", "agglo Fmin*", "L21 sphere*"]
    print(f"1 um default-material sphere onto steel, damping {'on' if damp else 'off'}; cells e_n e_t; "
          "* rolling and twisting off")
    print(f"{'theta':>5} {'v m/s':>6} " + " ".join(f"{c:>12}" for c in cols), flush=True)
    for th in map(float, a.theta.split(",")):
        for v in map(float, a.speeds.split(",")):
            row = [impact_agglo(v, th, damp, break_at="overlap"), impact_agglo(v, th, damp)]
            for wall, lmp, gen, roll in (("plane", l25, "2025", True), ("region", l25, "2025", True),
                                         (None, None, None, False), ("sphere", l21, "2021", False)):
                if wall is None:
                    row.append(impact_agglo(v, th, damp, rolling=False))
                elif lmp is None:
                    row.append(None)
                else:
                    with tempfile.TemporaryDirectory() as tmp:
                        row.append(impact_lammps(tmp, lmp, gen, v, th, wall, damp, roll))
            print(f"{th:5.0f} {v:6.3f} " + " ".join(f"{cell(r) if r else 'n/a':>12}" for r in row), flush=True)


if __name__ == "__main__":
    main()
