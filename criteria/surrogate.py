"""``agglo report surrogate``: the criterion collision model (criteria.collisions) against the full DEM
(agglo.run) on the fibre, plate and coagulation scenes, over an ensemble of seeds.

For each scene and seed both models run the same scene (sources draw particle n from a generator seeded
by (seed, source, n) in both models; the coagulation box's initial state is drawn here from the seed), and
each quantity is summarised over the seeds by its mean and standard error::

    mean = (1/n) sum_k q_k,     SE = s / sqrt(n),    s^2 = (1/(n-1)) sum_k (q_k - mean)^2

The two models agree on a quantity when their difference lies within AGREE_SIGMAS combined standard
errors (the difference of two independent means has the error sqrt(SE_c^2 + SE_d^2)), or below the
resolution REL_RESOLUTION of the DEM mean::

    |mean_c - mean_d| <= max(AGREE_SIGMAS * sqrt(SE_c^2 + SE_d^2), REL_RESOLUTION * |mean_d|)

The resolution floor matters only where both ensembles have no spread (a single layer of equal spheres
on a plate has the same height in every seed): a DEM deposit sits at its JKR equilibrium overlap, of the
order of 1e-4 .. 1e-3 of a radius, which the criterion model, placing spheres at touch, does not have.

Quantities (agglo.analysis): capture efficiency, deposit height and porosity for the deposition scenes;
for the coagulation box, at the same physical time, the number of agglomerates (single spheres included)
and the mean size (particles per agglomerate) of the agglomerates of two or more. The wall time of each
run is measured around the run alone (both models' kernels compiled or loaded beforehand by a short
warm-up run of the same scene).

Writes surrogate.md, surrogate.csv (one row per scene, quantity and model, with the verdict),
surrogate_runs.csv (one row per run: the per-seed values the summary comes from) and surrogate.png
(each quantity's deviation from the DEM mean, relative to it, with its error bar, against wall time).
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

SCENES = ("fibre", "plate", "coagulation")
MODELS = ("criterion", "dem")
AGREE_SIGMAS = 2.0
REL_RESOLUTION = 1e-3
QUANTITIES = {"fibre": ("capture_efficiency", "deposit_height_m", "porosity"),
              "plate": ("capture_efficiency", "deposit_height_m", "porosity"),
              "coagulation": ("agglomerates", "mean_agglomerate_size")}
DEFAULT_COUNT = {"fibre": 30, "plate": 20, "coagulation": 60}

# examples/plate_deposition.toml as a scene dictionary (the examples are not installed with the package)
PLATE = {
    "scene": {"name": "plate_deposition", "seed": 2},
    "domain": {"lo": [-30e-6, -1e-6, -15e-6], "hi": [30e-6, 25e-6, 15e-6], "periodic": [False, False, True],
               "outflow": True},
    "materials": [{"name": "particle"}, {"name": "steel", "E": 2e11, "nu": 0.29, "rho": 7800.0, "gamma": 0.03}],
    "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0], "material": "steel"}],
    "forces": {"gravity": [0.0, -9.81, 0.0]},
    "fluid": {"flow": "stagnation", "strain_rate": 2e4, "normal_axis": "y", "tangential_axis": "x",
              "wall_position": 0.0, "origin": 0.0},
    "sources": [{"region": {"lo": [-5e-6, 20e-6, -12e-6], "hi": [5e-6, 20e-6, 12e-6]}, "rate": 2e6, "count": 60,
                 "size": {"dist": "mono", "radius": 1e-6}, "velocity": "flow", "material": "particle"}],
    "stop": {"time": 4e-4, "injected": True},
}

# the coagulation box of examples/coagulation_box.toml with the default contact models (the ones the
# criterion was fitted against): reference spheres of 2.5 um at solid fraction 0.1, Gaussian velocities
# (sd 0.05 m/s per component, below the 0.115 m/s sticking speed), no net momentum
COAG_RADIUS, COAG_PHI, COAG_VSD, COAG_TIME = 2.5e-6, 0.1, 0.05, 1e-4


def coagulation_dict(seed, count):
    """A periodic box of ``count`` non-overlapping spheres drawn from ``seed`` (random sequential addition)."""
    r = COAG_RADIUS
    L = (count * 4.0 / 3.0 * math.pi * r ** 3 / COAG_PHI) ** (1.0 / 3.0)
    rng = np.random.default_rng([seed, 9013])
    x = np.zeros((0, 3))
    while len(x) < count:
        p = rng.uniform(0.0, L, 3)
        d = x - p
        d -= L * np.round(d / L)
        if not len(x) or (np.einsum("ij,ij->i", d, d).min() > (2.0 * r * 1.02) ** 2):
            x = np.vstack([x, p])
    v = rng.normal(0.0, COAG_VSD, (count, 3))
    v -= v.mean(0)
    return {"scene": {"name": "coagulation_box", "seed": int(seed)},
            "domain": {"lo": [0.0, 0.0, 0.0], "hi": [L, L, L], "periodic": [True, True, True]},
            "particles": [{"positions": x.tolist(), "velocity": v.tolist(), "radius": r}],
            "stop": {"time": COAG_TIME}}


def scene_dict(name, seed, count):
    """The scene dictionary of ``name`` for one seed with ``count`` particles (no outputs written)."""
    import copy
    if name == "fibre":
        import importlib.resources
        import tomllib
        d = tomllib.loads((importlib.resources.files("agglo") / "scenes" / "fibre_deposition.toml").read_text())
    elif name == "plate":
        d = copy.deepcopy(PLATE)
    else:
        d = coagulation_dict(seed, count)
    d["scene"]["seed"] = int(seed)
    for s in d.get("sources", []):
        s["count"] = int(count)
    d["output"] = {"vtk": False, "hdf5": False, "png": False, "every": 10 ** 9}
    return d


def scene_for(name, seed, count):
    from agglo.scene import Scene
    return Scene(scene_dict(name, seed, count), source=f"<surrogate {name} scene>")


def quantities(name, summary):
    """The compared quantities of one run's summary (None where agglo.analysis leaves one undefined)."""
    if name != "coagulation":
        return {q: summary.get(q) for q in QUANTITIES[name]}
    dist = {int(k): int(v) for k, v in summary["agglomerate_size_distribution"].items()}
    multi = {k: v for k, v in dist.items() if k >= 2}
    n_multi = sum(multi.values())
    return dict(agglomerates=float(sum(dist.values())),
                mean_agglomerate_size=sum(k * v for k, v in multi.items()) / n_multi if n_multi else None)


def warm_up(name, model):
    """Compile (or load from the cache) the kernels of ``name`` under ``model`` with a very short run."""
    import tempfile
    from agglo.errors import InputError
    from agglo.scene import Scene
    d = scene_dict(name, 0, 2 if name != "coagulation" else 4)
    d["stop"] = {"steps": 20}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            _run(Scene(d, source=f"<surrogate {name} scene>"), model, tmp)
        except InputError:
            pass                               # refused: said by the run itself


def _run(scene, model, out):
    if model == "dem":
        from agglo.run import Runner
        return Runner(scene, out, progress=False).run()
    from criteria.collisions import run
    return run(scene, out, progress=False)


def run_one(name, seed, count, model):
    """One run: a row with the scene, model, seed, status ('ran' or 'not available: <the refusal line>'),
    the quantities, the physical time reached and the wall time of the run."""
    import tempfile
    from agglo.errors import InputError
    row = dict(scene=name, model=model, seed=int(seed), count=int(count))
    sc = scene_for(name, seed, count)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        try:
            s = _run(sc, model, tmp)
        except InputError as e:
            return dict(row, status=f"not available: {e}", wall_time_s=None, time_s=None,
                        **{q: None for q in QUANTITIES[name]})
        wall = time.perf_counter() - t0
    return dict(row, status="ran", wall_time_s=wall, time_s=float(s["time_s"]), **quantities(name, s))


def mean_se(values):
    """Mean and standard error (s/sqrt(n), s with n - 1) of the defined values; SE NaN below 2 values."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if not len(v):
        return None, None, 0
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan, len(v)


def summarise(rows):
    """One row per scene, quantity and model: mean, SE, n, mean wall time; with the difference criterion -
    DEM, the combined error and the verdict ('agree', 'differ' or the reason it cannot be judged)."""
    out = []
    for name in dict.fromkeys(r["scene"] for r in rows):
        per = {m: [r for r in rows if r["scene"] == name and r["model"] == m] for m in MODELS}
        walls = {m: mean_se([r["wall_time_s"] for r in per[m]])[0] for m in MODELS}
        refused = {m: next((r["status"] for r in per[m] if r["status"] != "ran"), None) for m in MODELS}
        for q in QUANTITIES[name]:
            st = {m: mean_se([r[q] for r in per[m] if r["status"] == "ran"]) for m in MODELS}
            (mc, sc_, nc), (md, sd, nd) = st["criterion"], st["dem"]
            diff = comb = None
            if refused["criterion"] or refused["dem"]:
                verdict = refused["criterion"] or refused["dem"]
            elif mc is None or md is None:
                verdict = "not determined: undefined in every run of a model"
            elif nc < 2 or nd < 2:
                verdict = "not determined: fewer than 2 defined values in a model"
            else:
                diff, comb = mc - md, math.hypot(sc_, sd)
                verdict = "agree" if abs(diff) <= max(AGREE_SIGMAS * comb, REL_RESOLUTION * abs(md)) else "differ"
            for m in MODELS:
                mean, se, n = st[m]
                out.append(dict(scene=name, quantity=q, model=m, mean=mean, se=se, n=n, wall_time_s=walls[m],
                                difference=diff, combined_se=comb, verdict=verdict))
    return out


def ensemble(scenes, seeds, counts, progress=None):
    """Every scene in ``scenes`` with both models for seeds 1..seeds; ``counts`` maps a scene to its
    particle count. ``progress`` (a callable taking a line) is told of each run."""
    rows = []
    for name in scenes:
        for model in MODELS:
            warm_up(name, model)
        for seed in range(1, seeds + 1):
            for model in MODELS:
                r = run_one(name, seed, counts[name], model)
                rows.append(r)
                if progress:
                    progress(f"{name} seed {seed} {model}: " + (
                        ", ".join(f"{q} {_fmt(r[q])}" for q in QUANTITIES[name]) + f" ({r['wall_time_s']:.2f} s)"
                        if r["status"] == "ran" else r["status"]))
    return rows


def _fmt(x):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"


def _csv(path, rows, keys):
    with open(path, "w") as f:
        f.write(",".join(keys) + "\n")
        for r in rows:
            f.write(",".join(_cell(r.get(k)) for k in keys) + "\n")


def _cell(x):
    if x is None:
        return ""
    if isinstance(x, float):
        return repr(x)
    s = str(x)
    return '"' + s.replace('"', '""') + '"' if ("," in s or '"' in s) else s


RUN_KEYS = ("scene", "model", "seed", "count", "status", "time_s", "wall_time_s")
SUMMARY_KEYS = ("scene", "quantity", "model", "mean", "se", "n", "wall_time_s", "difference", "combined_se",
                "verdict")


def markdown(rows, summary, seeds):
    lines = ["# The criterion collision model against the full DEM", "",
             f"`agglo report surrogate`: seeds 1..{seeds} per scene, both models on the same scene and seed; "
             "mean +- standard error over the seeds (`surrogate_runs.csv` holds every run). The models agree on "
             f"a quantity when |criterion - DEM| <= {AGREE_SIGMAS:g} x the combined standard error "
             f"sqrt(SE_c^2 + SE_DEM^2) (or below {REL_RESOLUTION:g} of the DEM value, the order of a DEM deposit's JKR "
             "equilibrium overlap, where neither ensemble has a spread).", ""]
    for name in dict.fromkeys(r["scene"] for r in summary):
        cnt = next(r["count"] for r in rows if r["scene"] == name)
        t = [r["time_s"] for r in rows if r["scene"] == name and r["time_s"] is not None]
        lines += [f"## {name} ({cnt} particles" + (f", physical time {max(t):.3g} s" if t else "") + ")", "",
                  "| quantity | criterion | full DEM | difference | combined SE | verdict |", "|---|---|---|---|---|---|"]
        srows = [r for r in summary if r["scene"] == name]
        for q in QUANTITIES[name]:
            c = next(r for r in srows if r["quantity"] == q and r["model"] == "criterion")
            d = next(r for r in srows if r["quantity"] == q and r["model"] == "dem")
            lines.append(f"| {q} | {_pm(c)} | {_pm(d)} | {_fmt(c['difference'])} | {_fmt(c['combined_se'])} | "
                         f"{c['verdict']} |")
        wc, wd = (next(r["wall_time_s"] for r in srows if r["model"] == m) for m in MODELS)
        lines += ["", f"Wall time per run: criterion {_fmt(wc)} s, full DEM {_fmt(wd)} s"
                  + (f" (ratio {wd / wc:.0f})" if wc and wd else "") + ".", ""]
    return "\n".join(lines) + "\n"


def _pm(r):
    if r["mean"] is None:
        return "n/a"
    return f"{r['mean']:.4g} +- {_fmt(r['se'])} (n={r['n']})"


def plot(path, summary):
    """Each quantity's deviation from the DEM mean (relative to it) with its standard error, against the
    mean wall time per run; the DEM's own points sit at zero with their error bars."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(dict.fromkeys(r["scene"] for r in summary))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False)
    for ax, name in zip(axes[0], names):
        for k, q in enumerate(QUANTITIES[name]):
            d = next(r for r in summary if r["scene"] == name and r["quantity"] == q and r["model"] == "dem")
            c = next(r for r in summary if r["scene"] == name and r["quantity"] == q and r["model"] == "criterion")
            if d["mean"] in (None, 0.0) or d["wall_time_s"] is None:
                continue
            col = f"C{k}"
            ax.errorbar(d["wall_time_s"], 0.0, yerr=_nan0(d["se"]) / abs(d["mean"]), fmt="s", color=col, capsize=3)
            if c["mean"] is not None and c["wall_time_s"]:
                ax.errorbar(c["wall_time_s"], (c["mean"] - d["mean"]) / abs(d["mean"]),
                            yerr=_nan0(c["se"]) / abs(d["mean"]), fmt="o", color=col, capsize=3, label=q)
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.set_xscale("log")
        ax.set_title(f"{name} (o criterion, s full DEM)", fontsize=9)
        ax.set_xlabel("wall time per run (s)")
        ax.set_ylabel("(value - DEM mean) / DEM mean")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _nan0(x):
    return 0.0 if x is None or not math.isfinite(x) else x


def report(out, scenes=SCENES, seeds=3, counts=None, progress=None):
    """Run the ensemble and write the report into the folder ``out`` (which the caller has locked)."""
    counts = dict(DEFAULT_COUNT, **(counts or {}))
    rows = ensemble(scenes, seeds, counts, progress)
    summary = summarise(rows)
    keys = RUN_KEYS + tuple(dict.fromkeys(q for n in scenes for q in QUANTITIES[n]))
    _csv(os.path.join(out, "surrogate_runs.csv"), rows, keys)
    _csv(os.path.join(out, "surrogate.csv"), summary, SUMMARY_KEYS)
    with open(os.path.join(out, "surrogate.md"), "w") as f:
        f.write(markdown(rows, summary, seeds))
    plot(os.path.join(out, "surrogate.png"), summary)
    return rows, summary


COUNT_RANGE, SEED_RANGE = (2, 100000), (2, 100)


def check_options(out, seeds, scenes, counts):
    """Refuse bad options with one line (InputError) before anything is created; returns the scene tuple."""
    from agglo.errors import InputError
    from agglo.io import LOCK_NAME
    if not SEED_RANGE[0] <= seeds <= SEED_RANGE[1]:
        raise InputError(f"--seeds {seeds} must be in [{SEED_RANGE[0]}, {SEED_RANGE[1]}] (a standard error needs "
                         "2 seeds)")
    names = tuple(s.strip() for s in scenes.split(","))
    for k, s in enumerate(names):
        if s not in SCENES:
            raise InputError(f"--scenes: {s!r} is not a scene of the report ({', '.join(SCENES)})")
        if s in names[:k]:
            raise InputError(f"--scenes: {s!r} is given twice (as agglo study refuses an angle given twice)")
    for name, n in counts.items():
        if not COUNT_RANGE[0] <= n <= COUNT_RANGE[1]:
            raise InputError(f"--{name}-count {n} must be in [{COUNT_RANGE[0]}, {COUNT_RANGE[1]}] particles")
    if os.path.exists(out) and not os.path.isdir(out):
        raise InputError(f"--out {out} is a file, not a folder")
    if os.path.isdir(out) and os.listdir(out) and not os.path.exists(os.path.join(out, LOCK_NAME)):
        raise InputError(f"--out {out} holds files agglo did not write (no {LOCK_NAME}); choose a new or empty "
                         "folder: a report never writes among a user's files")
    return names


def cmd_surrogate(a):
    """``agglo report surrogate``: options checked, the folder locked, the ensemble run and written."""
    import sys
    from agglo.io import folder_lock
    counts = {n: getattr(a, f"{n}_count") for n in SCENES if getattr(a, f"{n}_count") is not None}
    seeds = a.seeds if a.seeds is not None else 3
    names = check_options(a.out, seeds, ",".join(SCENES) if a.scenes is None else a.scenes, counts)
    if a.quick:
        from agglo.errors import InputError
        raise InputError("--quick is an option of agglo report accuracy (the surrogate report's size is set by "
                         "--seeds and the --*-count options)")
    with folder_lock(a.out):
        report(a.out, names, seeds, counts, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(open(os.path.join(a.out, "surrogate.md")).read())
    print(f"written to {os.path.abspath(a.out)}")
