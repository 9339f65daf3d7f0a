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


def run_exported(folder, lmp, ranks=1, tail=1500):
    """Run the exported deck ``folder/in.agglo`` with ``lmp`` (on ``ranks`` MPI ranks with the mpiexec beside
    it); its stdout, or RuntimeError with the output's tail if the run did not reach the end."""
    cmd = [lmp, "-in", "in.agglo", "-log", "none"]
    if ranks > 1:
        cmd = [os.path.join(os.path.dirname(lmp), "mpiexec"), "-n", str(ranks)] + cmd
    p = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    if "NATOMS_END" not in p.stdout:
        raise RuntimeError((p.stdout + p.stderr)[-tail:])
    return p.stdout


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
    run_exported(folder, lmp)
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


# ---------------------------------------------------------------------- one sphere onto the fibre (cylinder)
ASH = dict(name="ash", E=1e10, gamma=0.015)     # examples/fibre_deposition.toml's material (defaults otherwise)
RC = 5e-6                                       # the fibre's radius


def fibre_impact_scene(v, r=0.8e-6, damping=True, source="f.toml", steps=60000, wall="cylinder", theta=0.0,
                       region_walls="agglo"):
    """One ash sphere of radius r 2 nm off the fibre (a cylinder of ash, radius 5 um, along z; or wall =
    "plane": the plane x = -5 um tangent to the fibre's front, normal -x) moving at it at speed v along +x,
    head-on or (cylinder) with its centre's path offset in y so it meets the surface theta degrees from the
    normal; break at the force minimum; no flow; steps of the scene's dt. ``region_walls``: the scene's
    [models] region_walls ("lammps2025": agglo lets go of the cylinder at zero overlap, as LAMMPS 2025)."""
    from agglo.scene import Scene
    y0 = (RC + r) * math.sin(math.radians(theta))
    x0 = -(math.sqrt((RC + r) ** 2 - y0 * y0) + 2e-9)
    p = {"positions": [[x0, y0, 5e-6]], "radius": r, "velocity": [v, 0, 0], "material": "ash"}
    w = {"type": "cylinder", "point": [0, 0, 0], "axis": [0, 0, 1], "radius": RC, "material": "ash"} \
        if wall == "cylinder" else {"type": "plane", "point": [-RC, 0, 0], "normal": [-1, 0, 0], "material": "ash"}
    d = {"scene": {"name": "f"}, "domain": {"lo": [-2e-5, -2e-5, 0], "hi": [2e-5, 2e-5, 1e-5],
                                           "periodic": [False, True, True], "outflow": False},
         "materials": [ASH], "walls": [w],
         "particles": [p], "models": {"break_at": "pulloff_force", "damping": "viscous" if damping else "none",
                                      "region_walls": region_walls},
         "output": {"every": steps, "vtk": False, "png": False}, "stop": {"steps": steps}}
    return Scene(d, source=source)


def _fibre_outcome(x, vx, v, r, wall):
    """(e_n, stuck) from the sphere's final centre x and velocity vx (head-on; e_n = -vx/v): stuck while it
    touches the wall."""
    gap = (math.hypot(x[0], x[1]) if wall == "cylinder" else -x[0]) - RC - r
    return -vx / v, bool(gap < 5e-9)


def fibre_impact_agglo(folder, v, r=0.8e-6, damping=True, wall="cylinder", theta=0.0, region_walls="agglo"):
    """(e_n, stuck) of agglo's many-body engine (agglo.run.Runner) for the fibre impact."""
    from agglo.run import Runner
    run = Runner(fibre_impact_scene(v, r, damping, os.path.join(folder, "f.toml"), wall=wall, theta=theta,
                                    region_walls=region_walls), os.path.join(folder, "agglo"), progress=False)
    run.run()
    fr = run.series[-1]
    return _fibre_outcome(fr["x"][0], fr["v"][0][0], v, r, wall)


def fibre_impact_lammps(folder, lmp, v, r=0.8e-6, damping=True, ranks=1, wall="cylinder", theta=0.0,
                        region_walls="agglo"):
    """(e_n, stuck) of the exported fibre impact run by LAMMPS 2025 (the cylinder as fix wall/gran/region, the
    plane as fix wall/gran xplane); ``region_walls`` changes the deck's comment text only."""
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    out = os.path.join(folder, "lmp")
    export(fibre_impact_scene(v, r, damping, os.path.join(folder, "f.toml"), wall=wall, theta=theta,
                              region_walls=region_walls), out, version="2025")
    run_exported(out, lmp, ranks)
    fr = read_dump(os.path.join(out, "dump.agglo"))[-1][1]
    return _fibre_outcome([fr["x"][0], fr["y"][0]], fr["vx"][0], v, r, wall)


def fibre_size_table(radii=(0.5e-6, 0.8e-6, 1.2e-6), speeds=(0.3, 0.5, 0.7, 1.0), thetas=(0, 45)):
    """Single impacts on the fibre by size: each radius and speed, head-on and oblique, agglo's many-body engine
    against LAMMPS 2025 (the exported deck: fix wall/gran/region cylinder); prints 'stick' or -v_x'/v (e_n
    head-on; oblique, the rebound's x component) of each code.

        python -c "import sys; sys.path.insert(0, 'benchmarks'); import lammps_wall_impacts as W; W.fibre_size_table()"
    """
    lmp = lmp_of("2025")
    print(f"{'r um':>5} {'theta':>5} " + " ".join(f"{v:>13}" for v in speeds) + "   (agglo / LAMMPS 2025)", flush=True)
    for r in radii:
        for th in thetas:
            cells = []
            for v in speeds:
                out = []
                with tempfile.TemporaryDirectory() as tmp:
                    for fn in ("agglo", "lammps"):
                        if fn == "agglo":
                            en, stuck = fibre_impact_agglo(tmp, v, r, wall="cylinder", theta=th)
                        else:
                            en, stuck = fibre_impact_lammps(tmp, lmp, v, r, wall="cylinder", theta=th)
                        out.append("stick" if stuck else f"{en:.3f}")
                cells.append("/".join(out))
            print(f"{r * 1e6:5.2f} {th:5.0f} " + " ".join(f"{c:>13}" for c in cells), flush=True)


def pair_impact_lammps(folder, lmp, v, r1, r2, theta=0.0):
    """(e_n, stuck) of a free ash sphere r1 meeting a free ash sphere r2 at relative speed v, theta degrees off
    head-on (centre of mass at rest, break at the force minimum), run by LAMMPS 2025 from the exported deck.
    The scene holds a plane far away (x = -20 um, untouched) so the deck matches pair damping at a0 as in the
    fibre scene's deck (a scene with walls); e_n = -(v_rel' . n)/(v cos theta), n the line of centres at the
    end."""
    from agglo.scene import Scene
    from coupling.lammps import export
    from coupling.lammps_import import read_dump
    m1, m2 = r1 ** 3, r2 ** 3
    th = math.radians(theta)
    d0 = r1 + r2 + 2e-9
    x1, x2 = [-d0 * math.cos(th) / 2, -d0 * math.sin(th) / 2, 5e-6], [d0 * math.cos(th) / 2, d0 * math.sin(th) / 2, 5e-6]
    ps = [{"positions": [x1], "radius": r1, "velocity": [v * m2 / (m1 + m2), 0, 0], "material": "ash"},
          {"positions": [x2], "radius": r2, "velocity": [-v * m1 / (m1 + m2), 0, 0], "material": "ash"}]
    out = os.path.join(folder, "pair")
    sc = Scene({"scene": {"name": "pair", "dt": 2e-11}, "materials": [ASH],
                "domain": {"lo": [-2e-5, -2e-5, 0], "hi": [2e-5, 2e-5, 1e-5], "periodic": [False, False, True],
                           "outflow": False},
                "walls": [{"type": "plane", "point": [-2e-5, 0, 0], "normal": [1, 0, 0], "material": "ash"}],
                "particles": ps, "models": {"break_at": "pulloff_force"},
                "output": {"every": 40000, "vtk": False, "png": False}, "stop": {"steps": 40000}},
               source=os.path.join(folder, "p.toml"))
    export(sc, out, version="2025")
    run_exported(out, lmp)
    fr = read_dump(os.path.join(out, "dump.agglo"))[-1][1]
    i, j = (0, 1) if fr["radius"][0] == r1 else (1, 0)
    dx = np.array([fr["x"][j] - fr["x"][i], fr["y"][j] - fr["y"][i], fr["z"][j] - fr["z"][i]])
    dv = np.array([fr["vx"][j] - fr["vx"][i], fr["vy"][j] - fr["vy"][i], fr["vz"][j] - fr["vz"][i]])
    dist = float(np.linalg.norm(dx))
    return float(dv @ dx / dist) / (v * math.cos(th)), bool(dist < r1 + r2 + 5e-9)


def pair_size_table(pairs=((0.5e-6, 0.5e-6), (0.8e-6, 0.8e-6), (1.2e-6, 1.2e-6), (0.5e-6, 1.2e-6)),
                    speeds=(0.3, 0.5, 0.7, 1.0), thetas=(0, 45)):
    """Single sphere-sphere impacts by size (free spheres, the deposit's case with a free target): agglo's pair
    engine (agglo.collide) against LAMMPS 2025 (:func:`pair_impact_lammps`); 'stick' or e_n of each code.

        python -c "import sys; sys.path.insert(0, 'benchmarks'); import lammps_wall_impacts as W; W.pair_size_table()"
    """
    import agglo
    ash = agglo.Material(E=ASH["E"], gamma=ASH["gamma"])
    lmp = lmp_of("2025")
    print(f"{'r1 um':>5} {'r2 um':>5} {'theta':>5} " + " ".join(f"{v:>13}" for v in speeds) +
          "   (agglo / LAMMPS 2025)", flush=True)
    for r1, r2 in pairs:
        for th in thetas:
            cells = []
            for v in speeds:
                a = agglo.collide(r1=r1, r2=r2, v=v, theta=th, material=ash, material2=ash, break_at="pulloff_force")
                with tempfile.TemporaryDirectory() as tmp:
                    en, stuck = pair_impact_lammps(tmp, lmp, v, r1, r2, th)
                cells.append(("stick" if a.outcome != "rebound" else f"{a.e_n:.3f}") + "/" +
                             ("stick" if stuck else f"{en:.3f}"))
            print(f"{r1 * 1e6:5.2f} {r2 * 1e6:5.2f} {th:5.0f} " + " ".join(f"{c:>13}" for c in cells), flush=True)


def sticking_speeds(radii=(0.5e-6, 0.65e-6, 0.8e-6, 1.0e-6, 1.2e-6), lo=0.05, hi=1.2, iters=7):
    """Head-on sticking speed of an ash sphere on the ash plane by size, by bisection: agglo's pair engine
    (agglo.collide, wall of ash) against LAMMPS 2025 (fix wall/gran xplane, the exported deck of
    :func:`fibre_impact_scene` with wall = "plane"); prints the bracket of each (m/s).

        python -c "import sys; sys.path.insert(0, 'benchmarks'); import lammps_wall_impacts as W; W.sticking_speeds()"
    """
    import agglo
    ash = agglo.Material(E=ASH["E"], gamma=ASH["gamma"])
    lmp = lmp_of("2025")
    print(f"{'r um':>5} {'agglo V_stick m/s':>18} {'LAMMPS 2025':>14}", flush=True)
    for r in radii:
        ag = bisect(lambda v: agglo.collide(r1=r, r2="wall", material=ash, wall_material=ash, v=v, theta=0,
                                            break_at="pulloff_force").outcome != "rebound", lo, hi, iters)

        def lm(v):
            with tempfile.TemporaryDirectory() as tmp:
                return fibre_impact_lammps(tmp, lmp, v, r, wall="plane")[1]
        lb = bisect(lm, lo, hi, iters)
        print(f"{r * 1e6:5.2f} {ag[0]:8.3f}-{ag[1]:.3f} {lb[0]:8.3f}-{lb[1]:.3f}", flush=True)


def bisect(sticks, lo, hi, iters):
    """(a, b): the bracket of the sticking speed after ``iters`` halvings of [lo, hi], ``sticks(v)`` True
    below it (a sticks, b rebounds if the outcome changes once in the interval)."""
    a, b = lo, hi
    for _ in range(iters):
        m = 0.5 * (a + b)
        a, b = (m, b) if sticks(m) else (a, m)
    return a, b


def fibre_sticking_speeds(folder, lmp, r=0.8e-6, lo=0.1, hi=0.4, iters=6, region_walls="agglo"):
    """Head-on sticking speed of an ash sphere of radius r on the fibre (cylinder) by bisection in [lo, hi]:
    (agglo's bracket, LAMMPS 2025's bracket) in m/s, agglo's many-body engine with the scene's [models]
    region_walls against the exported deck (fix wall/gran/region).

        python -c "import sys; sys.path.insert(0, 'benchmarks'); import lammps_wall_impacts as W; \\
            print(W.fibre_sticking_speeds('/tmp', W.lmp_of('2025'), region_walls='lammps2025'))"
    """
    def run(fn):
        def sticks(v):
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                return fn(tmp, v)[1]
        return bisect(sticks, lo, hi, iters)
    return (run(lambda tmp, v: fibre_impact_agglo(tmp, v, r, region_walls=region_walls)),
            run(lambda tmp, v: fibre_impact_lammps(tmp, lmp, v, r, region_walls=region_walls)))
