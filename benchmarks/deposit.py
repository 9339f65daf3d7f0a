"""Deposit benchmark: the loaded state of a real deposit, run by agglo's full DEM and by LAMMPS in one invocation.

    python benchmarks/deposit.py --steps 2000 --threads 2 [--lammps auto|off] [--renumber on|off] [--json]

The state (``benchmarks/data/deposit_fibre.npz``, made by ``benchmarks/data/gen_deposit.py`` with its
provenance in ``deposit_fibre.json``): the demo's fibre (r = 5 um, along z, periodic 40 um slice) after
60000 injected ash particles of examples/fibre_loading.toml, the deposited ones (several thousand, at rest,
touching the fibre and each other where they stuck). The scene is that of fibre_loading.toml with these
particles as initial particles, no sources, the full DEM (``collisions = "dem"``, every contact law on,
``break_at = "pulloff_force"`` as LAMMPS breaks), the cross flow with its drag on, dt from the contact
physics, ``stop.steps = --steps``. agglo runs it in this process (kernels warmed first; on 1 .. --threads
threads; on more than one the engine may fall back to fewer when they do not pay, agglo/threads.py, and
the thread counts it used are printed); LAMMPS runs ``agglo export lammps`` of the same scene on 1 ..
--threads MPI ranks (``Loop time`` summed over the deck's runs). Prints both, and the ratios.

The ``lmp`` used: the one beside this Python (``pip install lammps mpich``: LAMMPS 22 Jul 2025), else the
one on PATH. LAMMPS 29 Sep 2021 (Debian) refuses adhesive walls (its JKR wall returns NaN), so with it the
fibre is made non-adhesive (gamma = 0, Hertz) for both codes, which is printed.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
STATE = os.path.join(HERE, "data", "deposit_fibre.npz")
sys.path.insert(0, HERE)
from coag import mpi_launcher  # noqa: E402
from coupling.lammps import lammps_version  # noqa: E402

SCENE = """[scene]
name = "deposit_fibre"
seed = 1
[domain]
lo = [-160e-6, -100e-6, 0.0]
hi = [100e-6, 100e-6, 40e-6]
periodic = [false, false, true]
[models]
break_at = "pulloff_force"
[[materials]]
name = "ash"
E = 1e10
gamma = 0.015
[[materials]]
name = "fibre"
E = 1e10
gamma = {fibre_gamma}
[[walls]]
type = "cylinder"
point = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]
radius = 5e-6
material = "fibre"
[fluid]
flow = "cylinder"
velocity = 1.0
radius = 5e-6
center = [0.0, 0.0]
[[particles]]
file = "{state}"
material = "ash"
[output]
every = 1000000000
vtk = false
hdf5 = false
png = false
[stop]
steps = {steps}
"""


def find_lmp():
    here = os.path.join(os.path.dirname(sys.executable), "lmp")
    return here if os.path.exists(here) else shutil.which("lmp")


def time_agglo(scene_path, steps, threads, renumber):
    import numba
    from agglo.scene import Scene
    sc = Scene.load(scene_path)
    s, _ = sc.build()
    s.run(5)                                  # compile or load the kernel
    out = {}
    for t in range(1, threads + 1):
        numba.set_num_threads(t)
        s, _ = sc.build()
        s.renumber = renumber
        s.run(1)
        w, c = time.perf_counter(), time.process_time()
        s.run(steps)
        w, c = time.perf_counter() - w, time.process_time() - c
        N = int(s.alive.sum())
        out[t] = dict(N=N, seconds=w, cpu_seconds=c, us_per_particle_step=w / steps / N * 1e6,
                      contacts_end=s.contacts(), rebuilds=s.rebuilds, dt=s.dt,
                      thread_cost_us={k: v * 1e6 for k, v in s.threads.cost.items()},
                      thread_count_at_end=s.threads.current)
    return out


def time_lammps(lmp, gen, scene_path, steps, ranks, tmp):
    d = os.path.join(tmp, "lmp")
    if not os.path.isdir(d):
        p = subprocess.run([sys.executable, "-m", "agglo", "export", "lammps", scene_path, "--out", d,
                            "--lammps-version", gen[0]],
                           capture_output=True, text=True)
        if p.returncode:
            return dict(error=(p.stdout + p.stderr)[-600:])
    cmd = [lmp, "-in", "in.agglo", "-log", "none"]
    if ranks > 1:
        cmd = mpi_launcher(lmp) + ["-np", str(ranks)] + cmd
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=d)
    loops = [float(x) for x in re.findall(r"Loop time of ([0-9.eE+-]+) on", p.stdout)]
    if p.returncode or not loops:
        return dict(error=(p.stdout + p.stderr)[-600:])
    n = int(re.search(r"(\d+) atoms", p.stdout).group(1))
    return dict(seconds=sum(loops), us_per_particle_step=sum(loops) / steps / n * 1e6, N=n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--lammps", choices=("auto", "off"), default="auto")
    ap.add_argument("--renumber", choices=("on", "off"), default="on",
                    help="renumbering in cell order at list builds after the scene's first one (agglo/reorder.py)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if not os.path.exists(STATE):
        sys.exit(f"deposit.py: no {STATE}; make it with python3 benchmarks/data/gen_deposit.py")
    import numba
    a.threads = min(a.threads, numba.config.NUMBA_NUM_THREADS)
    lmp = find_lmp() if a.lammps == "auto" else None
    gen = lammps_version(lmp) if lmp else None            # (generation, banner date)
    lmp = lmp if gen else None
    fibre_gamma = 0.0 if gen and gen[0] == "2021" else 0.015
    res = dict(steps=a.steps, threads=a.threads, lammps=lmp, lammps_version=gen, fibre_gamma=fibre_gamma,
               renumber=a.renumber, state=json.load(open(STATE[:-4] + ".json")))
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "deposit_fibre.toml")
        with open(scene, "w") as f:
            f.write(SCENE.format(state=STATE, steps=a.steps, fibre_gamma=fibre_gamma))
        res["agglo"] = time_agglo(scene, a.steps, a.threads, a.renumber == "on")
        if lmp:
            res["lammps_by_ranks"] = {n: time_lammps(lmp, gen, scene, a.steps, n, tmp) for n in range(1, a.threads + 1)}
    ag1 = res["agglo"][1]
    if a.json:
        print(json.dumps(res, indent=2))
        return
    print(f"deposit_fibre: {ag1['N']} particles on the fibre (fibre gamma {fibre_gamma}), {a.steps} steps of "
          f"dt {ag1['dt']:.3g} s")
    for t, r in res["agglo"].items():
        print(f"agglo  {t} thread(s): {r['us_per_particle_step']:.4f} us/particle-step ({r['seconds']:.2f} s wall, "
              f"{r['cpu_seconds']:.2f} s CPU), contacts at end {r['contacts_end']}, {r['rebuilds']} list builds, "
              f"thread counts timed {r['thread_cost_us']} us/particle-step, on {r['thread_count_at_end']} at the end")
    for n, r in (res.get("lammps_by_ranks") or {}).items():
        if "error" in r:
            print(f"lammps {n} rank(s): failed: {r['error']}")
            continue
        ag = res["agglo"].get(n)
        ratio = f"; agglo/lammps = {ag['us_per_particle_step'] / r['us_per_particle_step']:.2f}" if ag else ""
        print(f"lammps {n} rank(s) ({gen[1]}): {r['us_per_particle_step']:.4f} us/particle-step "
              f"({r['seconds']:.2f} s){ratio}")
    if not lmp:
        print("lammps not run (no lmp beside this Python or on PATH)")


if __name__ == "__main__":
    main()
