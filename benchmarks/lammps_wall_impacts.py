"""One sphere onto the plate scene's wall (examples/plate_deposition.toml: a 1 um sphere of the default
material onto steel), head-on and oblique, by agglo's pair engine and by LAMMPS (the deck of
``agglo export lammps``): outcome and rebound velocity per speed, to find where the two disagree.

    python benchmarks/lammps_wall_impacts.py [--speeds 0.1,0.2,...] [--theta 0,45] [--gens 2025,2021]

Per row: agglo with break_at "overlap" (the scene's default, -delta_C) and "pulloff_force" (LAMMPS's break
point), and LAMMPS with the exported wall (fix wall/gran/region; 2025 only: 2021's JKR wall gives NaN) and
with the wall as a fixed sphere of radius 1 mm (pair_coeff 1 2 set to the exported wall coefficients; the
effective radius differs from the wall's by 0.1 %), the only way to put an adhesive wall into LAMMPS 2021.
Columns: e_n = -v_n'/v_n and e_t = v_t'/v_t of the centre; "stick" when the sphere ends bonded (e_n 0).
"""
from __future__ import annotations

import argparse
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


def scene(v, theta, sphere_wall, dt=2e-11, steps=30000, damping=True):
    from agglo.scene import Scene
    th = np.radians(theta)
    vel = [v * np.sin(th), -v * np.cos(th), 0.0]
    d = {"scene": {"name": "wall", "dt": dt},
         "domain": {"lo": [-2e-5, -1e-6, -2e-5], "hi": [2e-5, 2e-5, 2e-5], "periodic": [True, False, True],
                    "outflow": False},
         "materials": [{"name": "p"}, dict(STEEL, name="steel")],
         "models": {"break_at": "pulloff_force", "damping": "viscous" if damping else "none"},
         "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "steel"}],
         "particles": [{"positions": [[0, 1.002e-6, 0]], "radius": 1e-6, "velocity": vel, "material": "p"}],
         "output": {"every": steps}, "stop": {"steps": steps}}
    return Scene(d, source="wall.toml")


def run_lammps(gen, v, theta, sphere_wall, damping=True):
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    lmp = lmp_of(gen)
    if lmp is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        export(scene(v, theta, sphere_wall, damping=damping), tmp, version="2025")
        deck = open(os.path.join(tmp, "in.agglo")).read()
        wall = re.search(r"(?m)^fix\s+wall0 all wall/gran/region granular (.*) region wall0$", deck).group(1)
        if gen == "2021":          # tsuji with e0 (the same law as agglo's); e0 of the pair = 0.6
            wall = re.sub(r"^jkr (\S+) \S+ (\S+ \S+) damping viscoelastic", r"jkr \1 0.6 \2 damping tsuji", wall)
            if not damping:
                wall = re.sub(r"^jkr (\S+) \S+ (\S+ \S+) damping tsuji", r"jkr \1 0 \2 damping viscoelastic", wall)
        if sphere_wall:
            deck = re.sub(r"(?m)^(region wall0|fix\s+wall0) .*$", "", deck)
            deck = deck.replace("pair_coeff      1 1", f"pair_coeff      1 2 {wall}\npair_coeff      1 1")
            deck = re.sub(r"(?m)^pair_coeff      2 2 .*$", lambda m: m.group(0), deck)
            if gen == "2021":
                deck = re.sub(r"damping viscoelastic", "damping tsuji", deck)
                deck = re.sub(r"(?m)^(pair_coeff\s+(\d) \2 jkr \S+) \S+", r"\1 0.6", deck)
            deck = deck.replace("fix             int all nve/sphere",
                                "group           mobile id 1\nfix             int mobile nve/sphere")
            data = open(os.path.join(tmp, "scene.data")).read()
            data = data.replace("1 atoms", "2 atoms").replace("-9.9999999999999995e-07 2.0000000000000002e-05 ylo yhi",
                                                              f"{-2.5 * BIG:.17g} 2.0000000000000002e-05 ylo yhi")
            data = data.replace("\nVelocities\n\n", f"2 2 {2 * BIG:.17g} 7800 0 {-BIG:.17g} 0\n\nVelocities\n\n")
            data = data.rstrip("\n") + "\n2 0 0 0 0 0 0\n"
            data = re.sub(r"(-?\S+) (\S+) xlo xhi", f"{-2 * BIG:.17g} {2 * BIG:.17g} xlo xhi", data)
            data = re.sub(r"(-?\S+) (\S+) zlo zhi", f"{-2 * BIG:.17g} {2 * BIG:.17g} zlo zhi", data)
            deck = re.sub(r"(?m)^atom_modify .*$", "atom_modify     map array", deck)
            deck = re.sub(r"(?m)^(neigh_modify .*) binsize \S+", r"\1", deck)
            deck = re.sub(r"(?m)^neighbor .*$", "neighbor        2e-7 bin", deck)
            open(os.path.join(tmp, "scene.data"), "w").write(data)
        elif gen == "2021":
            deck = re.sub(r"(?m)^(fix\s+wall0 all wall/gran/region granular ).*( region wall0)$",
                          lambda m: m.group(1) + wall + m.group(2), deck)
            deck = re.sub(r"(?m)^(pair_coeff\s+(\d) \2 jkr \S+) \S+ (.*)damping viscoelastic",
                          r"\1 0.6 \3damping tsuji", deck)
        open(os.path.join(tmp, "in.agglo"), "w").write(deck)
        p = subprocess.run([lmp, "-in", "in.agglo", "-log", "none"], cwd=tmp, capture_output=True, text=True,
                           env=dict(os.environ, OMP_NUM_THREADS="1"))
        if "NATOMS_END" not in p.stdout:
            return dict(error=(p.stdout + p.stderr)[-300:])
        d = read_dump(os.path.join(tmp, "dump.agglo"))[-1][1]
        k = int(np.argmin(d["radius"]))
        vel = np.array([d["vx"][k], d["vy"][k]])
        gap = d["y"][k] - d["radius"][k]
    return result(vel, v, theta, gap)


def result(vel, v, theta, gap=None):
    th = np.radians(theta)
    vn, vt = v * np.cos(th), v * np.sin(th)
    en = vel[1] / vn
    et = vel[0] / vt if vt > 0 else None
    return dict(e_n=en, e_t=et, stick=bool(en < 1e-3 and (gap is None or gap < 1e-8)))


def run_agglo(v, theta, break_at, damping=True):
    import agglo
    r = agglo.collide(r1=1e-6, r2="wall", wall_material=agglo.Material(**STEEL), v=v, theta=theta,
                      break_at=break_at, damping=damping)
    # collision frame: x along the line of centres (towards the wall), y along the tangential velocity
    vel = np.array([r.v_post[0][1], -r.v_post[0][0]])
    out = result(vel, v, theta)
    out["stick"] = r.outcome != "rebound"
    return out


def fmt(r):
    if r is None:
        return "    n/a     "
    if "error" in r:
        return "   error    "
    et = f"{r['e_t']:.3f}" if r["e_t"] is not None else "  -  "
    return f"{'stick' if r['stick'] else f'{r[chr(101) + chr(95) + chr(110)]:.3f}'} {et:>6}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", default="0.1,0.2,0.24,0.26,0.3,0.35,0.5,1.0")
    ap.add_argument("--theta", default="0,45")
    ap.add_argument("--gens", default="2025,2021")
    ap.add_argument("--no-damping", action="store_true", help="damping off in both codes (e0 = 1)")
    a = ap.parse_args()
    damping = not a.no_damping
    gens = a.gens.split(",")
    cols = ["agglo -dC", "agglo Fmin"] + [f"L{g} {w}" for g in gens for w in ("wall", "sphere")
                                           if not (g == "2021" and w == "wall")]
    print(f"1 um default-material sphere onto steel, damping {'on' if damping else 'off'}; cells: e_n e_t (centre)")
    print(f"{'theta':>5} {'v m/s':>6} " + " ".join(f"{c:>12}" for c in cols), flush=True)
    for th in map(float, a.theta.split(",")):
        for v in map(float, a.speeds.split(",")):
            row = [run_agglo(v, th, "overlap", damping), run_agglo(v, th, "pulloff_force", damping)]
            for g in gens:
                if g != "2021":
                    row.append(run_lammps(g, v, th, False, damping))
                row.append(run_lammps(g, v, th, True, damping))
            print(f"{th:5.0f} {v:6.3f} " + " ".join(f"{fmt(r):>12}" for r in row), flush=True)


if __name__ == "__main__":
    main()
