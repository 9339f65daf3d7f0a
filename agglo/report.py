"""The user's three asks as reports: ``agglo report accuracy`` (error against run time) and
``agglo report stability`` (stiff and extreme cases); the third, leaving out what a scene does not need,
is measured by ``benchmarks/leave_out.py`` and tested in tests/test_reports.py.

accuracy -- for a ladder of time steps (steps per fastest contact period), each quantity's error against
a converged reference (Richardson extrapolation of the two finest steps, second order) with the wall time
of each run, and the observed order of convergence:
  * pair collisions: e_n and e_t of the reference pair head-on and oblique, a sphere on a wall, a small
    stiff pair, and the head-on V_CN;
  * the criterion: analytic formulas, the fitted formula and full DEM (from criteria.report);
  * a many-body scene: capture efficiency of a fibre-deposition slice against dt and run time (its error
    bar is the binomial standard error of the capture count).
Writes accuracy.md, accuracy.csv and accuracy.png (log-log: error against run time).

stability -- a grid of stiff and extreme cases (radius 10 nm to 1 mm, E 1 MPa to 1 TPa, speed 1e-4 to
100 m/s, angle to 89.9 deg, size ratio 1e-3, e0 0.01 to 1, gamma 0 and 10 J/m^2, a wall). Each case is run
at the automatic step and at half of it: ran or refused (and why), outcome, e_n, closure error, steps,
NaN/inf check, and whether the automatic step is inside its accuracy target (|delta e_n| <= 2e-3 between
the two steps, same outcome). Writes stability.md, stability.csv and stability.png.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

PAIR_CASES = [
    ("REF head-on, 0.3 m/s", dict(v=0.3, theta=0.0)),
    ("REF oblique 45 deg, 0.3 m/s", dict(v=0.3, theta=45.0)),
    ("2 um sphere on a wall, 60 deg, 0.5 m/s", dict(r1=2e-6, r2="wall", v=0.5, theta=60.0)),
    ("0.3 um pair, E = 100 GPa, 30 deg, 2 m/s", dict(r1=0.3e-6, r2=0.3e-6, v=2.0, theta=30.0, E=1e11)),
]
LADDER = [12, 25, 50, 100, 200, 400]
TARGET_EN = 2e-3


def _collide(steps, kw):
    import agglo
    kw = dict(kw)
    E = kw.pop("E", None)
    if E:
        kw["material"] = agglo.Material(E=E)
    t = time.perf_counter()
    r = agglo.collide(steps_per_period=steps, kernel="numba", **kw)
    return r, time.perf_counter() - t


def _order(vals):
    d1, d2 = abs(vals[-3] - vals[-2]), abs(vals[-2] - vals[-1])
    return math.log2(d1 / d2) if d1 > 0 and d2 > 0 else float("nan")


def pair_ladder(ladder=LADDER):
    rows = []
    for name, kw in PAIR_CASES:
        _collide(ladder[0], kw)                 # JIT compile / cache load, not timed
        runs = [_collide(n, kw) for n in ladder]
        for q in ("e_n", "e_t"):
            vals = [getattr(r, q) for r, _ in runs]
            if any(v is None for v in vals):
                continue
            ref = vals[-1] + (vals[-1] - vals[-2]) / 3.0          # Richardson, order 2
            for n, (r, t), v in zip(ladder, runs, vals):
                rows.append(dict(series=f"pair: {name}: {q}", steps_per_period=n, dt=r.dt, steps=r.steps,
                                 wall_time_s=t, value=v, error=abs(v - ref), observed_order=_order(vals),
                                 closure_error=r.energy["closure_error"]))
    # head-on V_CN
    from .critical import critical_velocity
    vc = []
    critical_velocity(theta=0.0, rtol=1e-2)
    for n in ladder[1:]:
        t = time.perf_counter()
        c = critical_velocity(theta=0.0, rtol=1e-5, steps_per_period=n)
        vc.append((n, c, time.perf_counter() - t))
    vals = [c.v_c for _, c, _ in vc]
    ref = vals[-1] + (vals[-1] - vals[-2]) / 3.0
    for n, c, t in vc:
        rows.append(dict(series="pair: REF head-on V_CN", steps_per_period=n, dt=c.dt_at_v_c, steps=None,
                         wall_time_s=t, value=c.v_c, error=abs(c.v_c / ref - 1), observed_order=_order(vals),
                         closure_error=None))
    return rows


def many_body_ladder(ladder=(8, 15, 30, 60), count=40):
    """Capture efficiency of a fibre-deposition slice (the demo scene, fewer particles) against dt."""
    import importlib.resources
    import tomllib
    from .run import Runner
    from .scene import Scene
    path = importlib.resources.files("agglo") / "scenes" / "fibre_deposition.toml"
    base = tomllib.loads(path.read_text())
    rows = []
    for n in ladder:
        d = dict(base)
        d["scene"] = dict(base["scene"], steps_per_period=n)
        d["sources"] = [dict(base["sources"][0], count=count)]
        d["output"] = dict(every=10 ** 9, vtk=False, hdf5=False, png=False)
        sc = Scene(d, str(path))
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            r = Runner(sc, tmp, progress=False)
            t = time.perf_counter()
            s = r.run()
            el = time.perf_counter() - t
        ce = s["capture_efficiency"]
        rows.append(dict(series="many-body: fibre capture efficiency", steps_per_period=n, dt=s["dt"],
                         steps=s["steps"], wall_time_s=el, value=ce,
                         error=math.sqrt(max(ce * (1 - ce), 1 / count) / count), observed_order=None,
                         closure_error=s["energy"]["closure_error"]))
    ref = rows[-1]["value"]
    for row in rows:
        row["difference_from_finest"] = abs(row["value"] - ref)
    return rows


def accuracy(out, quick=False):
    from .io import atomic_path, write_text
    os.makedirs(out, exist_ok=True)
    ladder = LADDER[:4] + [200] if quick else LADDER
    rows = pair_ladder(ladder)
    crit = []
    try:
        from criteria.analytic import DATA
        from criteria.report import accuracy_study
        for name, rms, mx, cost in accuracy_study(None, str(DATA / "sweeps")):
            crit.append(dict(series=f"criterion: {name}", wall_time_s=cost, error=rms, max_error=mx))
    except FileNotFoundError:
        pass
    mb = many_body_ladder(ladder=(10, 30) if quick else (8, 15, 30, 60), count=12 if quick else 40)
    md = ["## Pair collisions: error against run time", "",
          "| quantity | steps/period | dt (s) | steps | wall time (s) | value | error | observed order |",
          "|---|---|---|---|---|---|---|---|"]
    md += [f"| {r['series'][6:]} | {r['steps_per_period']} | {r['dt']:.3g} | {r['steps'] or ''} | "
           f"{r['wall_time_s']:.2e} | {r['value']:.6f} | {r['error']:.1e} | {r['observed_order']:.2f} |"
           for r in rows]
    md += ["", "## Criterion: V_CN error against evaluation time (held-out DEM)", "",
           "| method | time per evaluation (s) | rms error | max error |", "|---|---|---|---|"]
    md += [f"| {c['series'][11:]} | {c['wall_time_s']:.2e} | {c['error']:.2%} | {c['max_error']:.2%} |" for c in crit]
    md += ["", "## Many-body: capture efficiency of a fibre slice against time step", "",
           "| steps/period | dt (s) | steps | wall time (s) | capture efficiency | +- (binomial) | "
           "diff. from finest | energy closure |", "|---|---|---|---|---|---|---|---|"]
    md += [f"| {r['steps_per_period']} | {r['dt']:.3g} | {r['steps']} | {r['wall_time_s']:.1f} | {r['value']:.3f} | "
           f"{r['error']:.3f} | {r['difference_from_finest']:.3f} | {r['closure_error']:.1e} |" for r in mb]
    write_text(os.path.join(out, "accuracy.md"), "\n".join(md) + "\n")
    keys = ["series", "steps_per_period", "dt", "steps", "wall_time_s", "value", "error", "observed_order"]
    write_text(os.path.join(out, "accuracy.csv"), ",".join(keys) + "\n" + "".join(
        ",".join(str(r.get(k, "")) for k in keys) + "\n" for r in rows + mb + crit))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5))
    for s in dict.fromkeys(r["series"] for r in rows):
        pts = [(r["wall_time_s"], r["error"]) for r in rows if r["series"] == s and r["error"] > 0]
        if pts:
            ax.loglog(*zip(*pts), "o-", label=s[6:], ms=4)
    ax.loglog([r["wall_time_s"] for r in mb], [max(r["difference_from_finest"], 1e-4) for r in mb], "s--",
              label="many-body capture efficiency (|diff. from finest|)")
    for c in crit:
        ax.loglog(c["wall_time_s"], c["error"], "^", label=c["series"])
    ax.set_xlabel("wall time per result (s)")
    ax.set_ylabel("error (absolute for e_n, e_t, capture; relative for V_CN)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)
    ax.set_title("Error against run time")
    fig.tight_layout()
    with atomic_path(os.path.join(out, "accuracy.png")) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return rows, crit, mb


STABILITY_CASES = [
    ("r = 10 nm pair, 1 m/s", dict(r1=1e-8, r2=1e-8, v=1.0)),
    ("r = 10 nm pair, 100 m/s", dict(r1=1e-8, r2=1e-8, v=100.0)),
    ("r = 1 mm pair, 1e-4 m/s", dict(r1=1e-3, r2=1e-3, v=1e-4)),
    ("r = 1 mm pair, 100 m/s", dict(r1=1e-3, r2=1e-3, v=100.0)),
    ("E = 1 MPa, 0.1 m/s", dict(v=0.1, E=1e6)),
    ("E = 1 TPa, 10 m/s", dict(v=10.0, E=1e12)),
    ("E = 1 TPa, 1e-4 m/s", dict(v=1e-4, E=1e12)),
    ("v = 1e-4 m/s", dict(v=1e-4)),
    ("v = 100 m/s", dict(v=100.0)),
    ("theta = 89.9 deg, 1 m/s", dict(v=1.0, theta=89.9)),
    ("size ratio 1e-3 (2.5 um / 2.5 nm)", dict(r1=2.5e-6, r2=2.5e-9, v=0.5)),
    ("size ratio 1e-3, 100 m/s", dict(r1=2.5e-6, r2=2.5e-9, v=100.0)),
    ("e0 = 0.01", dict(v=0.5, e0=0.01)),
    ("e0 = 1 (no damping)", dict(v=0.5, e0=1.0)),
    ("gamma = 0 (Hertz)", dict(v=0.5, gamma=0.0)),
    ("gamma = 10 J/m^2", dict(v=1.0, gamma=10.0)),
    ("wall, 89.9 deg, 100 m/s", dict(r2="wall", v=100.0, theta=89.9)),
    ("wall, E = 1 TPa, 1 m/s", dict(r2="wall", v=1.0, E=1e12)),
]


def stability(out):
    import agglo
    from .io import atomic_path, write_text
    os.makedirs(out, exist_ok=True)
    rows = []
    for name, kw in STABILITY_CASES:
        kw = dict(kw)
        mat = {k: kw.pop(k) for k in ("E", "e0", "gamma") if k in kw}
        if mat:
            kw["material"] = agglo.Material(**mat)
        row = dict(case=name)
        try:
            t = time.perf_counter()
            a = agglo.collide(kernel="numba", **kw)
            row["wall_time_s"] = time.perf_counter() - t
            b = agglo.collide(steps_per_period=200, kernel="numba", **kw)
            d = a.to_dict()
            finite = bool(np.all(np.isfinite(np.asarray(d["v_post"], float))) and np.isfinite(a.e_n)
                          and np.isfinite(a.energy["closure_error"]))
            row.update(status="ran", outcome=a.outcome, proved=a.proved, e_n=a.e_n, steps=a.steps, dt=a.dt,
                       closure_error=a.energy["closure_error"], finite=finite,
                       delta_e_n=abs(a.e_n - b.e_n), same_outcome=a.outcome == b.outcome,
                       within_target=bool(a.outcome == b.outcome and abs(a.e_n - b.e_n) <= TARGET_EN))
        except agglo.InputError as e:
            row.update(status="refused", reason=str(e), finite=True)
        rows.append(row)
    md = ["| case | ran/refused | outcome | e_n | closure error | steps | NaN/inf | auto step within target "
          "(|de_n| vs half step) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] == "ran":
            md.append(f"| {r['case']} | ran | {r['outcome']}{'' if r['proved'] else ' (unproved)'} | {r['e_n']:.4f} | "
                      f"{r['closure_error']:.1e} | {r['steps']} | {'none' if r['finite'] else 'YES'} | "
                      f"{'yes' if r['within_target'] else 'NO'} ({r['delta_e_n']:.1e}) |")
        else:
            md.append(f"| {r['case']} | refused: {r['reason']} | | | | | none | |")
    write_text(os.path.join(out, "stability.md"), "\n".join(md) + "\n")
    keys = ["case", "status", "outcome", "e_n", "closure_error", "steps", "finite", "delta_e_n", "within_target",
            "reason"]
    write_text(os.path.join(out, "stability.csv"), ",".join(keys) + "\n" + "".join(
        ",".join(str(r.get(k, "")).replace(",", ";") for k in keys) + "\n" for r in rows))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5))
    ran = [r for r in rows if r["status"] == "ran"]
    ax.scatter([r["steps"] for r in ran], [max(abs(r["closure_error"]), 1e-17) for r in ran],
               c=["g" if r["within_target"] else "r" for r in ran])
    for r in ran:
        ax.annotate(r["case"], (r["steps"], max(abs(r["closure_error"]), 1e-17)), fontsize=6)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("steps")
    ax.set_ylabel("|energy closure error| / KE0")
    ax.set_title(f"Stiff and extreme cases: {len(ran)} ran (green: inside the accuracy target), "
                 f"{len(rows) - len(ran)} refused")
    fig.tight_layout()
    with atomic_path(os.path.join(out, "stability.png")) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return rows
