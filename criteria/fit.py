"""Fit the generalized criterion to full-DEM sweeps and validate it on held-out random collisions.

``agglo fit`` = four resumable sweeps (fit and held-out sets, critical velocities and single impacts; Dask),
then the least-squares fits (scipy), then the validation report:

1. V_CN boundary (c0, c_mu, c_e, c_a, b): minimise log(V_CN formula / V_CN DEM) over the fit set; V_CN0
   itself is exact (criteria.analytic) and not fitted.
2. Tangential restitution (k_r, k_mu, k_a): minimise e_t residuals over the fit set's rebounds (e_n has
   no free coefficient: e_dry sqrt(1 - 1/s)).
3. Validation on the held-out sets (other seeds, never seen by the fit): V_CN relative error (max, rms,
   by angle band) and stick/rebound agreement of single impacts with full DEM, excluding impacts within
   1 % of the formula's boundary along their own ray in (vn, vt).
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from . import sweep
from .kernel import C_B, C_C0, C_CA, C_CE, C_CMU, C_KA, C_KMU, C_KR, COEF_NAMES, decide, geometry, \
    prepare_groups, speeds, vcn_of

START = dict(c0=1.0, c_mu=0.1, c_e=0.1, c_a=0.0, b=0.0, k_r=2.0 / 7.0, k_mu=3.5, k_a=0.5)
BANDS = ((0, 45), (45, 75), (75, 85), (85, 89.01))


def coef_array(d):
    """Coefficients by name (dict) -> the kernel's array (order COEF_NAMES)."""
    return np.array([d[k] for k in COEF_NAMES], dtype=np.float64)


def geometries(points):
    """Per point: (material groups g, R, m*, L) -- criteria.kernel's material_groups and geometry."""
    from .formula import body2, groups_of
    from .kernel import G_RHO1, G_RHO2
    out = []
    for p in points:
        r2, m1, m2 = sweep.criterion_args(p)
        kind2, r2a = body2(r2)
        g = groups_of(m1, m2, kind2)
        out.append((g, kind2) + tuple(geometry(p["r1"], float(r2a), kind2, g[G_RHO1], g[G_RHO2])))
    return out


def predict_vcn(points, coef, geo=None):
    """V_CN of each sweep point by the kernel (criteria.kernel.speeds and vcn_of)."""
    geo = geometries(points) if geo is None else geo
    out = np.empty(len(points))
    for i, (p, (g, _, R, meff, L)) in enumerate(zip(points, geo)):
        prepare_groups(g, coef)
        v0, vtm = speeds(R, meff, L, g, coef)
        out[i] = vcn_of(math.radians(p["theta"]), v0, vtm, coef)
    return out


FIT_VCN = [C_C0, C_CMU, C_CE, C_CA, C_B]


def fit_vcn(rows, start=None):
    from scipy.optimize import least_squares
    geo = geometries(rows)
    dem = np.array([r["v_cn"] for r in rows])
    c0 = coef_array(start or START)

    def res(x):
        c = c0.copy()
        c[FIT_VCN] = x
        return np.log(predict_vcn(rows, c, geo) / dem)
    sol = least_squares(res, c0[FIT_VCN], bounds=([0.01, -1.0, -3, -2, -0.5], [100.0, 10.0, 3, 2, 2.0]))
    c = c0.copy()
    c[FIT_VCN] = sol.x
    return c


def _impact(r, g, R, meff, L, coef):
    th = math.radians(r["theta"])
    vn, vt = r["v"] * math.cos(th), r["v"] * math.sin(th)
    prepare_groups(g, coef)
    v0, vtm = speeds(R, meff, L, g, coef)
    return (vn, vt, v0, vtm) + tuple(decide(vn, vt, v0, vtm, g, coef))


def _restitution(rows, coef, geo):
    en, et = [], []
    for r, (g, _, R, meff, L) in zip(rows, geo):
        vn, vt, _, _, st, vno, vto = _impact(r, g, R, meff, L, coef)
        en.append(vno / vn if not st else 0.0)
        et.append(vto / vt if (not st and vt > 0) else np.nan)
    return np.array(en), np.array(et)


def fit_restitution(rows, coef):
    from scipy.optimize import least_squares
    reb = [r for r in rows if r.get("outcome") == "rebound"]
    obl = [r for r in reb if r["e_t"] is not None and r["theta"] > 1.0]
    geo = geometries(obl)
    et_dem = np.array([r["e_t"] for r in obl])

    c = coef.copy()

    def res_t(x):
        cc = c.copy()
        cc[[C_KR, C_KMU, C_KA]] = x
        return _restitution(obl, cc, geo)[1] - et_dem
    c[[C_KR, C_KMU, C_KA]] = least_squares(res_t, c[[C_KR, C_KMU, C_KA]],
                                           bounds=([0.0, 0.0, 0.0], [1.0, 20.0, 20.0])).x
    return c


def contact_size(rows):
    """a0/R of each point (the JKR contact radius against the effective radius)."""
    from agglo.contact.params import jkr_scales
    from .kernel import G_ESTAR, G_GAMMA
    return np.array([jkr_scales(R, g[G_ESTAR], g[G_GAMMA])[1] / R for g, _, R, _, _ in geometries(rows)])


def _band_stats(th, err):
    out = {}
    for lo, hi in BANDS:
        sel = (th >= lo) & (th < hi)
        if sel.any():
            out[f"{lo}-{hi:g}"] = dict(n=int(sel.sum()), max_abs=float(np.abs(err[sel]).max()),
                                       rms=float(np.sqrt(np.mean(err[sel] ** 2))))
    return out


def _vcn_stats(rows, err):
    th = np.array([r["theta"] for r in rows])
    return dict(n=len(rows), max_abs_rel_error=float(np.abs(err).max()) if len(rows) else None,
                rms_rel_error=float(np.sqrt(np.mean(err ** 2))) if len(rows) else None,
                by_angle=_band_stats(th, err))


def validate(vcn_rows, impact_rows, coef):
    """Held-out statistics (dict) and per-point V_CN errors: V_CN relative error overall, per family and per
    angle band, for the validity domain (a0/R <= A0_OVER_R_MAX; the error over every sampled point beside
    it); stick/rebound agreement of single impacts (excluding those within 1 % of the boundary along their
    own ray) per family; restitution errors (e_n, e_t against the DEM's) per angle band and family."""
    dem = np.array([r["v_cn"] for r in vcn_rows])
    err_all = predict_vcn(vcn_rows, coef) / dem - 1.0
    inside = contact_size(vcn_rows) <= sweep.A0_OVER_R_MAX
    rows = [r for r, k in zip(vcn_rows, inside) if k]
    err = err_all[inside]
    fams = sorted({sweep.family_of(r) for r in vcn_rows} | {sweep.family_of(r) for r in impact_rows})
    fam = np.array([sweep.family_of(r) for r in rows])
    vcn = dict(all=_vcn_stats(rows, err), all_sampled_n=len(err_all),
               all_sampled_max_abs_rel_error=float(np.abs(err_all).max()),
               by_family={f: _vcn_stats([r for r, k in zip(rows, fam == f) if k], err[fam == f]) for f in fams})
    geo = geometries(impact_rows)
    agree = {f: [0, 0, 0] for f in fams}           # agree, total, near-boundary excluded
    rest = []
    for r, (g, _, R, meff, L) in zip(impact_rows, geo):
        f = sweep.family_of(r)
        vn, vt, v0, vtm, st, vno, vto = _impact(r, g, R, meff, L, coef)
        if abs(vn / vcn_of(math.radians(r["theta"]), v0, vtm, coef) - 1.0) < 0.01:
            agree[f][2] += 1
            continue
        agree[f][1] += 1
        agree[f][0] += int(st == (r["outcome"] == "stick"))
        if not st and r["outcome"] == "rebound" and r["e_t"] is not None and vt > 0:
            rest.append((f, r["theta"], vno / vn - r["e_n"], vto / vt - r["e_t"]))
    rms = lambda x: float(np.sqrt(np.mean(np.square(x)))) if len(x) else None
    mx = lambda x: float(np.abs(x).max()) if len(x) else None

    def rest_stats(sel):
        sub = [x for x in rest if sel(x)]
        en, et = [x[2] for x in sub], [x[3] for x in sub]
        return dict(n=len(sub), e_n_rms=rms(en), e_n_max=mx(en), e_t_rms=rms(et), e_t_max=mx(et))
    # at grazing angles a pair's e_n (normal at the break over normal at touch) can exceed 1: the bond
    # turns tangential motion into separation while the line of centres rotates; the closed form does not
    # model that, hence the statistics by angle band
    restitution = {f"{lo}-{hi:g}": rest_stats(lambda x, lo=lo, hi=hi: lo <= x[1] < hi) for lo, hi in BANDS}
    restitution["all"] = rest_stats(lambda x: True)
    restitution_by_family = {f: rest_stats(lambda x, f=f: x[0] == f) for f in fams}
    total = sum(a[1] for a in agree.values())
    return dict(vcn=vcn, impacts=total, impacts_near_boundary_excluded=sum(a[2] for a in agree.values()),
                agreement=sum(a[0] for a in agree.values()) / max(total, 1),
                agreement_by_family={f: dict(n=a[1], agreement=a[0] / max(a[1], 1), near_excluded=a[2])
                                     for f, a in agree.items()},
                restitution_by_angle=restitution, restitution_by_family=restitution_by_family), err_all


def usable(rows):
    ok = [r for r in rows if r["status"] == "ok" and (r["kind"] != "vcn" or (r["v_cn"] and r["single_interval"]))]
    return ok, len(rows) - len(ok)


def run_fit(folder="sweeps", n_fit=300, n_holdout=300, seed=1, scheduler=None, workers=None,
            out=None, progress=True):
    """The whole pipeline; returns the coefficient document (also written to ``out``)."""
    from agglo.errors import InputError
    from agglo.io import write_json
    sweep.check_points(n_fit, "--n-fit", 10)       # (the CLI's least, agglo fit --help)
    sweep.check_points(n_holdout, "--n-holdout", 10)
    if os.path.lexists(folder) and not os.path.isdir(folder):
        raise InputError(f"--sweeps {folder}: not a folder (give the folder that holds, or will hold, the sweeps' "
                         "results files)")
    t0 = time.perf_counter()
    sets = {}
    for name, kind, n, s in (("fit_vcn", "vcn", n_fit, seed), ("fit_impact", "impact", n_fit, seed + 1),
                             ("holdout_vcn", "vcn", n_holdout, seed + 100),
                             ("holdout_impact", "impact", n_holdout, seed + 101)):
        pts = sweep.sample(n, s, kind=kind)
        rows = sweep.run(pts, os.path.join(folder, f"{name}.jsonl"), scheduler, workers, progress)
        sets[name] = usable(rows)
    doc = fit_document(sets, f"agglo fit --sweeps {folder} --n-fit {n_fit} --n-holdout {n_holdout} --seed {seed}",
                       time.perf_counter() - t0)
    if out:
        write_json(out, doc)
    return doc


def fit_document(sets, provenance, sweep_time=None):
    """Fit and validate on ``sets`` ({fit_vcn, fit_impact, holdout_vcn, holdout_impact: (rows, n excluded)})
    and return the coefficient document (data/coefficients.json)."""
    coef = fit_vcn(sets["fit_vcn"][0])
    coef = fit_restitution(sets["fit_impact"][0], coef)
    fit_stats, _ = validate(sets["fit_vcn"][0], sets["fit_impact"][0], coef)
    hold_stats, _ = validate(sets["holdout_vcn"][0], sets["holdout_impact"][0], coef)
    return dict(
        coef={k: float(v) for k, v in zip(COEF_NAMES, coef)},
        domain=dict(sweep.DOMAIN, wall=True, fibre=True, a0_over_R_max=sweep.A0_OVER_R_MAX,
                    families=sweep.FAMILIES, model="seed default: break at -delta_C, damping with m*, "
                    "sliding+rolling+twisting on; body 2 of its own material (family unlike)"),
        provenance=provenance, sweep_wall_time_s=sweep_time, excluded_points={k: v[1] for k, v in sets.items()},
        fit_set=fit_stats, holdout=hold_stats)
