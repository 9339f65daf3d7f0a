"""COAG benchmark: agglo's many-body engine against LAMMPS on the same scene and model, in one invocation.

    python benchmarks/coag.py --scene coag20k --steps 2000 --threads 1 [--json]
        [--lammps auto|off] [--scale 200000] [--repeat R]

``--scene``: coag20k, coag2k (default), dense20k (made once by benchmarks/data/gen_scene.py, bit for bit the
published scenes; benchmarks/data/README.md) or an npz file with the same keys. The scene is the exact
initial state (REF spheres, periodic cube); the model is the one the
LAMMPS deck runs (JKR breaking at the force minimum, tsuji-type damping used literally, Mindlin tangential
spring, twisting on, rolling off), dt = 1e-9 s. The JIT is warmed (and cached) before timing. When ``lmp``
is on the PATH (Debian package ``lammps``) the same steps run in LAMMPS here (on 1 .. --threads MPI ranks) and
the ratios to the same rank count and to LAMMPS's best are printed.
``--scale N`` also times an N-particle replica for the cost-growth figure (the periodic cube tiled a x b x c
times, a b c = N / the scene's particles rounded, the most nearly cubic such shape: 2 x 2 x 2 for 160000 from
20000, 1 x 2 x 5 for 200000), over the same
steps as the scene (each tile runs the scene's own trajectory, so both sizes are timed on the same states;
``--scale-steps S`` times the replica over S steps instead, as releases before this one did with
S = max(200, steps/10)); ``--first N``
times only the first N particles; ``--sub-box F`` only those in the corner cube of edge F L, in that cube,
periodic, less the few that would overlap across its faces: the same density in a state F^3 the size
(whether the cost per particle-step depends on the state fitting in a core's cache);
``--tile K`` times the scene tiled K^3 times instead (agglo only: the replica of ``--scale`` for K^3 tiles, alone, so that
``benchmarks/pinned_ab.py --tile`` can compare two checkouts at that size);
``--cell-order`` puts the particles in cell order first (agglo only).
Prints us_per_particle_step, steps, threads, contacts_end, peak_rss_mb, memory per particle and contact.
``--repeat R`` runs R rounds, each agglo then LAMMPS (so each ratio is taken from runs a minute apart, not
hours), prints every round's ratios and their medians; the figures printed above them are the last round's.
"""
import statistics
import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data")
sys.path.insert(0, DATA)
from gen_scene import scene_file  # noqa: E402  (benchmarks/data/gen_scene.py)


def tiling(k):
    """The most nearly cubic (a, b, c), a <= b <= c, with a b c = k: the periodic cube tiled a x b x c times
    holds exactly k times the scene (k = 10: 1 x 2 x 5, so that 200000 particles are 200000)."""
    best = None
    for a in range(1, k + 1):
        for b in range(a, k + 1):
            if k % (a * b) == 0 and k // (a * b) >= b:
                t = (a, b, k // (a * b))
                if best is None or t[2] / t[0] < best[2] / best[0]:
                    best = t
    return best


def build(d, reps=1, sel=None, renumber=True):
    """The benchmark's System for scene ``d``; ``reps`` an int K tiles the periodic cube K^3 times, a triple
    (a, b, c) a x b x c times (each tile runs the scene's own trajectory)."""
    import agglo
    from agglo.contact import DEFAULT_SELECTION
    from agglo.engine import System
    L = float(d["L"])
    x, v, r, rho = d["x"], d["v"], d["radius"], d["density"]
    shape = (reps,) * 3 if np.isscalar(reps) else tuple(reps)
    if shape != (1, 1, 1):                # tile the cube
        sh = np.array([[i, j, k] for i in range(shape[0]) for j in range(shape[1]) for k in range(shape[2])]) * L
        x = (x[None] + sh[:, None]).reshape(-1, 3)
        v, r, rho = (np.tile(a, (len(sh),) + (1,) * (a.ndim - 1)) for a in (v, r, rho))
    s = System(len(r), [agglo.Material()], [0, 0, 0], [L * n for n in shape], [True] * 3,
               sel={**DEFAULT_SELECTION, "rolling": "none", **(sel or {})}, break_at="pulloff_force",
               dt=1e-9, skin=5e-7, renumber=renumber)     # as a scene's system; off keeps the file's order
    s.add(x, v, r, rho)
    return s


def counts(script, argv, spec):
    """The positional whole-number arguments of an in-process benchmark (``script [S] [R] [K]``): ``spec`` is
    ((name, default, least), ...) in order. A missing one takes its default; one that is not a whole
    number, is below its least value, or is one too many gets one line naming it and the allowed range on
    stderr and exit status 2, before anything runs."""
    if len(argv) > len(spec):
        print(f"{script}: {len(argv)} arguments, at most {len(spec)} ({' '.join(n for n, _, _ in spec)})",
              file=sys.stderr)
        sys.exit(2)
    out = []
    for k, (name, default, least) in enumerate(spec):
        if k >= len(argv):
            out.append(default)
            continue
        try:
            v = int(argv[k])
        except ValueError:
            v = None
        if v is None or v < least:
            print(f"{script}: {name} = {argv[k]!r}: give a whole number of at least {least}", file=sys.stderr)
            sys.exit(2)
        out.append(v)
    return out


def bonded_geometry(s, x=None):
    """The bonded pairs of system ``s`` (their rows), their unit normals i -> j and overlaps, at the
    positions ``x`` (default the particles'), with the minimum image of the periodic cube."""
    P, C = s.particles, s.pair_list
    x = P.x if x is None else x
    bq = np.flatnonzero(C.bond)
    i, j = C.ij[bq, 0], C.ij[bq, 1]
    d = x[j] - x[i]
    d -= s.Lb * np.round(d / s.Lb)
    dist = np.sqrt((d ** 2).sum(1))
    return bq, d / dist[:, None], P.r[i] + P.r[j] - dist


def built_after(scene, steps, **options):
    """The system of published scene ``scene`` (:func:`build` with ``options``) advanced ``steps`` steps: the
    late state that the in-process benchmarks time (call_cost, contact_cost, pair_pass_cost, particle_floor,
    batched_law, jkr_solve, bitwise)."""
    s = build(dict(np.load(scene_file(scene))), **options)
    s.run(steps)
    return s


def sub_box(d, f):
    """The particles of the scene in its corner cube of edge f L, in a periodic cube of that edge; of each pair
    that overlaps across the new periodic faces the later particle is left out (the density stays that of
    the scene)."""
    L = float(d["L"]) * f
    idx = np.nonzero(np.all(d["x"] < L, axis=1))[0]
    x, r = d["x"][idx], d["radius"][idx]
    drop = np.zeros(len(idx), bool)
    for i in range(len(idx)):
        if drop[i]:
            continue
        dx = x[i + 1:] - x[i]
        dx -= L * np.round(dx / L)
        hit = np.nonzero((dx ** 2).sum(1) < (r[i] + r[i + 1:]) ** 2)[0]
        drop[i + 1 + hit] = True
    keep = idx[~drop]
    return dict(d, L=np.array(L), **{k: d[k][keep] for k in ("x", "v", "radius", "density")})


def cell_ordered(d, ncell=42):
    """The scene with its particles in plain cell order (what a spatial sort gives)."""
    c = np.minimum((d["x"] / float(d["L"]) * ncell).astype(int), ncell - 1)
    keep = np.argsort((c[:, 0] * ncell + c[:, 1]) * ncell + c[:, 2], kind="stable")
    return dict(d, **{k: d[k][keep] for k in ("x", "v", "radius", "density")})


def time_agglo(d, steps, reps=1, renumber=True):
    build(d).run(20)                       # compile (or load from the cache) and warm up
    s = build(d, reps, renumber=renumber)
    s.run(1)
    t, c = time.perf_counter(), time.process_time()
    s.run(steps)
    el, cpu = time.perf_counter() - t, time.process_time() - c
    N = len(s.r)
    arrays = [getattr(s, k) for k in ("x", "v", "w", "F", "T", "fb", "r", "invm", "invI", "mat", "alive",
                                      "xref")]
    per_particle = sum(a.nbytes for a in arrays) / N
    pair_arrays = [s.ph, s.pp, s.pg, s.pn, s.pf, s.pti, s.ptj, s.prel, s.pairs]
    per_pair = sum(a.nbytes for a in pair_arrays) / max(len(s.pairs), 1)
    return dict(N=N, steps=steps, seconds=el, cpu_seconds=cpu, us_per_particle_step=el / steps / N * 1e6,
                cpu_us_per_particle_step=cpu / steps / N * 1e6, contacts_end=s.contacts(),
                listed_pairs=len(s.pairs), rebuilds=s.rebuilds, bytes_per_particle=per_particle,
                bytes_per_listed_pair=per_pair, closure_error=s.energy()["closure_error"])


def mpi_launcher(lmp):
    """The mpiexec beside ``lmp`` (Debian's Open MPI, or the MPICH of ``pip install lammps mpich``), with
    Open MPI's ``--allow-run-as-root`` only where the launcher is Open MPI (MPICH refuses the flag)."""
    exe = os.path.join(os.path.dirname(lmp), "mpiexec")
    exe = exe if os.path.exists(exe) else "mpiexec"
    ver = subprocess.run([exe, "--version"], capture_output=True, text=True)
    banner = (ver.stdout + ver.stderr).lower()      # Debian's Open MPI names itself "OpenRTE"
    return [exe] + (["--allow-run-as-root"] if "open mpi" in banner or "openrte" in banner else [])


def coag_lmp():
    """(path, banner date) of a LAMMPS 29 Sep 2021 build for the COAG deck, or (None, what was found instead).
    The deck's damping (tsuji with JKR) is refused by later releases ("Cannot use tsuji model with a cohesive
    normal model"), so PATH's lmp is taken only if it is that generation; else Debian's /usr/bin/lmp."""
    from coupling.lammps import lammps_version
    seen = []
    for c in dict.fromkeys(p for p in (shutil.which("lmp"), shutil.which("lmp_serial"), "/usr/bin/lmp") if p):
        if not os.path.isfile(c):
            continue
        v = lammps_version(c)
        if v and v[0] == "2021":
            return c, v[1]
        seen.append(f"{c} ({v[1] if v else 'no version banner'})")
    return None, ", ".join(seen)


def time_lammps(npz, steps, threads):
    lmp, found = coag_lmp()
    if not lmp:
        return dict(error=f"the COAG deck needs LAMMPS 29 Sep 2021 (Debian's package lammps, /usr/bin/lmp); found "
                          f"{found}") if found else None
    d = np.load(npz)
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "scene.data")
        x, v, r, rho, L = d["x"], d["v"], d["radius"], d["density"], float(d["L"])
        with open(data, "w") as fh:
            fh.write(f"COAG scene\n\n{len(r)} atoms\n1 atom types\n\n")
            fh.write(f"0.0 {L:.17g} xlo xhi\n0.0 {L:.17g} ylo yhi\n0.0 {L:.17g} zlo zhi\n\nAtoms # sphere\n\n")
            for i in range(len(r)):
                fh.write(f"{i + 1} 1 {2 * r[i]:.17g} {rho[i]:.17g} {x[i, 0]:.17g} {x[i, 1]:.17g} {x[i, 2]:.17g}\n")
            fh.write("\nVelocities\n\n")
            for i in range(len(r)):
                fh.write(f"{i + 1} {v[i, 0]:.17g} {v[i, 1]:.17g} {v[i, 2]:.17g} 0 0 0\n")
        deck = os.path.join(DATA, "in.coag")
        cmd = [lmp, "-in", deck, "-var", "data", data, "-var", "nsteps", str(steps), "-log", "none"]
        if threads > 1:
            cmd = mpi_launcher(lmp) + ["-np", str(threads)] + cmd
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on", p.stdout)
    c = re.search(r"NCONTACTS_OVERLAP ([0-9.]+)", p.stdout)
    if not m:
        return dict(error=p.stdout[-500:] + p.stderr[-500:])
    sec = float(m.group(1))
    return dict(seconds=sec, us_per_particle_step=sec / steps / len(r) * 1e6,
                contacts_end=float(c.group(1)) if c else None)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="coag2k", help="coag20k, coag2k, dense20k or an npz file")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--lammps", choices=("auto", "off"), default="auto")
    ap.add_argument("--scale", type=int, default=0, help="also time about this many particles (tiled scene)")
    ap.add_argument("--scale-steps", type=int, help="steps of the tiled scene (default: --steps)")
    ap.add_argument("--first", type=int, help="time only the first N particles of the scene (same box)")
    ap.add_argument("--sub-box", type=float, help="time only the particles of the corner cube of edge F L (0 < F < 1)")
    ap.add_argument("--tile", type=int, default=1, help="time the scene tiled K^3 times instead (agglo only)")
    ap.add_argument("--cell-order", action="store_true",
                    help="put the particles in cell order first (what a spatial sort would give)")
    ap.add_argument("--renumber", choices=("on", "off"), default="on",
                    help="renumber the particles in cell order at every list build (agglo/reorder.py)")
    ap.add_argument("--force-threads", action="store_true",
                    help="use --threads even below the engine's one-thread size (agglo.engine.SERIAL_BELOW)")
    ap.add_argument("--repeat", type=int, default=1, help="rounds of (agglo, LAMMPS); medians of the ratios")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.repeat < 1:
        ap.error(f"--repeat {a.repeat}: must be >= 1")
    if a.sub_box is not None and not 0.0 < a.sub_box < 1.0:
        ap.error(f"--sub-box {a.sub_box}: must be in (0, 1)")
    if a.tile < 1:
        ap.error(f"--tile {a.tile}: must be >= 1")
    rounds = [one_round(a) for _ in range(a.repeat)]
    res = rounds[-1]
    if a.repeat > 1:
        keys = ("ratio_agglo_over_lammps", "ratio_agglo_over_lammps_best", "growth")
        res["rounds"] = [{k: r.get(k) for k in ("us_per_particle_step",) + keys} for r in rounds]
        res["medians"] = {k: statistics.median(v) for k in ("us_per_particle_step",) + keys
                          if (v := [r[k] for r in rounds if r.get(k) is not None])}
    report(a, res)


def one_round(a):
    import numba
    numba.set_num_threads(a.threads)
    if a.force_threads:
        import agglo.engine
        agglo.engine.SERIAL_BELOW = 0
    if a.first or a.sub_box or a.tile > 1:
        a.lammps = "off"                  # LAMMPS runs the scene file as it is
    a.scene = scene_file(a.scene)
    d = dict(np.load(a.scene))
    if a.first:
        for k in ("x", "v", "radius", "density"):
            d[k] = d[k][:a.first]
    if a.sub_box:
        d = sub_box(d, a.sub_box)
    if a.cell_order:
        d = cell_ordered(d)
    res = dict(scene=os.path.basename(a.scene), steps=a.steps, threads=a.threads, dt=1e-9,
               first=a.first, sub_box=a.sub_box, cell_order=a.cell_order, renumber=a.renumber)
    ag = time_agglo(d, a.steps, a.tile, renumber=a.renumber == "on")
    res.update(agglo=ag, us_per_particle_step=ag["us_per_particle_step"], contacts_end=ag["contacts_end"])
    if a.scale:
        reps = tiling(max(2, round(a.scale / len(d["radius"]))))
        res["scaled"] = time_agglo(d, a.scale_steps or a.steps, reps, renumber=a.renumber == "on")
        res["scaled"]["tiles"] = reps
        res["growth"] = res["scaled"]["us_per_particle_step"] / ag["us_per_particle_step"]
    res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    # LAMMPS on 1 .. threads MPI ranks; its best is the figure to beat (two ranks are not always faster)
    runs = {n: time_lammps(a.scene, a.steps, n) for n in range(1, a.threads + 1)} if a.lammps == "auto" else {}
    ok = {n: r for n, r in runs.items() if r and "seconds" in r}
    lm = runs.get(a.threads)
    res["lammps"] = lm
    res["lammps_by_ranks"] = runs
    if ok:
        best = min(ok, key=lambda n: ok[n]["us_per_particle_step"])
        res["lammps_best"] = dict(ok[best], ranks=best)
        res["ratio_agglo_over_lammps_best"] = ag["us_per_particle_step"] / ok[best]["us_per_particle_step"]
    if lm and "seconds" in lm:
        res["ratio_agglo_over_lammps"] = ag["us_per_particle_step"] / lm["us_per_particle_step"]
    return res


def report(a, res):
    ag, lm = res["agglo"], res["lammps"]
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{res['scene']}: {ag['N']} particles, {a.steps} steps, {a.threads} thread(s)")
    print(f"agglo   {ag['us_per_particle_step']:.4f} us/particle-step ({ag['seconds']:.2f} s wall, "
          f"{ag['cpu_us_per_particle_step']:.4f} us CPU of all threads), contacts at end "
          f"{ag['contacts_end']}, {ag['rebuilds']} list rebuilds, energy closure {ag['closure_error']:.1e}")
    print(f"memory  {ag['bytes_per_particle']:.0f} B/particle, {ag['bytes_per_listed_pair']:.0f} B/listed pair; "
          f"peak RSS {res['peak_rss_mb']:.0f} MB")
    if "scaled" in res:
        sc = res["scaled"]
        print(f"scaled  {sc['N']} particles ({'x'.join(map(str, sc['tiles']))} tiles), {sc['steps']} steps: {sc['us_per_particle_step']:.4f} us/particle-step "
              f"(x{res['growth']:.2f} per particle-step), contacts at end {sc['contacts_end']}")
    if a.lammps == "off":
        print("lammps  not run (--lammps off, or --first / --sub-box / --tile: LAMMPS runs the scene file as it is)")
    elif lm is None:
        print("lammps  not run (no lmp on PATH; apt-get install lammps)")
    elif "seconds" in lm:
        print(f"lammps  {lm['us_per_particle_step']:.4f} us/particle-step on {a.threads} rank(s) "
              f"({lm['seconds']:.2f} s), contacts at end {lm['contacts_end']}; "
              f"agglo/lammps = {res['ratio_agglo_over_lammps']:.2f}")
    else:
        print(f"lammps  failed: {lm['error']}")
    if "lammps_best" in res:
        b = res["lammps_best"]
        print(f"lammps best on up to {a.threads} core(s): {b['us_per_particle_step']:.4f} us/particle-step with "
              f"{b['ranks']} rank(s); agglo/lammps_best = {res['ratio_agglo_over_lammps_best']:.2f}")
    if "rounds" in res:
        for k, r in enumerate(res["rounds"]):
            fig = ", ".join(f"{n} {r[n]:.4g}" for n in r if r[n] is not None)
            print(f"round {k + 1}: {fig}")
        print("medians of " + str(len(res["rounds"])) + " rounds: "
              + ", ".join(f"{n} {v:.4g}" for n, v in res["medians"].items()))


if __name__ == "__main__":
    main()
