"""The ``agglo`` command line: the top parser and the engine's own subcommands.

Thin face over three packages. Each package defines its subcommands in its own ``cli`` module
(``agglo.cli``: collide, critical, study, run, demo, report; ``criteria.cli``: sweep, fit, criterion,
criterion-report; ``coupling.cli``: export, openfoam-plugin, track), as a table ``SUBCOMMANDS`` of
``{name: (help, fill)}`` and a ``register(subparsers, only=None, arguments=True)`` function. :data:`COMMANDS`
says which module defines each name, so ``agglo collide`` imports neither ``criteria`` nor ``coupling``
(nor numba before the collision needs it); ``agglo --help`` lists every name without loading their
arguments. Each handler imports what it needs inside itself.

Bad input: one line ``agglo: error: ...`` naming the value and what is allowed, exit status 2,
no traceback, nothing written. The API's validation raises :class:`agglo.errors.InputError`; main()
prints it and returns 2.
"""
from __future__ import annotations

import argparse
import errno
import importlib
import math
import os
import sys

from .cliargs import Parser, add_material_flags, add_subcommands, materials_from_args, onoff, whole, \
    quantity, radius_or_wall, real_in, vec3
from .errors import InputError
from .io import check_new_file, json_text

RTOL_RANGE = "[1e-09, 0.5]"     # the bisection's tolerance, enforced by agglo.critical.critical_velocity (tested)

# subcommand -> the module that defines it (its SUBCOMMANDS table); also the order of `agglo --help`
COMMANDS = {"collide": "agglo.cli", "critical": "agglo.cli", "study": "agglo.cli", "run": "agglo.cli",
            "demo": "agglo.cli", "report": "agglo.cli",
            "sweep": "criteria.cli", "fit": "criteria.cli", "criterion": "criteria.cli",
            "criterion-report": "criteria.cli",
            "export": "coupling.cli", "import": "coupling.cli", "openfoam-plugin": "coupling.cli", "track": "coupling.cli"}


def _add_pair_args(p, single_speed=True):
    g = p.add_argument_group("pair")
    g.add_argument("--r1", type=quantity("radius"), default=2.5e-6,
                   help="radius of particle 1 [m] (default 2.5e-6)")
    g.add_argument("--r2", type=radius_or_wall, default=2.5e-6,
                   help="radius of particle 2 [m], 'wall', or 'fibre:RC' (a fibre of radius RC, impacts normal to "
                        "its axis; its material: the --wall-* flags) (default 2.5e-6)")
    if single_speed:
        g.add_argument("--v", type=quantity("speed"), default=0.1, help="impact speed [m/s] (default 0.1)")
    g.add_argument("--theta", type=real_in("[0, 90) degrees"), default=None,
                   help="impact angle [deg] from the line of centres, in [0, 90) (default 0)")
    g.add_argument("--b", type=real_in("[0, r1 + r2) m"),
                   help="impact parameter [m] instead of --theta (a sphere or fibre as body 2, not a wall; not with "
                        "--theta)")
    g.add_argument("--omega1", type=vec3, help="initial spin of particle 1 [rad/s] as wx,wy,wz "
                   "(x: line of centres, y: tangential impact velocity)")
    g.add_argument("--omega2", type=vec3, help="initial spin of particle 2 [rad/s] as wx,wy,wz")
    add_material_flags(p)
    c = p.add_argument_group("model")
    c.add_argument("--break-at", choices=("overlap", "pulloff_force"), default="overlap",
                   help="bond breaks at delta = -delta_C (seed, default) or at the force minimum (LAMMPS)")
    c.add_argument("--damping-mass", choices=("effective", "particle"), default="effective",
                   help="mass in eta_N = alpha sqrt(m k_N): m* (seed, default) or particle mass (2 m*)")
    for slot in ("damping", "sliding", "rolling", "twisting"):
        c.add_argument(f"--{slot}", type=onoff, default=True, metavar="on|off", help=f"{slot} (default on)")
    c.add_argument("--dt", type=real_in("(0, a quarter of the fastest contact period] s"),
                   help="force a time step [s] (default: from the contact physics)")
    c.add_argument("--steps-per-period", type=whole(4), default=None,    # agglo.pair.MIN_STEPS_PER_PERIOD (tested)
                   help="steps per fastest contact oscillation period when dt is automatic (default 100)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _pair_kwargs(a):
    m1, m2, mw = materials_from_args(a)
    r2 = a.r2
    if isinstance(r2, str) and r2 != "wall":           # a fibre: the pair engine's fixed sphere of radius RC
        from criteria.formula import parse_r2
        from criteria.sweep import fibre_as_sphere
        r2, m2 = fibre_as_sphere(parse_r2(r2).radius, mw)
    if a.b is not None and a.theta is not None:
        raise InputError(f"--b {a.b:g} and --theta {a.theta:g}: give one of them (the impact parameter fixes the "
                         "angle, sin(theta) = b/(r1 + r2))")
    body2 = dict(wall_material=mw) if r2 == "wall" else dict(material2=m2)
    kw = dict(r1=a.r1, r2=r2, theta=0.0 if a.theta is None else a.theta, material=m1, **body2,
              break_at=a.break_at, damping_mass=a.damping_mass, damping=a.damping, sliding=a.sliding,
              rolling=a.rolling, twisting=a.twisting, dt=a.dt, omega1=a.omega1, omega2=a.omega2)
    if a.steps_per_period is not None:
        kw["steps_per_period"] = a.steps_per_period
    return kw


def cmd_collide(a):
    from .pair import collide
    if a.history is not None:           # refused before the collision runs: nothing is created for it
        check_new_file(a.history, "--history")
    r = collide(v=a.v, b=a.b, history=bool(a.history), **_pair_kwargs(a))
    if a.history:
        try:
            _write_history(a.history, r)
        except OSError as e:
            raise InputError(f"--history {a.history}: cannot write it ({e.strerror or e}); nothing written") from None
    if a.json:
        print(json_text(r.to_dict()))
        return
    E = r.energy
    print(f"outcome      {r.outcome}{'' if r.proved else ' (still bonded at t_max: not proved)'}")
    print(f"e_n          {r.e_n:.6f}")
    print(f"e_t          {'-' if r.e_t is None else f'{r.e_t:.6f}'}")
    print(f"e_dry        {r.e_dry:.4f}   (realized restitution of the damping law without adhesion)")
    if r.contact_duration_s is not None:
        print(f"contact      {r.contact_duration_s:.4e} s")
    print(f"max overlap  {r.max_overlap_m:.4e} m   max contact radius {r.max_contact_radius_m:.4e} m")
    print(f"dt           {r.dt:.4e} s (limited by {r.dt_limited_by})   steps {r.steps}   "
          f"wall time {r.wall_time_s * 1e3:.3f} ms" + (" (plain Python)" if r.kernel == "python" else "")
          + (f" (+ {r.compile_time_s:.2f} s first call: JIT compile or cache load)" if r.compile_time_s > 0.05 else ""))
    print(f"energy       initial {E['initial']:.6e} J")
    for k, v in E["dissipated"].items():
        v += 0.0                        # -0.0 (a mechanism that did no work) prints as 0
        print(f"  {k:22s} {v:.6e} J  {v / E['initial'] + 0.0:8.4f}")
    print(f"  {'kinetic (final)':22s} {E['kinetic_final']:.6e} J  {E['kinetic_final'] / E['initial']:8.4f}")
    print(f"  {'elastic (final)':22s} {E['elastic_final']:.6e} J  {E['elastic_final'] / E['initial']:8.4f}")
    print(f"  {'stiffness work':22s} {E['stiffness_work']:.6e} J")
    print(f"  closure error {E['closure_error']:.2e} of the largest term, {E['scale_J']:.3e} J (integration error); "
          f"work balance {E['work_balance_error']:.1e}")
    if a.history:
        print(f"history      {a.history}")


def _write_history(path, r):
    from .io import write_text
    from .pair_layout import HISTORY_UNITS
    cols = list(r.history)
    lines = [",".join(f"{c} [{HISTORY_UNITS[c]}]" for c in cols)] + [",".join(f"{r.history[c][i]:.10e}" for c in cols)
                                for i in range(len(r.history[cols[0]]))]
    write_text(path, "\n".join(lines) + "\n")


def cmd_critical(a):
    from .critical import critical_velocity
    kw = _pair_kwargs(a)
    if a.b is not None:
        raise InputError("--b: give --theta for a critical velocity (the impact parameter fixes the angle)")
    r = critical_velocity(rtol=a.rtol, step_error=a.step_error, **kw)
    if a.json:
        print(json_text(r.to_dict()))
        return
    if r.bracket is None:               # gamma = 0 (v_c = 0: every impact rebounds) or nothing found
        print(f"V_C          {'0 m/s' if r.v_c == 0 else 'not found'}: {r.note}")
        return
    print(f"theta        {r.theta_deg:g} deg")
    print(f"V_C          {r.v_c:.6g} m/s  +- {r.v_c_error:.2g}   (bracket {r.bracket[0]:.6g} .. {r.bracket[1]:.6g})")
    print(f"V_CN         {r.v_cn:.6g} m/s")
    if r.step_error is not None:
        from .critical import STEP_RTOL
        floor = 2.0 * min(r.rtol, STEP_RTOL) * r.v_c            # what the two bisections resolve
        print(f"step error   {r.step_error:.2g} m/s   (V_C at half the step {r.v_c_half_step:.6g} m/s; 4/3 of the "
              "difference, second order" + (")" if r.step_error > floor else
                                            f"; below what the bisections resolve, {floor:.1g} m/s)"))
    print(f"evaluations  {r.evaluations}   wall time {r.wall_time_s * 1e3:.1f} ms   dt at V_C {r.dt_at_v_c:.3e} s"
          + (f"   (+ {r.compile_time_s:.2f} s first call: JIT compile or cache load)" if r.compile_time_s > 0.05 else ""))
    lo_v, hi_v = r.scan[0][0], r.scan[-1][0]
    print(f"scan         {len(r.scan)} speeds {lo_v:.4g} .. {hi_v:.4g} m/s"
          + (" (the slowest sticks: slower impacts were not scanned)" if r.scan[0][1] else ""))
    if r.note:
        print(f"note         {r.note}")


def cmd_run(a):
    from .run import Runner
    from .scene import Scene
    if a.resume and a.force:
        raise InputError("--resume continues the run in --out and --force starts it again: give one of them")
    from .io import check_new_or_own
    sc = Scene.load(a.scene)
    check_new_or_own(a.out)            # a user's folder first: its files are not taken for a run's
    if os.path.exists(os.path.join(a.out, "summary.json")) and not a.resume and not a.force:
        more = " or --resume" if os.path.exists(os.path.join(a.out, "checkpoint.h5")) else ""
        raise InputError(f"--out {a.out} already holds a finished run; give --force to overwrite{more}")
    if (getattr(a, "collisions", None) or sc.collisions) == "criterion":
        from criteria.collisions import run_cli     # the face above both packages: imported only here
        return run_cli(sc, a)
    try:
        r = Runner(sc, a.out, resume=a.resume, progress=not a.quiet)
    except ValueError as e:
        raise InputError(str(e) if str(e).startswith(f"{a.scene}:") else f"{a.scene}: {e}") from None
    if not a.resume:                   # (after the scene's checks: a refusal is its one line alone)
        est = sc.dem_cost_estimate()
        if est > 3600:
            print(f"warning: the full DEM run of {a.scene} is estimated at {est / 3600:.3g} h on one core "
                  f"(--collisions criterion runs it with the fitted criterion)", file=sys.stderr, flush=True)
    if not a.quiet:                     # (with --json on stderr: stdout is the JSON alone)
        rep = r.report
        print(f"scene {rep['scene']}: dt = {rep['dt']:.3e} s ({rep['dt_from']}); models {rep['models']}; "
              f"pieces {', '.join(k for k, v in rep['pieces'].items() if v) or 'none'}; "
              f"flow {rep['flow']}; {rep['walls']} wall(s), {rep['sources']} source(s); stops {rep['stop']}",
              flush=True, file=sys.stderr if a.json else sys.stdout)
    s = r.run()
    if a.json:
        print(json_text(s, other=str))
        return
    E = s["energy"]
    print(f"stopped by {s['stopped_by']} at t = {s['time_s']:.4e} s after {s['steps']} steps "
          f"({s['wall_time_s']:.1f} s wall)")
    from .output import outcome_phrase
    print(f"injected {s['particles_injected']}, {outcome_phrase(s)}, "
          f"escaped {s['escaped']}, contacts {s['contacts']}, mean coordination {s['mean_coordination']:.2f}")
    print(f"energy closure error {E['closure_error']:.2e} (of max(KE0 + injected energy, |body-force work|)); "
          f"outputs in {os.path.abspath(a.out)}: frames.pvd, timeseries.h5, summary.json"
          + (", deposit.png" if sc.out_png else ""))


def deg(x):
    """An angle as short as it reads back exactly (``%g``, else its repr): 89.99999999 is not shown as 90."""
    return f"{x:g}" if float(f"{x:g}") == x else repr(float(x))


def cmd_study(a):
    """The seed's oblique-collision study for the reference pair: V_CN against impact angle."""
    import time
    from .critical import check_rtol, critical_velocity
    from .io import atomic_path, check_new_or_own, folder_lock, write_json, write_text
    check_rtol(a.rtol, "--rtol")            # (before the table's header is printed)
    out = os.path.abspath(a.out)
    if a.angles is None:
        angles = [0, 10, 20, 30, 40, 50, 55, 60, 65, 70, 75, 80, 85, 88]
    else:
        try:
            angles = [float(x) + 0.0 for x in a.angles.split(",")]        # (+ 0.0: -0 is 0)
        except ValueError:
            raise InputError(f"--angles {a.angles!r}: give comma-separated impact angles in degrees, each in "
                             "[0, 90), such as 0,45,80") from None
    for th in angles:
        if not 0 <= th < 90:
            raise InputError(f"--angles: {deg(th)} is outside [0, 90) degrees")
    if len(set(angles)) < len(angles):
        raise InputError(f"--angles {a.angles!r}: an angle is given twice")
    check_new_or_own(out)
    t0 = time.perf_counter()
    print("agglo study: critical sticking velocity of the reference pair (two 2.5 um spheres, E = 10 GPa,\n"
          "gamma = 15 mJ/m^2, e0 = 0.6, mu = 0.3; JKR with sliding, rolling and twisting resistance)")
    print(f"{'theta':>6s} {'V_C (m/s)':>11s} {'V_CN (m/s)':>11s} {'+-':>8s} {'evals':>6s} {'ms':>7s}")
    rows = []
    for th in angles:
        r = critical_velocity(theta=th, rtol=a.rtol)
        rows.append(r.to_dict())
        print(f"{deg(th):>6s} {r.v_c:11.5f} {r.v_cn:11.5f} {r.v_c_error * math.cos(math.radians(th)):8.1e} "
              f"{r.evaluations:6d} {r.wall_time_s * 1e3:7.1f}", flush=True)
    total = time.perf_counter() - t0
    v0 = rows[0]["v_cn"]
    crit = next((r["theta_deg"] for r in rows if r["v_cn"] < 0.98 * v0), None)
    if rows[0]["compile_time_s"] > 0.05:
        print(f"(the first row also paid {rows[0]['compile_time_s']:.1f} s of JIT compile or cache load, not in its ms)")
    if len(rows) == 1:                  # (one angle says nothing about how V_CN changes with it)
        print(f"V_CN {v0:.4g} m/s at {deg(rows[0]['theta_deg'])} deg")
    else:
        print(f"V_CN stays at {v0:.4g} m/s from {deg(rows[0]['theta_deg'])} deg"
              + (f" and drops by more than 2 % from {deg(crit)} deg on" if crit is not None else
                 f" to {deg(rows[-1]['theta_deg'])} deg (within 2 %)"))
    with folder_lock(out):
        write_json(os.path.join(out, "vcn_vs_angle.json"), dict(rows=rows, wall_time_s=total))
        write_text(os.path.join(out, "vcn_vs_angle.csv"), "theta_deg,v_c,v_cn,v_c_error,evaluations\n" + "".join(
            f"{r['theta_deg']},{r['v_c']:.8g},{r['v_cn']:.8g},{r['v_c_error']:.3g},{r['evaluations']}\n" for r in rows))
        png = os.path.join(out, "vcn_vs_angle.png")
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            png = None
        if png:
            fig, ax = plt.subplots(figsize=(6, 4))
            ax.plot([r["theta_deg"] for r in rows], [r["v_cn"] for r in rows], "o-", label="V_CN (DEM)")
            ax.plot([r["theta_deg"] for r in rows], [r["v_c"] for r in rows], "s--", alpha=0.6, label="V_C")
            ax.set_xlabel("impact angle theta (deg)")
            ax.set_ylabel("critical velocity (m/s)")
            ax.set_yscale("log")
            ax.set_title("Reference pair: 2.5 um radius spheres,\ngamma = 15 mJ/m^2, e0 = 0.6", fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend()
            fig.tight_layout()
            with atomic_path(png) as tmp:
                fig.savefig(tmp, dpi=120, format="png")
            plt.close(fig)
    print(f"wrote {os.path.join(out, 'vcn_vs_angle.csv')}, .json" + (f" and {png}" if png else
          " (install matplotlib for the plot)") + f"  [{total:.1f} s]")


def cmd_demo(a):
    """The embedded default: the fibre-deposition scene shipped in the package."""
    import importlib.resources
    path = importlib.resources.files("agglo") / "scenes" / "fibre_deposition.toml"
    ns = argparse.Namespace(scene=str(path), out=a.out, resume=False, force=True, quiet=a.quiet, json=False)
    print(f"agglo demo: fibre deposition in cross flow ({path.name}, embedded); output in {os.path.abspath(a.out)}")
    cmd_run(ns)


def cmd_report(a):
    if a.which == "surrogate":
        from criteria.surrogate import cmd_surrogate     # the criterion model against the DEM (criteria.surrogate)
        return cmd_surrogate(a)
    for flag in ("seeds", "scenes", "fibre_count", "plate_count", "coagulation_count"):
        if getattr(a, flag) is not None:
            raise InputError(f"--{flag.replace('_', '-')} is an option of agglo report surrogate only")
    from . import report
    from .io import check_new_or_own, folder_lock
    check_new_or_own(a.out)
    with folder_lock(a.out):
        rows = report.accuracy(a.out, quick=a.quick)[0] if a.which == "accuracy" else report.stability(a.out)
    print(open(os.path.join(a.out, f"{a.which}.md")).read())
    if a.which == "stability":
        bad = [r["case"] for r in rows if not r["finite"]]
        print(f"{sum(r['status'] == 'ran' for r in rows)} ran, {sum(r['status'] != 'ran' for r in rows)} refused, "
              f"NaN/inf in: {', '.join(bad) or 'none'}")
    print(f"written to {os.path.abspath(a.out)}")


def _fill_collide(c):
    _add_pair_args(c)
    c.add_argument("--history", metavar="CSV", help="write time histories (overlap, forces, energies) to CSV")
    c.set_defaults(func=cmd_collide)


def _fill_critical(k):
    _add_pair_args(k, single_speed=False)
    k.add_argument("--rtol", type=real_in(RTOL_RANGE), default=1e-3,
                   help="relative tolerance of the bisection (default 1e-3)")
    k.add_argument("--step-error", action="store_true",
                   help="also find V_C at half the time step and print the time-step error (4/3 of the difference; "
                        "about 1.8x the evaluations)")
    k.set_defaults(func=cmd_critical)


def _fill_study(st):
    st.add_argument("--out", default="study_out", help="output folder (default ./study_out)")
    st.add_argument("--angles", help="comma-separated impact angles in degrees")
    st.add_argument("--rtol", type=real_in(RTOL_RANGE), default=1e-3, help="relative tolerance (default 1e-3)")
    st.set_defaults(func=cmd_study)


def _fill_run(rn):
    rn.add_argument("scene", help="scene file (TOML)")
    rn.add_argument("--out", default="run_out", help="output folder (default ./run_out)")
    rn.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    rn.add_argument("--force", action="store_true", help="overwrite a finished run in --out")
    rn.add_argument("--quiet", action="store_true", help="no progress line")
    rn.add_argument("--json", action="store_true", help="print the summary as JSON")
    rn.add_argument("--collisions", choices=("dem", "criterion"),
                    help="collision model (overrides [models] collisions): full DEM or the fitted criterion")
    rn.set_defaults(func=cmd_run)


def _fill_demo(d):
    d.add_argument("--out", default="demo_out", help="output folder (default ./demo_out)")
    d.add_argument("--quiet", action="store_true", help="no progress line")
    d.set_defaults(func=cmd_demo)


def _fill_report(rr):
    rr.add_argument("which", choices=("accuracy", "stability", "surrogate"))
    rr.add_argument("--out", default="report_out", help="output folder (default ./report_out)")
    rr.add_argument("--quick", action="store_true", help="accuracy: a shorter ladder (for a quick look)")
    rr.add_argument("--seeds", type=whole(2, 100),
                    help="surrogate: seeds per scene and model (default 3; 2 .. 100)")
    rr.add_argument("--scenes", help="surrogate: comma-separated scenes (default fibre,plate,coagulation)")
    for name, n in (("fibre", 30), ("plate", 20), ("coagulation", 60)):   # criteria.surrogate.DEFAULT_COUNT (tested)
        rr.add_argument(f"--{name}-count", type=whole(2, 100000),
                        help=f"surrogate: particles of the {name} scene (default {n}; 2 .. 100000)")
    rr.set_defaults(func=cmd_report)


SUBCOMMANDS = {
    "collide": ("one binary collision: outcome, restitution, energy budget", _fill_collide),
    "critical": ("critical sticking velocity V_C and V_CN at one impact angle", _fill_critical),
    "study": ("the seed's oblique-collision study: V_CN against angle, with a plot", _fill_study),
    "run": ("run a many-body scene (TOML): deposition, coagulation", _fill_run),
    "demo": ("the main job: fibre deposition (embedded scene), VTK + PNG + summary", _fill_demo),
    "report": ("error against run time (accuracy; surrogate: criterion model vs DEM) or stiff/extreme cases "
               "(stability)", _fill_report),
}


def register(subparsers, only=None, arguments=True):
    """Add the engine's subcommands (all, or the one named ``only``) to ``subparsers``."""
    add_subcommands(subparsers, SUBCOMMANDS, only, arguments)


def _command_of(argv):
    """The subcommand named in argv (the first word that is not an option), or None."""
    word = next((w for w in argv if not w.startswith("-")), None)
    return word if word in COMMANDS else None


def build_parser(argv=None):
    """The top parser. With ``argv`` naming a subcommand, only that subcommand's module is imported and
    only its arguments are built; otherwise every name is listed (with its help, without arguments),
    which is all ``agglo --help`` and an unknown or missing subcommand need. ``build_parser()`` with
    no argv builds everything (documentation, tests)."""
    from . import __version__
    p = Parser(prog="agglo", description="Adhesive DEM for micron particles (JKR, Chen, Li & Yang 2015).")
    p.add_argument("--version", action="version", version=f"agglo {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=Parser, metavar="COMMAND")
    cmd = _command_of(argv) if argv is not None else None
    for mod in dict.fromkeys(COMMANDS.values()):
        if cmd is None or COMMANDS[cmd] == mod:
            importlib.import_module(mod).register(sub, only=cmd, arguments=cmd is not None or argv is None)
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM (a batch scheduler's time limit, ``kill``), raised in the main thread: handled as Ctrl-C is."""


def _terminated(signum, frame):
    raise Terminated


# what the machine refused (a write to a full disk or quota, a read-only or unwritable place, a file it may
# not read, a name or file too long): one line naming the file, exit 2, whatever command met it
WRITE_FAILURES = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.ENAMETOOLONG,
                  errno.EFBIG}


def main(argv=None):
    import signal
    import threading
    argv = sys.argv[1:] if argv is None else list(argv)
    a = build_parser(argv).parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    try:
        a.func(a)
    except InputError as e:
        sys.stderr.write(f"agglo: error: {e}\n")
        return 2
    except KeyboardInterrupt as e:      # Ctrl-C, SIGTERM: one line, no traceback; written files are whole (atomic)
        hint = ""
        if "agglo.run" in sys.modules:     # off a run's progress line (it ends in a carriage return)
            sys.modules["agglo.run"].close_progress_line()
        if a.func is cmd_run:
            hint = ("; a scene that writes checkpoints (output.checkpoint_every) goes on from its last one with the "
                    "same command and --resume")
        term = isinstance(e, Terminated)
        sys.stderr.write(f"agglo: {'terminated (SIGTERM)' if term else 'interrupted'}{hint}\n")
        return 128 + signal.SIGTERM if term else 130
    except BrokenPipeError:             # `agglo ... | head`: the reader left; nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # no second error at exit
        return 0
    except OSError as e:
        if e.errno not in WRITE_FAILURES:
            raise
        if "agglo.run" in sys.modules:
            sys.modules["agglo.run"].close_progress_line()
        sys.stderr.write(f"agglo: error: {e.filename or 'a file'}: {e.strerror}\n")
        return 2
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, before)
    return 0


if __name__ == "__main__":
    sys.exit(main())
