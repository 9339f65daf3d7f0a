"""The criterion's subcommands of ``agglo``: sweep, fit, criterion, criterion-report (registered by
:mod:`agglo.cli` through :func:`register`). Each handler imports what it needs inside itself."""
from __future__ import annotations

import json
import math

from agglo.cliargs import (add_material_flags, add_subcommands, materials_from_args, quantity, radius_or_wall, real_in,
                           whole)
from agglo.errors import InputError
from agglo.io import json_text


def cmd_sweep(a):
    from . import sweep
    pts = sweep.sample(a.n, a.seed, kind=a.kind)
    rows = sweep.run(pts, a.results, scheduler=a.scheduler, workers=a.workers, progress=not a.json)
    ok = sum(r["status"] == "ok" for r in rows)
    msg = dict(points=len(rows), ok=ok, refused=len(rows) - ok, results=a.results,
               wall_time_s=sum(r["wall_time_s"] for r in rows))
    print(json.dumps(msg) if a.json else f"{ok}/{len(rows)} points ok, results in {a.results}")


def cmd_fit(a):
    import os
    from .fit import run_fit
    from agglo.io import check_new_file
    out = a.out
    if os.path.exists(out):
        raise InputError(f"--out {out} already exists: agglo fit writes a new file only (the installed coefficients "
                         "are never overwritten; copy a refit over criteria/data/coefficients.json to use it)")
    check_new_file(out, "--out")        # (an empty path, a missing folder, a link: before the sweeps, not after)
    doc = run_fit(a.sweeps, a.n_fit, a.n_holdout, a.seed, a.scheduler, a.workers, out, progress=not a.json)
    if a.json:
        print(json_text(doc))
        return
    h = doc["holdout"]
    print(f"coefficients {({k: round(x, 5) for k, x in doc['coef'].items()})}")
    v = h["vcn"]["all"]
    print(f"held-out V_CN error: max {v['max_abs_rel_error']:.2%}, rms {v['rms_rel_error']:.2%} "
          f"over {v['n']} points; stick/rebound agreement {h['agreement']:.2%} over {h['impacts']} impacts")
    print(f"sweeps {doc['sweep_wall_time_s']:.0f} s; written {out}")


def cmd_criterion(a):
    import warnings
    from .formula import CriterionDomainWarning, outcome, pair_groups, parse_r2, vcn
    from agglo.errors import check_range
    from agglo.materials import RANGES, check_radius, check_speed
    m1, m2, mw = materials_from_args(a)
    r2 = parse_r2(a.r2)
    wall = not isinstance(r2, float) or math.isinf(r2)             # a flat wall or a fibre: --wall-* material
    check_radius("r1", a.r1)
    if not wall:
        check_radius("r2", r2)
    check_speed("vn", a.vn)
    check_range("vt", a.vt, 0.0, RANGES["speed"][1], False, False, unit="m/s",
                why="a tangential impact speed; above 1 km/s impacts are plastic")
    mat2 = mw if wall else m2
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always", CriterionDomainWarning)
        st, vno, vto = outcome(a.vn, a.vt, a.r1, r2, m1, mat2)
        g = pair_groups(a.r1, r2, m1, mat2)
        theta = math.degrees(math.atan2(a.vt, a.vn)) + 0.0 if a.vn > 0 else 90.0     # (+ 0.0: no -0 for vt = -0.0)
        v_cn = float(vcn(min(theta, 89.999), a.r1, r2, m1, mat2))
    d = dict(stick=bool(st), v_cn=v_cn, v_cn0=g["v_cn0"], theta_deg=theta,
             v_tmax=None if not math.isfinite(g["v_tmax"]) else g["v_tmax"],
             e_n=None if st else float(vno) / a.vn if a.vn > 0 else None,
             e_t=None if st or a.vt == 0 else float(vto) / a.vt,
             vt_out=float(vto),          # a stick on a wall or fibre rolls on at 5/7 of vt (criteria.kernel)
             warnings=[str(x.message) for x in w])
    if a.json:
        print(json_text(d))
        return
    print(f"{'stick' if st else 'rebound'}   V_CN(theta = {theta:.2f} deg) = {v_cn:.5g} m/s  (head-on V_CN0 = "
          f"{g['v_cn0']:.5g} m/s)")
    if not st:
        print(f"e_n = {d['e_n']:.4f}" + (f"   e_t = {d['e_t']:.4f}" if d["e_t"] is not None else ""))
    for x in d["warnings"]:
        print(f"warning: {x}")


def cmd_criterion_report(a):
    from agglo.io import check_new_or_own, folder_lock
    from . import report
    report.holdout_rows(a.sweeps)    # a bad --sweeps is refused before --out is made
    check_new_or_own(a.out)
    with folder_lock(a.out):
        vrows, sens, _, acc, orb = report.run(a.out, a.sweeps)
    print("V_CN against angle (DEM):")
    for r in vrows:
        print(f"  {r['case']:22s} V_CN0 = {r['v_cn0']:.4f} m/s, critical angle "
              f"{r['critical_angle_deg'] if r['critical_angle_deg'] is not None else '> 89'} deg, "
              f"V_CN(89) = {r['v_cn_89']:.4f}")
    print("sensitivity (V_CN at 0, 80, 88 deg):")
    for s in sens:
        print(f"  {s[0]:38s} {s[1]:.4f} {s[2]:.4f} {s[3]:.4f}")
    print("accuracy against cost (held-out DEM):")
    for n, rms, mx, cost in acc:
        print(f"  {n:42s} rms {rms:7.2%}  max {mx:7.2%}  {cost:.2e} s/eval")
    print(f"high-angle DEM boundary: V_T,max/V_orb = {orb['median']:.3f} (median; {orb['min']:.3f} .. "
          f"{orb['max']:.3f} over {orb['n']} held-out pair points)")
    print(f"written to {a.out}")


def _add_dask_args(p):
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=whole(0), help="local-cluster worker processes (default: all cores; 0 = no Dask)")
    p.add_argument("--json", action="store_true")


def _fill_sweep(sw):
    sw.add_argument("--kind", choices=("vcn", "impact"), default="vcn")
    sw.add_argument("--n", type=whole(1), default=100, help="number of random points")
    sw.add_argument("--seed", type=whole(0), default=1)
    sw.add_argument("--results", default="sweeps/sweep.jsonl",
                    help="results file (JSON lines; re-runs skip done points)")
    _add_dask_args(sw)
    sw.set_defaults(func=cmd_sweep)


def _fill_fit(f):
    f.add_argument("--sweeps", default="sweeps", help="folder for the sweep results (resumable)")
    f.add_argument("--n-fit", type=whole(10), default=400)
    f.add_argument("--n-holdout", type=whole(10), default=400)
    f.add_argument("--seed", type=whole(0), default=1)
    f.add_argument("--out", default="coefficients.json",
                   help="new coefficient file (default ./coefficients.json; an existing file is refused). To use "
                   "a refit, copy it over criteria/data/coefficients.json of the installed package")
    _add_dask_args(f)
    f.set_defaults(func=cmd_fit)


def _fill_criterion(cr):
    cr.add_argument("--vn", type=quantity("speed"), required=True, help="normal impact speed [m/s]")
    cr.add_argument("--vt", type=real_in("[0, 1000] m/s"), default=0.0,
                    help="tangential impact speed [m/s] (default 0: head-on)")
    cr.add_argument("--r1", type=quantity("radius"), default=2.5e-6, help="radius of particle 1 [m] (default 2.5e-6)")
    cr.add_argument("--r2", type=radius_or_wall, default=2.5e-6,
                    help="radius of particle 2 [m], 'wall' or 'fibre:RC' (a fibre of radius RC [m], impacts normal "
                         "to its axis; its material: the --wall-* flags) (default 2.5e-6)")
    add_material_flags(cr)
    cr.add_argument("--json", action="store_true")
    cr.set_defaults(func=cmd_criterion)


def _fill_criterion_report(rp):
    rp.add_argument("--out", default="criterion_report",
                    help="output folder (default ./criterion_report; the repository's docs/criterion is made with "
                         "--out docs/criterion)")
    rp.add_argument("--sweeps", help="folder of the held-out sweeps (default: the shipped ones)")
    rp.set_defaults(func=cmd_criterion_report)


SUBCOMMANDS = {
    "sweep": ("full-DEM sweep over the criterion's domain (Dask; resumable)", _fill_sweep),
    "fit": ("sweeps + fit of the generalized V_CN formula and restitution; validation", _fill_fit),
    "criterion": ("the fitted sticking criterion for one impact (microseconds)", _fill_criterion),
    "criterion-report": ("the seed's findings with our DEM, and criterion error vs cost", _fill_criterion_report),
}


def register(subparsers, only=None, arguments=True):
    """Add the criterion's subcommands (all, or the one named ``only``) to ``subparsers``."""
    add_subcommands(subparsers, SUBCOMMANDS, only, arguments)
