"""A scene as a LAMMPS run (``pair_style granular``), for runs that outgrow one machine:
``agglo export lammps SCENE --out DIR [--lammps-version 2021|2025]`` writes ``DIR/scene.data`` (atoms and
velocities), ``DIR/in.agglo`` (the deck) and ``DIR/agglo_export.json`` (what ``agglo import lammps`` needs).
Run it in DIR with ``lmp -in in.agglo`` or ``mpiexec -n N lmp -in in.agglo``; the deck is the same for any
rank count. Two LAMMPS generations are targeted (the installed ``lmp`` is detected by its banner):

- ``2021``: LAMMPS 29 Sep 2021 (Debian 12's ``lammps``), before the granular refactor;
- ``2025``: LAMMPS 22 Jul 2025 (the ``lammps`` package on PyPI; any release from 2023 on), which refuses
  ``damping tsuji`` and ``coeff_restitution`` with a cohesive normal model (JKR).

Atom types: one per (material, size class) (:func:`size_classes`): a material's radii, initial particles
and every source particle's drawn size, binned log-spaced so a class spans r_max/r_min <= CLASS_RATIO = 1.08
(at most MAX_CLASSES = 24 per material, wider bins beyond, and MAX_TYPES = 30 in all; a material with
at most that many distinct radii: one type each);
the class radius r_c is its members' geometric mean. ``agglo_export.json`` carries ``type_material`` and
``type_radius`` (type t at [t - 1]); ``agglo import lammps`` maps types back to materials with it. LAMMPS
takes one coefficient set per type pair, so this is how per-contact sizes reach its constants: with one type
for a log-normal material, every pair was matched at the mean radius, and the 2025 damper
(eta ~ m* a against agglo's sqrt(m* a)) damped a sphere of radius r by (r/r_mean)^(11/6) of agglo's on a wall.

Contact model, per type pair ``pair_coeff i j`` (constants at the two class radii)::

    jkr E X nu gamma  damping D  tangential mindlin NULL 1.0 mu  rolling sds k_R gamma_R xi/R*
    twisting marshall

Damping (agglo: ``eta_N = alpha(e0) sqrt(m k_N)``, ``k_N = 4/3 E* a``, Tsuji et al. 1992 / Marshall 2009):
- 2021: ``damping tsuji`` with X = e0 is the same law (eta = alpha(e0) sqrt(m* k_N), LAMMPS 2021
  pair_granular.cpp). For ``damping_mass = "particle"`` (eta sqrt 2 larger) X is the e' with
  alpha(e') = sqrt(2) alpha(e0) (the polynomial inverted by bisection): exact as well.
- 2025: ``damping viscoelastic`` (eta = X m* a, the closest form LAMMPS allows with JKR) with
  ``X = alpha_eff sqrt(4/3 E* / (m* a_ref))``, so both laws give the same eta at
  ``a_ref = max(a0, 0.7 a_H(V))``: a0 the JKR zero-load radius, a_H the Hertz maximum contact radius at the
  scene's impact speed V (:func:`impact_speed`), both for the type pair's class radii; the
  0.7 is fitted on the reference pair (head-on e_n equal at 0.5-2 m/s for a_ref/a_H = 0.67-0.77).
  Walls, and sphere pairs in a scene with walls, are matched at a0 (V = 0): a deposit is decided by the
  slow (re-)impacts near the sticking speed; fast impacts are then damped more than in agglo (e_n 0.04
  lower at 1 m/s for 1 um on steel and for 0.8 um ash pairs; matched at the fibre scene's 2U instead, an ash
  pair rebounded at 0.3 m/s with e_n 0.42 against agglo's 0.32; the fibre scene's capture did not depend on
  it: 47 and 46 of 120 in LAMMPS (with the old source-seed lattice), 69 in agglo; after the fix 72
  against 80, docs/reports/lammps_fibre.txt).
  Elsewhere eta_LAMMPS/eta_agglo = sqrt(m* a/(m*_ref a_ref)): measured head-on e_n of the reference pair,
  each at its own V, within 0.024 of agglo's (tests/test_lammps.py prints the table); a scene with a wide
  spread of impact speeds is damped too much above V and too little below.
- damping "none": ``jkr E 0 nu gamma damping viscoelastic`` (eta = 0) in both generations (2021 refuses
  ``damping viscoelastic 0.0``: the coefficient belongs to ``jkr``); sliding "none": a zero
  ``linear_history`` spring.
- walls: ``fix wall/gran`` (planes along x, y, z) or ``fix wall/gran/region`` (tilted planes, cylinders; in
  2025 it loses JKR's hysteresis, see :func:`wall_lines`: exported with a WARNING first among the differences,
  not refused, since the deck runs and everything else in it holds; the fibre's sticking speed is then
  0.185-0.20 m/s against agglo's 0.25-0.30; with ``[models] region_walls = "lammps2025"`` agglo mirrors it,
  breaking those walls' bonds at zero overlap, and the deck states the match instead), one fix per wall
  and type (group ``t{type}``, which source particles join when typed; the one fix ``wall{k}`` on ``all`` when there is one type), each with the
  type's material against the wall's, matched at the class radius. LAMMPS 2021's JKR wall returns NaN
  at the first touch (one sphere at 1 m/s on a plane), so adhesive walls are refused for 2021.
The tangential and rolling dampers of LAMMPS are x_gamma times the normal one, as agglo's eta_T = eta_N.

Other differences, stated in the deck and in the report (DESIGN.md section 10): break point (LAMMPS breaks
at the force minimum, delta = -0.4807 delta_C; agglo's default is -delta_C), rolling stiffness (one
constant per type pair at a0; agglo's k_R = 4 F_C (a/a0)^1.5), sizes within a class (constants at r_c, not
at r: the 2025 damper's eta within about 7 % of agglo's at a0 on a wall, :func:`size_classes`), torque arm
(R_i - delta/2 in LAMMPS; agglo's on the contact plane, the same for equal spheres), mixing of unlike
materials.

Scene physics in LAMMPS commands (no Python in the loop):
- gravity: ``fix gravity``;
- Stokes drag with Cunningham slip (agglo.fluid) in the analytic flows (uniform, shear, stagnation,
  cylinder): ``fix addforce`` of atom-style variables F = 6 pi mu r (u(x) - v) f(Re)/C_c(r). LAMMPS
  evaluates it with the half-step velocity of its velocity Verlet (agglo: the same explicit form);
  gridded flows are refused;
- Brownian force: ``fix addforce`` of ``sqrt(2 k T zeta/dt) normal(0,1,seed)`` per component (the same
  variance as agglo's; another random stream, and per-rank streams, so runs agree in distribution only).
  ``fix langevin`` is not used: its damping would act on top of the drag and it has no per-atom size
  dependence of the friction;
- sources: agglo's sizes (particle k of source s from a generator seeded by (seed, s, k)) at agglo's check
  steps (agglo.run.CHECK), placed by ``create_atoms random 1 SEED REGION overlap D maxtry 50`` (SEED hashed
  from (seed, source, particle): consecutive seeds put LAMMPS's first draws on a lattice): LAMMPS's
  own uniform draw in the source region, redrawn up to 50 times while a centre lies within D = r + r_max
  (agglo redraws up to 50 times while the spheres overlap; placing agglo's first draw unchecked put
  spheres into each other in the plate scene, and the JKR repulsion shot them out at up to 11 m/s);
  velocity the flow's at the drawn point (``velocity set v_ux v_uy v_uz``) or the source's; positions
  agree in distribution, not one by one. ``overlap`` takes one distance, so with several size classes
  (2025) the newcomer is created at r + r_min and tested per type group (``delete_atoms overlap``
  r + r_max,t), redrawn in an input-script loop (:func:`_run_lines`); 2021 keeps the one distance r + r_max
  (stated);
- outflow: ``boundary f`` on non-periodic axes drops leaving atoms (``thermo_modify lost ignore`` after the
  last ``thermo_style``, which would reset it); ``outflow = false``: ``boundary m`` (the box follows them);
- stop: ``stop.time``/``stop.steps`` set the step count. ``stop.settled``/``stop.injected`` (no particle
  outside a wall-bonded agglomerate) need the contact graph, which LAMMPS's input language cannot walk:
  the deck runs the full step count (stated).

MPI: ``comm_modify vel yes`` (the dampers need ghost velocities), ``neighbor SKIN bin`` with SKIN above the
largest JKR break gap plus margin, and ``neigh_modify every 1 delay 0 check yes``: a list is rebuilt as soon
as an atom moved SKIN/2, so a pair bonded at a rebuild (gap <= break gap < SKIN) is listed on every rank
that holds either atom, ghost or owned, and its contact history travels with it.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess

import numpy as np

from agglo.errors import InputError
from agglo.walls import lammps_region_wall

GENERATIONS = {"2021": "LAMMPS 29 Sep 2021 (before the granular refactor)",
               "2025": "LAMMPS 22 Jul 2025 (granular sub-model classes; any release from 2023 on)"}
DUMP = "dump.agglo"
DATA = "scene.data"       # the deck's atoms at step 0 (read_data)
META = "agglo_export.json"
RAN = "agglo_deck_ran.txt"      # the deck writes its id here when LAMMPS starts it (agglo import lammps checks it)
DUMP_COLUMNS = "id type radius mass x y z vx vy vz omegax omegay omegaz"


def lammps_version(lmp="lmp"):
    """(generation, banner date) of an ``lmp`` executable, from its ``-h`` banner; None if absent."""
    path = shutil.which(lmp)
    if path is None:
        return None
    try:
        out = subprocess.run([path, "-h"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    m = re.search(r"(\d+ \w+ (\d{4}))", out)
    if not m:
        return None
    return ("2021" if int(m.group(2)) < 2023 else "2025"), m.group(1)


def alpha_inverse(target):
    """e' in (0, 1] with alpha(e') = target (alpha of agglo.contact.damping, decreasing on (0, 1)); None
    if target exceeds alpha(0+)."""
    from agglo.contact.damping import alpha_of_e
    lo, hi = 1e-9, 1.0
    if target > alpha_of_e(lo):
        return None
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if alpha_of_e(mid) > target else (lo, mid)
    return 0.5 * (lo + hi)


def pair_values(mi, ri, mj, rj):
    """agglo's effective pair values (R*, m*, E*, G*, gamma, e0, mu, xi_crit; agglo.materials.effective_pair) of
    a sphere of radius ri of material mi and one of radius rj (math.inf: a wall) of mj."""
    from agglo.materials import effective_pair
    v = lambda m: [m.E, m.nu, m.rho, m.gamma, m.e0, m.mu, m.xi_crit]
    return effective_pair(ri, *v(mi), rj, *v(mj))


def pair_material(mi, mj):
    """The material whose like-with-like mixing gives agglo's pair of mi and mj: E = 2 (1 - nu_i^2) E*, nu of mi,
    gamma, e0, mu, xi_crit the pair's (geometric means). Written as explicit ``pair_coeff i j`` (LAMMPS 2021's
    own mixing of unlike JKR types puts G* into the Poisson slot and the run blows up: a 1 um sphere at 0.2 m/s
    onto a 1 mm one left at 1700 m/s) and as a wall's one coefficient set (fix wall/gran applies it to both
    bodies). G* then follows LAMMPS's rule from E and nu_i (stated)."""
    _, _, E, _, gam, e0, mu, xi = pair_values(mi, 1.0, mj, 1.0)
    return mi.with_(E=2 * (1 - mi.nu ** 2) * E, gamma=gam, e0=e0, mu=mu, xi_crit=xi)


def _rolling_constants(pair):
    """(k_R/R* [N/m], gamma_R [N s/m], xi_crit/R*) at a = a0 for the pair values ``pair`` (pair_values)."""
    from agglo.contact.damping import alpha_of_e
    from agglo.contact.params import jkr_scales
    R, meff, E, _, gam, e0, _, xi = pair
    FC, a0, _ = jkr_scales(R, E, gam)
    kN = 4.0 / 3.0 * E * a0             # agglo's rolling damper is eta_N = alpha sqrt(m* k_N), here at a0
    return 4.0 * FC / R, alpha_of_e(e0) * math.sqrt(meff * kN), xi / R


CLASS_RATIO = 1.08   # widest r_max/r_min within one size class (atom type)
MAX_CLASSES = 24     # size classes per material (bins wider than CLASS_RATIO beyond)
MAX_TYPES = 30       # LAMMPS allows 32 groups: "all", "new" and one per type for the per-type wall fixes


def size_classes(radii, max_classes):
    """Size classes of one material's radii: (class radii, class index of each radius). At most
    ``max_classes`` distinct radii: each its own class (exact). Otherwise log-spaced bins between the smallest
    and largest radius, as many as keep r_max/r_min of a bin at or below CLASS_RATIO (at most
    ``max_classes``: then each spans (r_max/r_min)^(1/max_classes) of the whole), empty bins dropped; a
    class's radius is the geometric mean of its members. A member of radius r then gets the constants of
    the class radius r_c, r/r_c within a factor CLASS_RATIO (about 1.04 for a member at a full bin's edge
    when r_c is near its middle): the 2025 damper's eta_LAMMPS/eta_agglo = sqrt(m* a/(m*_c a_c)) =
    (r/r_c)^(11/6) for a wall contact at a0 (m* = m ~ r^3, a0 ~ r^(2/3)), about 7 % there (the rolling
    damper, agglo's eta_N at a0, alike; LAMMPS's rolling stiffness column 4 F_C/R* = 12 pi gamma has no size
    in it; the rolling limit xi_crit/R* scales as r_c/r)."""
    radii = np.asarray(radii, float)
    u = np.unique(radii)
    if len(u) <= max_classes:
        return u, np.searchsorted(u, radii)
    lo, hi = math.log(u[0]), math.log(u[-1])
    n = min(max_classes, int(math.ceil((hi - lo) / math.log(CLASS_RATIO) - 1e-9)))
    b = np.minimum(((np.log(radii) - lo) / (hi - lo) * n).astype(int), n - 1)
    used = np.unique(b)
    idx = np.searchsorted(used, b)
    rc = np.array([math.exp(np.log(radii[idx == k]).mean()) for k in range(len(used))])
    return rc, idx


A_FRACTION = 0.7   # a_ref = max(a0, A_FRACTION a_H(V)); fitted on the REF pair at 0.2-2 m/s (e_n within 0.02)


def reference_radius(R, meff, E, gam, V):
    """The contact radius at which the 2025 viscoelastic damper is matched to agglo's: the larger of the JKR
    zero-load radius a0 and A_FRACTION times the Hertz maximum contact radius at impact speed V,
    a_H = sqrt(R delta_max), delta_max = (15 m* V^2 / (16 E* R^0.5))^(2/5) (Johnson 1985, section 11.4)."""
    from agglo.contact.params import jkr_scales
    a0 = jkr_scales(R, E, gam)[1]
    dmax = (15.0 * meff * V * V / (16.0 * E * math.sqrt(R))) ** 0.4
    return max(a0, A_FRACTION * math.sqrt(R * dmax))


def impact_speed(scene):
    """The scene's characteristic particle speed U: the fastest particle, source velocity, or flow speed at the
    domain's corners and centre (at least 0.005 m/s). Two spheres meet at up to 2U, a sphere and a wall at U."""
    V = [0.005] + [float(np.linalg.norm(p["v"], axis=1).max()) for p in scene.particles if len(p["v"])]
    V += [float(np.linalg.norm(s["velocity"])) for s in scene.sources if not isinstance(s["velocity"], str)]
    if scene.flow is not None and scene.flow != "grid":
        from agglo.fluid import FLOWS
        lo, hi = np.asarray(scene.lo, float), np.asarray(scene.hi, float)
        u = np.zeros(3)
        for c in [lo + (hi - lo) * np.array([i, j, k]) for i in (0, 1) for j in (0, 1) for k in (0, 1)] + \
                [(lo + hi) / 2]:
            FLOWS[scene.flow](c, np.asarray(scene.flow_params, float), np.zeros((2, 2, 2, 3)), u)
            V.append(float(np.linalg.norm(u)))
    return max(V)


def _damping(m, scene, pair, gen, V):
    """(second jkr coefficient, damping phrase) for one material; refuses what LAMMPS cannot take."""
    from agglo.contact.damping import effective_alpha
    if scene.sel["damping"] == "none" or m.e0 >= 1.0:
        return 0.0, "damping viscoelastic"
    alpha = effective_alpha(m.e0, scene.damping_mass)
    if gen == "2021":
        e = m.e0 if scene.damping_mass == "effective" else alpha_inverse(alpha)
        if e is None:
            raise InputError(f"models.damping_mass = \"particle\" with e0 = {m.e0:g}: sqrt(2) alpha(e0) = "
                             f"{alpha:.4g} exceeds alpha(0) = 1.2728, which LAMMPS's tsuji law cannot reach; "
                             "use damping_mass = \"effective\" or a larger e0")
        return e, "damping tsuji"
    R, meff, E, _, gam, _, _, _ = pair
    a = reference_radius(R, meff, E, gam, V)
    return alpha * math.sqrt(4.0 / 3.0 * E / (meff * a)), "damping viscoelastic"


def _model(m, scene, pair, gen, V):
    """The granular model phrase of material m (pair_material for unlike bodies) whose damping and rolling
    constants are set for the pair values ``pair`` (pair_values) at impact speed V."""
    x, damp = _damping(m, scene, pair, gen, V)
    sel = scene.sel
    # sliding "none": a zero linear_history spring (linear_nohistory with rolling and twisting off leaves
    # LAMMPS 2021 with no history and it stops with "Neighbor history overflow")
    tang = f"tangential mindlin NULL 1.0 {m.mu:.17g}" if sel["sliding"] != "none" else \
        "tangential linear_history 0.0 0.0 0.0"
    if sel["rolling"] != "none":
        kr, gr, mr = _rolling_constants(pair)
        roll = f"rolling sds {kr:.17g} {gr:.17g} {mr:.17g}"
    else:
        roll = "rolling none"
    twist = "twisting marshall" if sel["twisting"] != "none" else "twisting none"
    return f"jkr {m.E:.17g} {x:.17g} {m.nu:.17g} {m.gamma:.17g} {damp} {tang} {roll} {twist}"


def wall_lines(k, w, models):
    """A wall row (agglo.walls layout: kind, point, normal/axis, radius) as LAMMPS commands, one fix per
    (group, contact model) of ``models`` (one per atom type, each with its own constants; a single entry is
    written as the one fix ``wall{k}``, else ``wall{k}_{group}``). A plane along x, y or z is
    ``fix wall/gran ... {x,y,z}plane`` (particles on the normal's side): LAMMPS 2025's
    ``fix wall/gran/region`` loses JKR's hysteresis (it lets go of the sphere where the surfaces part, not
    at the pull-off distance: with damping off a 1 um sphere leaves the plate's steel at 0.3 m/s with e_n 1.000, against 0.959 from fix wall/gran and from agglo at the same break point;
    benchmarks/lammps_wall_impacts.py, tests/test_lammps.py). The reason, in LAMMPS's source: the region fix
    searches contacts within radius + pulloff_distance(radius, 0), and the JKR pull-off distance of
    R* = r*0/(r+0) = 0 is 0. So only the walls fix wall/gran cannot place (tilted planes, cylinders; its
    zcylinder holds spheres inside) use a region (the rule: :func:`agglo.walls.lammps_region_wall`, which the
    scene key ``[models] region_walls = "lammps2025"`` shares to mirror the region walls in agglo). Returns
    (lines, True if a region wall)."""
    kind, p, n, R = int(w[0]), w[1:4], w[4:7], w[7]
    ax = int(np.argmax(np.abs(n)))
    fid = (lambda g: f"wall{k}") if len(models) == 1 else (lambda g: f"wall{k}_{g}")
    if not lammps_region_wall(w):
        lo, hi = (f"{p[ax]:.17g}", "NULL") if n[ax] > 0 else ("NULL", f"{p[ax]:.17g}")
        return [f"fix             {fid(g)} {g} wall/gran granular {m} {'xyz'[ax]}plane {lo} {hi}"
                for g, m in models], False
    if kind == 0:
        reg = f"region wall{k} plane {p[0]:.17g} {p[1]:.17g} {p[2]:.17g} {n[0]:.17g} {n[1]:.17g} {n[2]:.17g}"
    else:
        if abs(abs(n[ax]) - 1) > 1e-12:
            raise InputError(f"walls: cylinder axis {n.tolist()} is not along x, y or z; LAMMPS regions need that")
        c = [p[i] for i in range(3) if i != ax]
        reg = f"region wall{k} cylinder {'xyz'[ax]} {c[0]:.17g} {c[1]:.17g} {R:.17g} INF INF side out"
    return [reg] + [f"fix             {fid(g)} {g} wall/gran/region granular {m} region wall{k}"
                    for g, m in models], True


def flow_expressions(flow, fp):
    """The flow velocity (ux, uy, uz) as LAMMPS atom-style formulas of x, y, z (agglo.fluid's flows)."""
    g = lambda v: f"{float(v):.17g}"
    X = "xyz"
    if flow == "uniform":
        return [g(fp[0]), g(fp[1]), g(fp[2])]
    if flow == "shear":
        u = ["0", "0", "0"]
        u[int(fp[2])] = f"{g(fp[0])}*{X[int(fp[1])]}"
        return u
    if flow == "stagnation":
        u = ["0", "0", "0"]
        n, t = int(fp[1]), int(fp[2])
        u[n] = f"-{g(fp[0])}*({X[n]}-({g(fp[3])}))"
        u[t] = f"{g(fp[0])}*({X[t]}-({g(fp[4])}))"
        return u
    if flow == "cylinder":
        U, R2 = g(fp[0]), g(fp[1] ** 2)
        # zero inside the cylinder; the added (r2 <= Rc^2) keeps the division finite there
        k = f"(v_cyl_r2>{R2})*{R2}/(v_cyl_r2^2+(v_cyl_r2<={R2}))"
        return [f"(v_cyl_r2>{R2})*{U}*(1-{k}*(v_cyl_X^2-v_cyl_Y^2))", f"-{U}*2*{k}*v_cyl_X*v_cyl_Y", "0"]
    raise InputError(f"fluid.flow = {flow!r}: LAMMPS has no gridded flow field; the analytic flows "
                     "(uniform, shear, stagnation, cylinder) export, a grid does not (run it in agglo)")


def source_draw(scene, s, k):
    """(x, v, r, material) of particle k of source s: the draws of agglo's run loop (generator seeded by
    (seed, s, k): the size, then the first position; the velocity is the flow's there)."""
    from agglo.scene import draw_radius
    src = scene.sources[s]
    rng = np.random.default_rng([scene.seed, s, k])
    r = draw_radius(src["size"], rng)
    x = src["lo"] + rng.uniform(size=3) * (src["hi"] - src["lo"])
    if isinstance(src["velocity"], str):
        u = np.zeros(3)
        if scene.flow:
            from agglo.fluid import FLOWS
            FLOWS[scene.flow](x, np.asarray(scene.flow_params, float), np.zeros((2, 2, 2, 3)), u)
    else:
        u = np.asarray(src["velocity"], float)
    return x, u, r, src["mat"]


def _insertions(scene, dt, steps):
    """{step: [(x, v, r, mat, s, k)]}: particle k of source s enters at the first check step (agglo.run.CHECK)
    at or after start + k/rate, as in agglo's run loop."""
    from agglo.run import CHECK
    out = {}
    for s, src in enumerate(scene.sources):
        for k in range(src["count"]):
            t = src["start"] + k / src["rate"]
            st = 0 if t <= 1e-15 else int(math.ceil((t - 1e-15) / dt / CHECK)) * CHECK
            if st <= steps:
                out.setdefault(st, []).append(source_draw(scene, s, k) + (s, k))
    return out


def _fluid_lines(scene, dt):
    mu, mfp, rho_g, T = scene.gas
    c = ["# Stokes drag with Cunningham slip (agglo.fluid): F = 6 pi mu r (u(x) - v) f(Re) / C_c,",
         "#   C_c = 1 + Kn (1.257 + 0.4 exp(-1.1/Kn)), Kn = lambda/r; per atom, every step (fix addforce)"]
    if scene.flow == "cylinder":
        fp = scene.flow_params
        c += [f"variable        cyl_X atom x-({fp[2]:.17g})", f"variable        cyl_Y atom y-({fp[3]:.17g})",
              "variable        cyl_r2 atom v_cyl_X^2+v_cyl_Y^2"]
    u = flow_expressions(scene.flow, scene.flow_params)
    c += [f"variable        u{a} atom {e}" for a, e in zip("xyz", u)]
    cc = f"1+({mfp:.17g}/c_rad)*(1.257+0.4*exp(-1.1*c_rad/{mfp:.17g}))" if mfp > 0 else "1"
    c += ["compute         rad all property/atom radius   # LAMMPS 2021 variables have no 'radius' keyword",
          f"variable        cc atom {cc}", f"variable        zeta atom 6*PI*{mu:.17g}*c_rad/v_cc"]
    fre = ""
    if scene.finite_re:
        c += [f"variable        re atom 2*c_rad*{rho_g:.17g}*sqrt((v_ux-vx)^2+(v_uy-vy)^2+(v_uz-vz)^2)/{mu:.17g}",
              "variable        fre atom 1+0.15*v_re^0.687   # Schiller & Naumann 1933"]
        fre = "*v_fre"
    c += [f"variable        fd{a} atom v_zeta{fre}*(v_u{a}-v{a})" for a in "xyz"]
    c.append("fix             drag all addforce v_fdx v_fdy v_fdz")
    if scene.brownian:
        from agglo.fluid import K_B
        c += ["# Brownian force: each component sqrt(2 k T zeta/dt) N(0,1), a new deviate every step",
              f"variable        bsig atom sqrt(2*{K_B:.17g}*{T:.17g}*v_zeta/{dt:.17g})"]
        c += [f"variable        fb{a} atom v_bsig*normal(0,1,{1000 * (scene.seed + 1) + k + 1})"
              for k, a in enumerate("xyz")]
        c.append("fix             brown all addforce v_fbx v_fby v_fbz")
    return c


def export(scene, out, version=None):
    """Write scene.data, in.agglo and agglo_export.json for ``scene`` (an :class:`agglo.scene.Scene`) for
    LAMMPS generation ``version`` ("2021" or "2025"; None: the installed ``lmp``'s, else 2025). Returns the
    report (lines). Nothing is written when the scene is refused."""
    if version is None:
        found = lammps_version()
        version, how = (found[0], f"detected: lmp {found[1]}") if found else ("2025", "no lmp found; default")
    else:
        how = "--lammps-version"
    if version not in GENERATIONS:
        raise InputError(f"--lammps-version {version!r}: choose 2021 or 2025")
    parts = [p for p in scene.particles]
    x = np.concatenate([p["x"] for p in parts]) if parts else np.zeros((0, 3))
    v = np.concatenate([p["v"] for p in parts]) if parts else np.zeros((0, 3))
    r = np.concatenate([p["r"] for p in parts]) if parts else np.zeros(0)
    rho = np.concatenate([p["rho"] for p in parts]) if parts else np.zeros(0)
    typ = np.concatenate([np.full(len(p["r"]), p["mat"] + 1) for p in parts]).astype(int) if parts \
        else np.zeros(0, int)
    dt = scene.dt or scene.choose_dt()
    steps = scene.stop_steps or int(math.ceil(scene.stop_time / dt))
    if scene.stop_time is not None:
        steps = min(steps, int(math.ceil(scene.stop_time / dt)))
    if scene.flow is not None:
        flow_expressions(scene.flow, scene.flow_params)          # refuses a grid before anything is written
    ins = _insertions(scene, dt, steps)
    if not parts and not ins:
        raise InputError(f"scene {scene.name}: nothing to export (no particles, and no source particle enters "
                         f"within {steps} steps)")
    src = [d for st in sorted(ins) for d in ins[st]]
    all_r = np.concatenate([r, [d[2] for d in src]])
    # atom types: one per (material, size class) of the particles' radii, initial and source ones
    all_mat = np.concatenate([typ - 1, [d[3] for d in src]]).astype(int)
    present = sorted(set(all_mat.tolist()))
    per_material = max(1, min(MAX_CLASSES, MAX_TYPES // len(present)))
    all_type = np.zeros(len(all_r), int)
    types = []                                   # types[t - 1] = (material index, class radius)
    for m in present:
        sel = all_mat == m
        rc, idx = size_classes(all_r[sel], per_material)
        all_type[sel] = len(types) + 1 + idx
        types += [(m, float(x)) for x in rc]
    T = len(types)
    if T > MAX_TYPES:
        raise InputError(f"materials: {len(present)} particle materials need {T} atom types with a group "
                         f"each, more than LAMMPS's 32 groups allow (at most {MAX_TYPES} particle materials)")
    typ = all_type[:len(r)]
    # the largest radius of each type among the initial particles (the sources' overlap test adds theirs)
    type_rmax = {int(t): float(r[typ == t].max()) for t in np.unique(typ)}
    src_type = {(d[4], d[5]): int(t) for d, t in zip(src, all_type[len(r):])}
    if version == "2021" and any(scene.materials[k].gamma > 0 for k in scene.wall_mats):
        raise InputError("walls with adhesion (gamma > 0) on LAMMPS 2021: its fix wall/gran jkr returns NaN at "
                         "the first touch (one sphere at 1 m/s on a plane; tests/test_lammps.py); export for "
                         "the current LAMMPS (--lammps-version 2025) or give the wall material gamma = 0")
    # walls: matched at a0 (V = 0), the slow re-impacts near the sticking speed that decide a deposit; sphere
    # pairs likewise in a scene with walls (a deposit: 0.8 um ash pairs matched at the fibre scene's 2U = 1.97 m/s
    # rebound with e_n 0.42 at 0.3 m/s against agglo's 0.32, at a0 0.30), else at their largest relative
    # speed 2U (free agglomeration, COAG2K)
    U = impact_speed(scene)
    V = 0.0 if len(scene.walls) else 2 * U
    mats = scene.materials

    def model(mi, ri, mj, rj, V):          # constants of a sphere of (mi, ri) with one of (mj, rj; inf: a wall)
        return _model(mats[mi] if mi == mj else pair_material(mats[mi], mats[mj]), scene,
                      pair_values(mats[mi], ri, mats[mj], rj), version, V)
    models = {(i, j): model(*types[i], *types[j], V) for i in range(T) for j in range(i, T)}
    # one fix per wall and type (group t{type}; the group "all" when there is one type)
    groups = ["all"] if T == 1 else [f"t{t + 1}" for t in range(T)]
    wall_models = [[(g, model(m, rc, scene.wall_mats[k], math.inf, 0.0)) for g, (m, rc) in zip(groups, types)]
                   for k in range(len(scene.walls))]

    lost, differ = [], []
    if version == "2025" and scene.sel["damping"] != "none":
        differ.append("damping (LAMMPS 2025 refuses tsuji with JKR): viscoelastic eta = X m* a with X chosen so "
                      "eta equals agglo's alpha sqrt(m* 4/3 E* a) at a = a_ref = max(a0, 0.7 a_Hertz(V)) of each "
                      f"type pair's class radii (and each type's against a wall), impact speed V = {V:.3g} m/s "
                      "(walls, and pairs in a scene with walls: V = 0, a_ref = a0, the sticking regime that decides "
                      "a deposit); eta_LAMMPS/eta_agglo = sqrt(m* a/(m*_ref a_ref)) elsewhere (head-on e_n within "
                      "0.03 at V on the reference pair; too much damping above V, too little below)")
    if version == "2021" and scene.damping_mass == "particle" and scene.sel["damping"] != "none":
        differ.append("damping mass \"particle\": written as tsuji with e' where alpha(e') = sqrt(2) alpha(e0) "
                      "(the same eta)")
    if version == "2025" and scene.damping_mass == "particle" and scene.sel["damping"] != "none":
        differ.append("damping mass \"particle\": folded into X (sqrt 2)")
    if scene.break_at == "overlap":
        differ.append("break point: LAMMPS breaks at the force minimum (delta = -0.4807 delta_C); this scene "
                      "breaks at -delta_C, so LAMMPS's spheres let go sooner and stick less (head-on V_CN of 1 um "
                      "on steel: 0.246 m/s against 0.298; set [models] break_at = \"pulloff_force\" to match)")
    if T > len(present):
        differ.append(f"sizes: {T} atom types for {len(present)} particle material(s), one per size class (log-spaced, "
                      f"r_max/r_min <= {CLASS_RATIO} in a class); each type pair's damping and rolling constants, and "
                      "each type's wall constants, are agglo's at the class radii (geometric mean of the members): "
                      "a sphere of radius r in a class of radius r_c gets them at r_c")
    if scene.sel["rolling"] != "none":
        differ.append("rolling stiffness: LAMMPS takes one constant per type pair, written at a = a0 of the type "
                      "pair's (class) radii; agglo uses k_R = 4 F_C (a/a0)^1.5 per contact")
    differ.append("torque arm: LAMMPS R_i - delta/2, agglo the distance to the contact plane (the same for "
                  "equal spheres)")
    if len(present) > 1:
        differ.append("unlike materials: explicit pair_coeff i j with agglo's E*, gamma, e0, mu, xi_crit (G* from "
                      "LAMMPS's rule); damping and rolling constants at the two types' class radii")
    if len(scene.walls):
        differ.append("walls: LAMMPS applies one coefficient set to both bodies; one fix per wall and atom type, "
                      "written so E*, gamma, e0, mu and xi_crit equal agglo's particle-wall pair for the type's "
                      "material (G* follows LAMMPS's rule)")
    region_walls = [k for k, w in enumerate(np.asarray(scene.walls, float).reshape(-1, 8))
                    if lammps_region_wall(w) and scene.materials[scene.wall_mats[k]].gamma > 0]
    if version == "2025" and region_walls and scene.region_walls == "lammps2025":
        differ.insert(0, f"wall(s) {region_walls} (tilted plane or cylinder): fix wall/gran/region, which in LAMMPS "
                      "2025 lets the sphere go at zero overlap (no JKR neck, no hysteresis: it searches contacts "
                      "within r + pulloff_distance(r, 0) = r); this scene's [models] region_walls = \"lammps2025\" "
                      "makes agglo break these walls' bonds at zero overlap too (matched)")
    elif version == "2025" and region_walls:
        differ.insert(0, f"WARNING: wall(s) {region_walls} (tilted plane or cylinder) need fix wall/gran/region, which "
                      "in LAMMPS 2025 loses JKR's hysteresis (it searches contacts within r + pulloff_distance(r, 0) "
                      "= r: the sphere is let go where the surfaces part, not at the pull-off distance). Measured on the fibre scene's cylinder (0.8 um ash head-on, break "
                      "at F_min): undamped e_n 1.004 against agglo's 0.954 at 0.3 m/s; damped, LAMMPS rebounds at "
                      "0.20-0.25 m/s (e_n 0.16-0.35) where agglo sticks (sticking speed 0.185-0.20 m/s against "
                      "0.25-0.30): spheres near the sticking speed rebound from such walls in LAMMPS and stick in agglo "
                      "(no LAMMPS setting keeps it; axis-aligned planes use fix wall/gran, which does; set [models] "
                      "region_walls = \"lammps2025\" for agglo to break these walls at zero overlap too)")
    if scene.flow is not None:
        differ.append("drag: evaluated with LAMMPS's half-step velocity each step (explicit)")
    if scene.brownian:
        differ.append("Brownian force: LAMMPS's random streams (per rank): the same variance, other deviates")
    if scene.sources:
        differ.append(f"{len(scene.sources)} source(s): agglo's sizes and entry steps; positions are LAMMPS's own "
                      "uniform draws in the region (create_atoms random, redrawn up to 50 times while within " + (
                          "r + r_max,t of a type-t centre, r_max,t that type's largest radius: delete_atoms "
                          "overlap per type group in an input loop; at most 8 % beyond agglo's r + r_j"
                          if T > 1 and version == "2025" else "r + r_max of a centre" + (": with a size spread more than agglo's r + r_j, so fewer "
                                                          "close pairs" if T > 1 else "")) +
                      "; agglo redraws overlapping spheres, 50 tries): " +
                      ("other points" if T > 1 and version == "2021" else "the same distribution, other points") + "; "
                      "a particle that finds no room is dropped by LAMMPS, delayed to the next check by agglo" + (
                          "; LAMMPS 2021 has no overlap check in create_atoms: agglo's first draw is placed and "
                          "dropped at once (delete_atoms overlap) if it overlaps" if version == "2021" else ""))
    if scene.outflow and not scene.periodic.all():
        differ.append("outflow: LAMMPS drops a leaving atom at its next neighbour rebuild, agglo at the next "
                      "check (every 200 steps)")
    if scene.stop_settled or scene.stop_injected:
        lost.append("stop.settled / stop.injected (needs the contact graph; the deck runs the full step "
                    f"count, {steps} steps)")

    from agglo.io import folder_lock, write_json, write_text
    lo, hi = np.asarray(scene.lo, float), np.asarray(scene.hi, float)
    data = [f"agglo scene {scene.name}", "", f"{len(r)} atoms", f"{T + 1} atom types", ""]
    data += [f"{lo[k]:.17g} {hi[k]:.17g} {a}lo {a}hi" for k, a in enumerate("xyz")]
    if len(r):
        data += ["", "Atoms # sphere", ""]
        data += [f"{i + 1} {typ[i]} {2 * r[i]:.17g} {rho[i]:.17g} {x[i, 0]:.17g} {x[i, 1]:.17g} {x[i, 2]:.17g}"
                 for i in range(len(r))]
        data += ["", "Velocities", ""]
        data += [f"{i + 1} {v[i, 0]:.17g} {v[i, 1]:.17g} {v[i, 2]:.17g} 0 0 0" for i in range(len(r))]

    c = ["# in.agglo -- written by 'agglo export lammps' from scene " + scene.name,
         f"# for {GENERATIONS[version]} ({how}).",
         "# Run in this folder: lmp -in in.agglo   or   mpiexec -n N lmp -in in.agglo (the same deck)",
         "# Differences from agglo's model for this scene:"] + [f"#   - {d}" for d in differ]
    c += ["# Not exported (LAMMPS cannot take them):"] + ([f"#   - {d}" for d in lost] or ["#   - none"])
    bnd = " ".join("p" if p else ("f" if scene.outflow else "m") for p in scene.periodic)
    skin = max(0.2 * float(all_r.max()), 10 * _break_gap(scene, float(all_r.max())))
    # neighbour and sort bins: LAMMPS's default (half the neighbour cutoff) overflows its bin count in a
    # large, dilute box; at most 1e6 bins
    binsize = max(0.5 * (2 * float(all_r.max()) + skin), float(np.prod(hi - lo) / 1e6) ** (1 / 3))
    c += ["", "units           si", "atom_style      sphere", f"atom_modify     map array sort 1000 {binsize:.6g}",
          f"boundary        {bnd}" + ("   # f: atoms leaving are dropped (outflow)" if "f" in bnd else
                                      "   # m: the box follows the atoms (outflow = false)" if "m" in bnd else ""),
          "# ghost atoms carry velocities: the normal, tangential and rolling dampers need them",
          "comm_modify     vel yes",
          "read_data       scene.data", ""]
    names = {k: n for n, k in scene.mat_index.items()}
    c += ["# atom types: (material, size class radius): " + ", ".join(
        f"{t + 1} = ({names[m]}, {rc:.4g} m)" for t, (m, rc) in enumerate(types)) + f"; {T + 1}: a new source particle"]
    if T > 1:
        c += ["# one group per type, for the per-type wall fixes and the sources' overlap test (source particles",
              "# join theirs when typed)"]
        c += [f"group           {g} type {t + 1}" for t, g in enumerate(groups)]
    c += ["",
          "pair_style      granular"]
    for (i, j), mdl in models.items():
        c.append(f"pair_coeff      {i + 1} {j + 1} {mdl}" +
                 ("   # agglo's mixing (pair_material)" if types[i][0] != types[j][0] else ""))
    # type T + 1: a source particle for one command (it takes its class's type before the next step)
    c += [f"pair_coeff      {i + 1} {T + 1} {models[0, 0]}" for i in range(T + 1)]
    c += ["",
          "# Neighbours (MPI-safe for bonded JKR pairs): LAMMPS lists a pair while its gap < SKIN and rebuilds",
          "# as soon as any atom moved SKIN/2 (every 1 delay 0 check yes). A pair bonded at a rebuild has a gap",
          f"# below the JKR break gap ({_break_gap(scene, float(all_r.max())):.3g} m for the largest, most adhesive",
          f"# pair), and SKIN = {skin:.3g} m is at least ten times that: every bonded pair stays listed, with its",
          "# history, on the rank that owns it and as a ghost on its neighbours, through every rebuild.",
          f"neighbor        {skin:.17g} bin", f"neigh_modify    delay 0 every 1 check yes one 2000 page 100000 binsize {binsize:.6g}", ""]
    for k, w in enumerate(np.asarray(scene.walls, float).reshape(-1, 8)):
        c += wall_lines(k, w, wall_models[k])[0]
    if scene.gravity is not None:
        g = np.asarray(scene.gravity, float)
        gm = float(np.linalg.norm(g))
        if gm > 0:
            c.append(f"fix             grav all gravity {gm:.17g} vector {g[0]/gm:.17g} {g[1]/gm:.17g} {g[2]/gm:.17g}")
    if scene.flow is not None:
        c += _fluid_lines(scene, dt)
    every = scene.out_every
    c += ["fix             int all nve/sphere", f"timestep        {dt:.17g}",
          "compute         cn all contact/atom", "compute         ncsum all reduce sum c_cn",
          "variable        ncontacts equal c_ncsum/2",
          "thermo_style    custom step time atoms ke v_ncontacts cpu", "thermo_modify   format float %.17g lost ignore",
          f"thermo          {every}",
          f"dump            frames all custom {every} {DUMP} {DUMP_COLUMNS}",
          "dump_modify     frames sort id format float %.17g", ""]
    c += _run_lines(scene, ins, steps, src_type, T, groups if T > 1 else None, type_rmax, version)
    c += ["", "# the final state as the dump's last frame (the step count need not be a multiple of the interval)",
          "undump          frames",
          f"write_dump      all custom {DUMP} {DUMP_COLUMNS} modify append yes sort id format float %.17g",
          "# geometric contacts at the end (r < r_i + r_j), as agglo's contacts_end",
          "run             0 post no", 'print           "NCONTACTS_OVERLAP $(v_ncontacts)"',
          'print           "NATOMS_END $(atoms)"']
    # the export's id, over both files: the deck prints it into RAN, so an import knows whose dump it reads
    import hashlib
    deck_id = hashlib.sha256(("\n".join(data) + "\n".join(c)).encode()).hexdigest()[:16]
    c.insert(next(i for i, ln in enumerate(c) if ln.startswith("units")),
             f'print           "{deck_id}" file {RAN} screen no')
    meta = dict(scene=scene.name, lammps_version=version, dt=dt, steps=steps, every=every, deck_id=deck_id,
                lo=lo.tolist(), hi=hi.tolist(), periodic=[bool(p) for p in scene.periodic],
                walls=np.asarray(scene.walls, float).reshape(-1, 8).tolist(), mat_rho=[m.rho for m in scene.materials],
                injected=int(len(r) + sum(len(lst) for lst in ins.values())), has_sources=bool(scene.sources),
                initial=int(len(r)), type_material=[m for m, _ in types], type_radius=[rc for _, rc in types],
                insert_steps=sorted(st for st, lst in ins.items() for _ in lst),
                differences=differ, not_exported=lost)
    check_own_files(out)                     # before the lock file too: a refusal leaves the folder as it was
    with folder_lock(out, shared=True):      # everything above refuses before a file is written
        check_own_files(out)                 # (again under the lock)
        write_text(os.path.join(out, DATA), "\n".join(data) + "\n")
        write_text(os.path.join(out, "in.agglo"), "\n".join(c) + "\n")
        write_json(os.path.join(out, META), meta)
    rep = [f"wrote {os.path.join(out, 'scene.data')} ({len(r)} atoms, {T} type(s)), "
           f"{os.path.join(out, 'in.agglo')} ({steps} steps of {dt:.3g} s; {meta['injected'] - len(r)} source "
           f"particle(s)) for {GENERATIONS[version]} ({how})",
           "differences from agglo's model:"] + [f"  - {d}" for d in differ]
    rep += ["not exported:"] + ([f"  - {d}" for d in lost] or ["  - none"])
    rep.append(f"run: cd {out} && lmp -in in.agglo   (or mpiexec -n N lmp -in in.agglo); "
               f"then: agglo import lammps {out} --out RUN_DIR")
    return "\n".join(rep)


# the first bytes of each file export() writes: a file of that name that does not start so is the user's
OWN_MARKS = {"in.agglo": "# in.agglo -- written by 'agglo export lammps'", "scene.data": "agglo scene ",
             META: '{\n  "scene": '}


def check_own_files(out):
    """Refuse (one line, nothing written) if ``out`` holds a file of a name export() writes that it did not
    write (its first bytes are not export()'s): a user's own in.agglo or data file is never overwritten."""
    for name, mark in OWN_MARKS.items():
        path = os.path.join(out, name)
        if not os.path.lexists(path):
            continue
        try:
            with open(path, "rb") as fh:
                ours = os.path.isfile(path) and not os.path.islink(path) and fh.read(len(mark)) == mark.encode()
        except OSError:
            ours = False
        if not ours:
            raise InputError(f"--out {out}: {name} there was not written by agglo export lammps; refusing to "
                             "overwrite it (choose another folder); nothing written")


def _break_gap(scene, rmax):
    """The largest JKR break gap (delta_C of the largest equal pair of the softest, stickiest material)."""
    from agglo.contact.params import jkr_scales
    g = max(m.gamma for m in scene.materials)
    if g <= 0:
        return 0.0
    E = min(m.E / (1 - m.nu ** 2) for m in scene.materials) / 2
    return jkr_scales(rmax / 2, E, g)[2]


def _run_lines(scene, ins, steps, src_type, T, groups=None, type_rmax=(), version="2025"):
    """The run: one ``run`` when nothing is inserted, else runs between the insertion steps; each source
    particle placed by ``create_atoms random`` in its source's region as type T + 1, then given its type
    ``src_type[(s, k)]`` (and added to that type's group of ``groups``). ``type_rmax``: {type: largest radius
    of its initial particles}.

    The overlap test: ``create_atoms ... overlap D`` takes one distance. With one type (one size) D = r + r_max
    is agglo's test (no centre within r + r_j). With several types (``groups``) D = r + r_min, and then for
    each type t present ``delete_atoms overlap (r + r_max,t) new t`` (r_max,t the largest radius of type t
    placed so far: within LAMMPS's neighbour cutoff, which it must not exceed) drops the newcomer if it lies
    within that of a type-t centre; 2025 redraws it (a new seed) up to 50
    times in an input-script loop (label / next / jump SELF), as agglo redraws. So the exclusion exceeds
    agglo's r + r_j by at most r_max,t - r_j (under 8 % of r_j); a single D = r + r_max kept new log-normal
    spheres 2.5 um from every centre and suppressed in-flight collisions (docs/reports/lammps_fibre.txt).
    LAMMPS 2021's create_atoms has no overlap check: there agglo's first draw is placed and dropped at once
    (``delete_atoms overlap``) if it lies within r + r_max of a centre (stated): per-type distances there
    missed overlaps (a 0.36 um sphere placed 1.27 um from a 1.67 um one's centre), so 2021 keeps the one
    distance."""
    rs = [d[2] for lst in ins.values() for d in lst] + [float(r) for p in scene.particles for r in p["r"]]
    rmax, rmin = max(rs), min(rs)
    placed = dict(type_rmax)
    c, done = [], 0
    for s, src in enumerate(scene.sources):
        lo, hi = src["lo"], src["hi"]
        c.append(f"region          src{s} block {lo[0]:.17g} {hi[0]:.17g} {lo[1]:.17g} {hi[1]:.17g} "
                 f"{lo[2]:.17g} {hi[2]:.17g} units box")
    for st in sorted(ins):
        if st > done:
            c.append(f"run             {st - done}")
            done = st
        for x, u, r, mat, s, k in ins[st]:
            # a hashed seed per particle: create_atoms random starts a Park-Miller generator from it, whose
            # first draws from consecutive seeds lie on a lattice (seeds k, k+1 gave y 18.45 um apart, all
            # spheres on a few lines of the source plane, landing on each other)
            seed = int(np.random.default_rng([scene.seed, s, k, 7]).integers(1, 900000000))
            if isinstance(scene.sources[s]["velocity"], str):
                vel = "v_ux v_uy v_uz" if scene.flow else "0 0 0"
            else:
                vel = f"{u[0]:.17g} {u[1]:.17g} {u[2]:.17g}"
            # the diameter before any delete_atoms: LAMMPS sizes its neighbour lists by the largest radius,
            # and a new atom's default diameter is 1 (m)
            size = f"set             group new diameter {2 * r:.17g}"
            if not groups or version == "2021":
                drop = [f"delete_atoms    overlap {r + rmax:.17g} new all compress no"]
            else:
                drop = [f"delete_atoms    overlap {r + placed[t]:.17g} new {groups[t - 1]} compress no"
                        for t in sorted(placed)]
            t_new = src_type[s, k]
            placed[t_new] = max(placed.get(t_new, 0.0), r)
            if version == "2021":
                c += [f"create_atoms    {T + 1} single {x[0]:.17g} {x[1]:.17g} {x[2]:.17g} units box",
                      f"group           new type {T + 1}", size] + drop
            elif not groups:
                c += [f"create_atoms    {T + 1} random 1 {seed} src{s} overlap {r + rmax:.17g} maxtry 50 units box",
                      f"group           new type {T + 1}", size]
            else:
                lab = f"src_{s}_{k}"
                c += ["variable        try loop 50", f"label           {lab}",
                      f"create_atoms    {T + 1} random 1 $({seed}+v_try) src{s} overlap {r + rmin:.17g} maxtry 50 "
                      "units box", f"group           new type {T + 1}", size] + drop + [
                      f'if              "$(count(new)) > 0" then "jump SELF {lab}_in"', "next            try",
                      f"jump            SELF {lab}", f"label           {lab}_in", "variable        try delete"]
            c += [f"set             group new density {scene.materials[mat].rho:.17g}",
                  f"velocity        new set {vel} units box",
                  f"set             group new type {src_type[s, k]}"]
            if groups:
                c.append(f"group           {groups[src_type[s, k] - 1]} type {src_type[s, k]}")
            c.append("group           new clear")
    if steps > done:
        c.append(f"run             {steps - done}")
    return c
