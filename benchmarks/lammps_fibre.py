"""The fibre scene (examples/fibre_deposition.toml) in the LAMMPS-compatible mode (break at the force minimum),
run by agglo and by LAMMPS 2025 on N ranks, the LAMMPS run imported with ``agglo import lammps``: capture
efficiency of each with its binomial error, the difference against the combined error, and the particle count
a difference of 0.05 would need to be resolved (two standard errors).

    python benchmarks/lammps_fibre.py [--variant plane|fibre] [--sizes mono|lognormal] [--count N] [--ranks 2]
                                      [--entry 2.5e-6]
                                      [--out fibre_cmp] [--lmp PATH]

The default, ``--variant plane``, is the comparison that should agree (:func:`plane_scene`: the fibre's
particles onto an axis-aligned plane of its material, which LAMMPS takes as fix wall/gran with JKR's
hysteresis); ``--variant fibre`` runs the fibre scene itself, whose cylinder LAMMPS 2025 can only take as
fix wall/gran/region, which drops the hysteresis (benchmarks/lammps_wall_impacts.py, fibre impacts): agglo
runs it with ``[models] region_walls = "lammps2025"``, which mirrors that (the cylinder's bonds break at zero
overlap), so the rest of the export is what is compared.

The LAMMPS binary is the one beside this Python (PyPI ``lammps``) unless --lmp is given; its ``mpiexec`` is the
one in the same folder. ``--count`` changes the source's count (and shortens the run to the time the last
particle needs: its entry time plus the scene's own flight allowance).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from lammps_wall_impacts import run_exported  # noqa: E402  (benchmarks/lammps_wall_impacts.py)

SCENE = os.path.join(HERE, os.pardir, "examples", "fibre_deposition.toml")


def compatible_scene(count=None, path=SCENE, region_walls="agglo"):
    """The scene dict in the LAMMPS-compatible mode, with ``count`` source particles (None: the scene's) and
    [models] region_walls = ``region_walls`` ("lammps2025": agglo lets go of the fibre at zero overlap, as
    LAMMPS 2025's fix wall/gran/region; the deck is the same apart from its comment text)."""
    with open(path, "rb") as f:
        d = tomllib.load(f)
    d.setdefault("models", {}).update(break_at="pulloff_force", region_walls=region_walls)
    src = d["sources"][0]
    if count is not None:
        flight = d["stop"]["time"] - src["count"] / src["rate"]
        src["count"] = count
        d["stop"]["time"] = count / src["rate"] + flight
    d["output"] = {"every": 20000}
    return d


def binomial(k, n):
    """(efficiency k/n, its binomial standard error)."""
    p = k / n
    return p, math.sqrt(max(p * (1 - p), 1e-12) / n)


PLANE_SPEEDS = (0.22, 0.26, 0.30, 0.34)   # m/s, around V_CN of a 0.8 um ash sphere on ash (0.27-0.30 in both codes)


def plane_scene(count=200, sizes="mono", speeds=PLANE_SPEEDS, path=SCENE, entry=2.5e-6):
    """The fibre scene's particles (material, break at the force minimum) shot at an axis-aligned plane of the
    fibre's material, which LAMMPS 2025 takes as ``fix wall/gran xplane`` with JKR's hysteresis (the fibre's
    cylinder needs fix wall/gran/region, which loses it). The plane is x = 0 (periodic y, z, 120 um square);
    ``count`` spheres enter over 10 us at random points ``entry`` (2.5 um) from it, split evenly over sources moving along
    -x at ``speeds``. ``sizes`` "mono": the scene's median radius, where the 2025 damper is matched (at a0);
    "lognormal": the scene's distribution (the exporter writes one atom type per size class, each with its
    damping matched at its class radius: with one type for all, LAMMPS's eta = X m* a against agglo's
    alpha sqrt(m* 4/3 E* a) damped small spheres less, large ones more). No gas
    (the flow and drag are checked on their own in tests/test_lammps.py). A rebounding sphere leaves at
    e_n * speed and does not return; the run stops 10 us after the last entry, when every sphere has met the
    plane (or a deposit); a farther ``entry`` adds its extra flight at the slowest speed (a deck that tests
    overlaps at the one distance r + r_max, as LAMMPS 2021's, keeps new spheres from deposits within it)."""
    with open(path, "rb") as f:
        d = tomllib.load(f)
    src = d["sources"][0]
    size = src["size"] if sizes == "lognormal" else {"dist": "mono", "radius": src["size"]["median"]}
    L, n = 120e-6, len(speeds)
    per = [count // n + (k < count % n) for k in range(n)]
    return {"scene": dict(d["scene"], name="fibre_plane"), "materials": d["materials"],
            "domain": {"lo": [0.0, 0.0, 0.0], "hi": [20e-6, L, L], "periodic": [False, True, True]},
            "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0],
                       "material": d["walls"][0]["material"]}],
            "sources": [{"region": {"lo": [entry, 0.0, 0.0], "hi": [entry, L, L]}, "rate": per[k] / 1e-5,
                         "count": per[k], "size": size, "velocity": [-v, 0.0, 0.0], "material": src["material"]}
                        for k, v in enumerate(speeds) if per[k]],
            "models": {"break_at": "pulloff_force"}, "output": {"every": 20000, "vtk": False, "png": False},
            "stop": {"time": 2e-5 + max(0.0, entry - 2.5e-6) / min(speeds)}}


def run_agglo(d, out):
    from agglo.run import Runner
    from agglo.scene import Scene
    return Runner(Scene(d, source=SCENE), out, progress=False).run()


def run_lammps(d, folder, run, ranks, lmp):
    from agglo.cli import main
    from agglo.scene import Scene
    from coupling.lammps import export
    export(Scene(d, source=SCENE), folder, version="2025")
    run_exported(folder, lmp, ranks, tail=2000)
    if main(["import", "lammps", folder, "--out", run]) != 0:
        raise RuntimeError("agglo import lammps failed")
    with open(os.path.join(run, "summary.json")) as f:
        return json.load(f)


def compare(count, out, ranks=2, lmp=None, variant="plane", sizes=None, entry=2.5e-6):
    """Both runs of ``variant`` ("plane": :func:`plane_scene`, the comparison that should agree; "fibre": the
    fibre scene itself, where LAMMPS's region wall drops JKR's hysteresis and agglo mirrors it with
    region_walls = "lammps2025") with ``sizes`` ("mono": the scene's median radius; "lognormal": its
    distribution; None: mono for the plane, lognormal for the fibre); returns a dict of the numbers (and
    prints them)."""
    lmp = lmp or os.path.join(os.path.dirname(sys.executable), "lmp")
    os.makedirs(out, exist_ok=True)
    sizes = sizes or ("mono" if variant == "plane" else "lognormal")
    if variant == "plane":
        d = plane_scene(count or 800, sizes, entry=entry)
    else:
        d = compatible_scene(count, region_walls="lammps2025")
        if sizes == "mono":
            d["sources"][0]["size"] = {"dist": "mono", "radius": d["sources"][0]["size"]["median"]}
    a = run_agglo(d, os.path.join(out, "agglo"))
    b = run_lammps(d, os.path.join(out, "lammps"), os.path.join(out, "lammps_run"), ranks, lmp)
    ea, sa = binomial(a["deposited"], a["particles_injected"])
    eb, sb = binomial(b["deposited"], b["particles_injected"])
    comb = math.hypot(sa, sb)
    p = 0.5 * (ea + eb)
    need = math.ceil(2 * p * (1 - p) * (2 / 0.05) ** 2)
    res = dict(variant=variant, sizes=sizes, count=a["particles_injected"],
               agglo=dict(deposited=a["deposited"], injected=a["particles_injected"], escaped=a["escaped"],
                          capture=ea, error=sa),
               lammps=dict(deposited=b["deposited"], injected=b["particles_injected"], escaped=b["escaped"],
                           capture=eb, error=sb),
               difference=eb - ea, combined_error=comb, within=abs(eb - ea) <= 2 * comb,
               particles_for_0_05=need)
    what = f"{'plane variant' if variant == 'plane' else 'fibre scene'} ({sizes} sizes)"
    print(f"{what}, LAMMPS-compatible mode, {a['particles_injected']} particles: agglo captures {a['deposited']}/"
          f"{a['particles_injected']} = {ea:.3f} +- {sa:.3f}; LAMMPS 2025 on {ranks} ranks {b['deposited']}/"
          f"{b['particles_injected']} = {eb:.3f} +- {sb:.3f}; difference {eb - ea:+.3f} +- {comb:.3f} "
          f"({'within' if res['within'] else 'outside'} two combined standard errors); resolving 0.05 at 2 sigma "
          f"needs about {need} particles per code")
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--variant", choices=("plane", "fibre"), default="plane")
    ap.add_argument("--sizes", choices=("mono", "lognormal"), help="default: plane mono, fibre lognormal")
    ap.add_argument("--count", type=int, default=None, help="particles (default: plane 800, fibre the scene's 120)")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--entry", type=float, default=2.5e-6, help="plane: the sources' distance from the plane (m)")
    ap.add_argument("--out", default="fibre_cmp")
    ap.add_argument("--lmp")
    a = ap.parse_args()
    res = compare(a.count, a.out, a.ranks, a.lmp, a.variant, a.sizes, a.entry)
    with open(os.path.join(a.out, "comparison.json"), "w") as f:
        json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
