"""The fitted criterion as the collision model of a many-body scene (``[models] collisions = "criterion"``,
or ``agglo run SCENE --collisions criterion``).

Particles fly under the scene's forces (Stokes-Cunningham drag in the flow, exact exponential step for a
constant local flow; gravity; Brownian force) with a step set by those forces, not by contact stiffness::

    h = STEP_FRACTION * min(tau_min, t_flow)

tau_min = m C_c/(6 pi mu r) of the smallest particle (the drag relaxation time, which also sets the
Brownian velocity's correlation time), t_flow the flow's time scale (cylinder R_c/U, stagnation and
shear 1/rate, grid spacing/|u|max); without drag h = STEP_FRACTION r_min / v_max. A contact is an event
inside the step, found in closed form along the steps' chords (criteria.collisions_kernel) and taken in
time order: the bodies are placed at touch (no tunnelling, no overlap) and the fitted criterion
(criteria.kernel.outcome_scalar) decides from the two touching spheres' radii and materials and the normal
and tangential speeds of their centres' relative velocity (each centre moving with its body: V + W x q).
A stick fixes the body where it touched (it joins the deposit) or, between two free bodies, merges them
into one rigid agglomerate that conserves linear and angular momentum exactly (centre of mass, summed mass,
inertia tensor of the union of spheres about it, 2/5 m r^2 + parallel axes, W = I^-1 L); the merge is
recorded as a bond of the two touching spheres, which the agglomerate analysis reads. A rebound leaves
with the criterion's e_n and e_t: an impulse at the contact point turns the relative velocity of the two
centres into the criterion's outgoing one (linear and angular momentum conserved; a single sphere's
velocity changes by J/m exactly and its spin takes the impulse's moment).

Targets and the radii given to the criterion:
- walls (plane, box, cylinder): the flat-wall criterion (r2 = inf, the wall's material); a fibre gets the
  criterion's fibre form with the cylinder's radius.
- deposited spheres: the pair criterion with both radii and materials, the deposited sphere held at rest
  (the deposit is rigid: the wall carries the momentum).
- another free sphere or agglomerate: the pair criterion with the two touching spheres' radii.

Agglomerates (rigid bodies of touching spheres): drag = the sum of the member spheres' Stokes-Cunningham
drag, M / tau = sum_k 6 pi mu r_k / C_c(r_k), with the gas velocity at the centre of mass, acting there
(exact exponential step), no hydrodynamic shielding between the spheres and no Schiller-Naumann factor
(finite_re acts on single spheres only); Brownian: the body's velocity gets the exact Ornstein-Uhlenbeck
spread sqrt(kT/M (1 - exp(-2h/tau))) (no rotational Brownian motion); rotation: torque-free over the step
(L = I W conserved while I turns with the body), then the members' drag against the spin, implicit:
(I + h D) W' = I W, D = sum_k beta_k (|q_k|^2 1 - q_k q_k^T) + 8 pi mu r_k^3/C_c 1. A whole agglomerate
sticks to a wall or deposit (all its spheres become deposited) or rebounds from it as a rigid body.

Left out, and why:
- restructuring of the deposit or of an agglomerate by later impacts, rolling or sliding of a stuck sphere
  along the wall or the deposit: a stuck sphere never moves again (the criterion says whether it sticks,
  not what the contact does afterwards). Porosity and coordination are therefore those of hit-and-stick
  growth. For the same reason the DEM keys that act only on established contacts (models.rolling,
  twisting, break_at) are accepted with another value and listed as not represented (the criterion keeps
  the default DEM's fit): the coagulation example sets rolling = "none", break_at = "pulloff_force".
- hydrodynamic shielding: the flow is the scene's flow past the bare wall; the deposit does not change it,
  and an agglomerate's spheres feel the gas independently.
- the spin of a single sphere does not enter the criterion (it was fitted on the centres' velocities).
- the members of a rotating agglomerate move along straight chords within a step (their arcs differ by
  O((W h)^2) of their distance from the centre): a touch is placed exactly, a member found inside a
  deposited sphere is pushed out to touch and stuck (``events.stuck_out_of_overlap``), one found inside
  another free body meets it at once (placed at touch). The step is not shortened for a fast spin (an
  agglomerate that rebounds turned by up to 0.57 rad per step on examples/plate_loading.toml cut to
  10000 particles; 753 overlaps were resolved so among its 100000 particles); sub-stepping such flights is the next step.
- a touch with no normal approach speed at the touch point (the chord approaches while the velocity
  there has turned away) is a stick: it lies below any sticking velocity.
- energy budget: there is no contact energy to tally (the criterion has no contact phase).
The contact sub-model keys of ``[models]`` that change the impact (damping, sliding, damping_mass) name
the DEM that the criterion was fitted against: the defaults are accepted, any other value is refused (the
fit does not represent it). ``scene.dt`` and ``scene.steps_per_period`` are DEM contact steps: not used
here (said in the printed selection). ``stop.steps``, ``output.every`` and ``output.checkpoint_every``
count DEM steps and are converted to physical time with the DEM step of the scene; the step h is then
shortened so that a whole number of steps ends at the stop time. Checkpoints and ``--resume``: see
:class:`CriterionRun`.

Outputs and analysis are the DEM run's (agglo.output, agglo.analysis), through a view of this model's
state with the same attribute names as the engine's ``System``.
"""
from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

STEP_FRACTION = 0.1
FRAMES = 10                  # frames kept in the HDF5 series (VTU frames follow output.every, at most 50)


def _refuse(scene, key, value, why):
    from agglo.errors import InputError
    raise InputError(f"{scene.src}: {key} = {value!r}: {why}")


# contact sub-models that act only on established contacts (restructuring, break-up), which this model
# leaves out: a scene's other choice is accepted and listed as not represented (the criterion keeps the
# default DEM's fit); the others change the impact itself and are refused
AFTER_CONTACT = ("rolling", "twisting", "break_at")


def check(scene):
    """Refuse scenes the criterion model cannot represent (one line naming file, key and value); returns
    the accepted contact choices it does not represent (``models.KEY = VALUE`` strings)."""
    from agglo.contact import DEFAULT_SELECTION
    models = scene.data.get("models", {})
    defaults = dict(DEFAULT_SELECTION, break_at="overlap", damping_mass="effective", region_walls="agglo")
    loose = []
    for key, val in models.items():
        if key != "collisions" and key in defaults and val != defaults[key]:
            if key in AFTER_CONTACT:
                loose.append(f"models.{key} = {val!r}")
                continue
            _refuse(scene, f"models.{key}", val, f"the criterion was fitted against the default DEM "
                    f"({key} = {defaults[key]!r}); it does not represent this choice: use collisions = \"dem\"")
    return loose


def dem_dt(scene):
    return scene.dt or scene.choose_dt()



def kernels():
    """criteria/collisions_kernel.py as run here: its copy keyed by every source it compiles in
    (agglo.kernels.load_module; its kernels compile in criteria.kernel's helpers)."""
    from agglo.kernels import load_module
    return load_module("criteria.collisions_kernel")


class DepositView:
    """The model's state under the attribute names agglo.analysis and agglo.output read from a System."""

    def __init__(self, model):
        from agglo.contact import layout as L
        st = model.state
        self.N = len(st)
        self.count = int(model.n_next[0])
        self.alive = (st == 1) | (st == 2)
        self.x, self.v, self.r = model.x, model.v, model.r
        self.w = model.W[model.bid]
        self.invm = 1.0 / model.m
        self.wgeom = model.wgeom
        sc = model.scene
        self.lo, self.hi, self.periodic = sc.lo, sc.hi, np.asarray(sc.periodic, bool)
        self.Lb = sc.hi - sc.lo
        nc = int(model.ncon[0])
        ci, cj = model.ci[:nc], model.cj[:nc]
        pp = cj >= 0
        self.pairs = np.stack([ci[pp], cj[pp]], 1).astype(np.int64)
        self.ph = np.zeros((len(self.pairs), L.NH))
        self.ph[:, L.H_BOND] = 1.0
        self.wh = np.zeros((self.N, len(model.wgeom), L.NH))
        self.wh[ci[~pp], -1 - cj[~pp], L.H_BOND] = 1.0


class CriterionModel:
    """A scene run with the criterion collision model. ``always_stick`` is the test hook that replaces the
    criterion by hit-and-stick (ballistic deposition)."""

    def __init__(self, scene, always_stick=False):
        from agglo.fluid import FLOW_NUMBER, cunningham
        from agglo.walls import PLANE
        from criteria.formula import coefficients, groups_of
        from criteria.kernel import FIBRE, GROUP_NAMES, SPHERE, WALL
        self.not_represented = check(scene)
        self.scene, self.always_stick = scene, bool(always_stick)
        self.wgeom = np.array(scene.walls, np.float64).reshape(-1, 8)
        self.wmat = np.array(scene.wall_mats, np.int64)
        self.flow_k = FLOW_NUMBER[scene.flow or "uniform"]        # the kernel's flow, by number
        self.fp = np.asarray(scene.flow_params, np.float64) if scene.flow else np.zeros(3)
        self.grid = np.asarray(scene.grid, np.float64) if scene.grid is not None else np.zeros((2, 2, 2, 3))
        self.gas = np.asarray(scene.gas, np.float64)
        self.gvec = np.asarray(scene.gravity if scene.gravity is not None else (0, 0, 0), np.float64)
        self.coef = coefficients()[0]
        mats = scene.materials            # the criterion's size-independent groups, once per material pair
        self.gpart = np.array([[groups_of(a, b, SPHERE, self.coef) for b in mats] for a in mats])
        self.gwall = np.array([[groups_of(a, mats[wm], WALL if wg[0] == PLANE else FIBRE, self.coef)
                                for wg, wm in zip(self.wgeom, self.wmat)] for a in mats]).reshape(
            len(mats), len(self.wmat), len(GROUP_NAMES))
        self._particles()
        N = len(self.r)
        self.state = np.zeros(N, np.int8)
        self.free = np.zeros(N, np.int64)
        self.nfree = np.zeros(1, np.int64)
        self.n_next = np.zeros(1, np.int64)
        self.ci, self.cj = np.zeros(N, np.int64), np.zeros(N, np.int64)
        self.ncon = np.zeros(1, np.int64)
        NCOUNT = kernels().NCOUNT
        self.counts = np.zeros(NCOUNT, np.int64)
        self.rdep = np.zeros(1)
        # deposit grid over the domain
        L = scene.hi - scene.lo
        cell = max(2.0 * float(self.r.max()), float((L.prod() / 2e6) ** (1 / 3)))
        self.nc = np.maximum(1, np.floor(L / cell)).astype(np.int64)
        self.glo, self.cell = scene.lo.astype(np.float64), L / self.nc
        self.head = -np.ones(int(self.nc.prod()), np.int64)
        self.nxt = -np.ones(N, np.int64)
        self.tdep = np.zeros(N)
        # rigid bodies (a free sphere or agglomerate, by the index of its first member): members, centre of
        # mass, velocity, spin, inertia tensor (world frame), mass, member offsets from the centre
        self.bid, self.mnext, self.nmem = np.arange(N), -np.ones(N, np.int64), np.ones(N, np.int64)
        self.X, self.V, self.W, self.q = (np.zeros((N, 3)) for _ in range(4))
        self.I, self.M = np.zeros((N, 3, 3)), self.m.copy()
        # scratch of a step: the free members' grid, the flights, the pending events
        self.fhead, self.fnext = -np.ones(int(self.nc.prod()), np.int64), -np.ones(N, np.int64)
        self.fcells, self.nfc = np.zeros(N, np.int64), np.zeros(1, np.int64)
        self.ch, self.chI, self.chR = np.zeros((N, 6, 3)), np.zeros((N, 3, 3)), np.zeros((N, 3, 3))
        self.chs, self.xs, self.xe, self.xg = np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3))
        self.evt = np.full(N, 2.0)
        self.evk, self.evp, self.evm, self.nev, self.mark = (np.zeros(N, np.int64) for _ in range(5))
        self.step = 0
        # the step from the forces
        has_drag = scene.flow is not None
        rmin = float(self.r.min())
        if has_drag:
            mu, mfp = self.gas[0], self.gas[1]
            m = self.m[np.argmin(self.r)]
            tau = m * cunningham(rmin, mfp) / (6 * math.pi * mu * rmin)
            tf = self._flow_time()
            self.h, self.h_from = (STEP_FRACTION * tau, "drag relaxation time") if tau <= tf else \
                (STEP_FRACTION * tf, "flow time scale")
        else:
            vmax = max(float(np.abs(self.v).max()) if len(self.v) else 0.0,
                       math.sqrt(2 * float(np.abs(self.gvec).max()) * float(L.max())), 1e-12)
            self.h, self.h_from = STEP_FRACTION * rmin / vmax, "ballistic travel of r_min"
        self.has_drag = has_drag

    def _flow_time(self):
        sc, fp = self.scene, self.fp
        if sc.flow == "cylinder":
            return fp[1] / abs(fp[0]) if fp[0] else math.inf
        if sc.flow in ("stagnation", "shear"):
            return 1.0 / abs(fp[0]) if fp[0] else math.inf
        if sc.flow == "grid":
            umax = float(np.abs(self.grid).max())
            return float(fp[3:6].min()) / umax if umax else math.inf
        return math.inf

    def _particles(self):
        """Initial particles, then the sources' particles in the order of their injection times (particle n of
        source k enters at start + n/rate, drawn from a generator seeded by (seed, k, n), the DEM run's rule)."""
        from agglo.fluid import FLOWS
        from agglo.scene import draw_radius
        sc = self.scene
        xs, vs, rs, rhos, mats, ts = [], [], [], [], [], []
        for p in sc.particles:
            xs.append(p["x"])
            vs.append(p["v"])
            rs.append(p["r"])
            rhos.append(p["rho"])
            mats.append(np.full(len(p["r"]), p["mat"]))
            ts.append(np.zeros(len(p["r"])))
        for k, src in enumerate(sc.sources):
            n = src["count"]
            x, v, r = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
            for j in range(n):
                rng = np.random.default_rng([sc.seed, k, j])
                r[j] = draw_radius(src["size"], rng)
                x[j] = src["lo"] + rng.uniform(size=3) * (src["hi"] - src["lo"])
                if isinstance(src["velocity"], str):
                    if sc.flow:
                        u = np.zeros(3)
                        FLOWS[sc.flow](x[j], self.fp, self.grid, u)
                        v[j] = u
                else:
                    v[j] = src["velocity"]
            xs.append(x)
            vs.append(v)
            rs.append(r)
            rhos.append(np.full(n, sc.materials[src["mat"]].rho))
            mats.append(np.full(n, src["mat"]))
            ts.append(src["start"] + np.arange(n) / src["rate"])
        t = np.concatenate(ts)
        order = np.argsort(t, kind="stable")
        self.t_inject = t[order]
        self.x = np.ascontiguousarray(np.concatenate(xs)[order], np.float64)
        self.v = np.ascontiguousarray(np.concatenate(vs)[order], np.float64)
        self.r = np.concatenate(rs)[order].astype(np.float64)
        rho = np.concatenate(rhos)[order]
        self.mat = np.concatenate(mats)[order].astype(np.int64)
        self.m = 4.0 / 3.0 * np.pi * self.r ** 3 * rho

    @property
    def time(self):
        return self.step * self.h

    def advance(self, nsteps):
        advance = kernels().advance
        sc = self.scene
        self.mark[:] = 0
        self.step = advance(int(nsteps), self.step, self.h, self.t_inject, self.n_next, self.x, self.v, self.r,
                            self.m, self.mat, self.state, self.free, self.nfree, self.head, self.nxt, self.tdep,
                            self.fhead, self.fnext, self.fcells, self.nfc, self.glo, self.cell, self.nc, self.rdep,
                            sc.periodic, sc.lo, sc.hi, sc.hi - sc.lo, sc.outflow, self.wgeom, self.wmat, self.flow_k,
                            self.fp, self.grid, self.gas, self.gvec, self.has_drag, sc.finite_re and self.has_drag,
                            sc.brownian and self.has_drag, sc.seed, self.gpart, self.gwall, self.coef,
                            self.always_stick, self.ci, self.cj, self.ncon, self.counts,
                            self.X, self.V, self.W, self.I, self.M, self.q, self.bid, self.mnext, self.nmem,
                            self.ch, self.chI, self.chR, self.chs, self.xs, self.xe, self.xg, self.evt, self.evk,
                            self.evp, self.evm, self.nev, self.mark)

    def exhausted(self):
        return self.n_next[0] >= len(self.r) and self.nfree[0] == 0

    def view(self):
        return DepositView(self)

    def event_counts(self):
        K = kernels()
        c = self.counts
        return dict(events=int(c[K.C_EVENTS]), sticks_on_walls=int(c[K.C_STICK_WALL]),
                    sticks_on_deposit=int(c[K.C_STICK_PART]), rebounds=int(c[K.C_REBOUND]),
                    escaped=int(c[K.C_ESCAPED]), blocked_injections=int(c[K.C_BLOCKED]),
                    truncated_steps=int(c[K.C_TRUNCATED]), injected=int(c[K.C_INJECTED]),
                    stuck_out_of_overlap=int(c[K.C_OVERLAP]), merges=int(c[K.C_MERGE]))


# the model's state between steps (what a checkpoint holds); the rest is rebuilt from the scene or each step
STATE = ("x", "v", "state", "free", "nfree", "n_next", "head", "nxt", "tdep", "ci", "cj", "ncon", "counts", "rdep",
         "bid", "mnext", "nmem", "X", "V", "W", "I", "M", "q")
CHECKPOINT_VERSION = 1


def check_state(m, st, step):
    """The first invariant that the checkpointed arrays ``st`` of model ``m`` (of the same scene, so of the
    same shapes) violate (text), or None: finite numbers; states of the kernel's five; counters within the
    arrays; every index a slot (or -1 where the kernel marks none; cj = -1 - k for wall k); positive member
    counts, masses and counts of events; speeds at most the contact model's 1000 m/s and positions no farther
    outside the domain than that speed takes a particle in the time run. The kernel reads these arrays
    unchecked, so an index out of range would write outside them."""
    N = len(m.r)
    for k in STATE:
        a = np.asarray(st[k])
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            return f"{k} holds NaN or inf"
    K = kernels()
    if not np.all(np.isin(st["state"], (K.FREE, K.DEPOSITED, K.ESCAPED, K.BLOCKED, K.WAITING))):
        return "a particle state is none of the model's five"
    nfree, n_next, ncon = int(st["nfree"][0]), int(st["n_next"][0]), int(st["ncon"][0])
    if not (0 <= nfree <= N and 0 <= n_next <= N and 0 <= ncon <= N):
        return f"counters nfree {nfree}, n_next {n_next}, ncon {ncon} are outside [0, {N}]"
    nw = len(m.wmat)
    for k, a, lo in (("free", st["free"][:nfree], 0), ("head", st["head"], -1), ("nxt", st["nxt"], -1),
                     ("mnext", st["mnext"], -1), ("bid", st["bid"], 0), ("ci", st["ci"][:ncon], 0),
                     ("cj", st["cj"][:ncon], -nw)):
        if len(a) and (a.min() < lo or a.max() >= N):
            return f"{k} holds an index outside [{lo}, {N})"
    if np.any(st["nmem"] < 1) or np.any(st["nmem"] > N) or np.any(st["M"] <= 0) or np.any(st["counts"] < 0):
        return "a body has no members or no mass, or an event count is negative"
    state, counts, bid = np.asarray(st["state"]), np.asarray(st["counts"]), np.asarray(st["bid"])
    if n_next != int(np.sum(state != K.WAITING)) or counts[K.C_BLOCKED] != np.sum(state == K.BLOCKED) or \
            counts[K.C_INJECTED] != n_next - counts[K.C_BLOCKED]:
        return "the injected, blocked and waiting counts do not match the particles' states"
    dep = m.r[state == K.DEPOSITED]
    if st["rdep"][0] != (dep.max() if len(dep) else 0.0):
        return f"rdep {float(st['rdep'][0])!r} is not the largest deposited radius"
    # each body (by its first member) holds its members' count and mass; a free one moves within the model
    heads = np.nonzero(bid == np.arange(N))[0]
    members = np.bincount(bid, minlength=N)
    mass = np.bincount(bid, weights=m.m, minlength=N)
    if np.any(members[heads] != st["nmem"][heads]) or not np.allclose(st["M"][heads], mass[heads], rtol=1e-9,
                                                                       atol=0.0):
        return "a body's member count or mass is not its members'"
    return motion_problem(m, st, step)


MOTION = ("bid", "state", "W", "nmem", "X", "V", "x", "v")     # the arrays motion_problem reads


def motion_problem(m, st, step):
    """What is impossible about the motion in the arrays ``st`` of model ``m`` after ``step`` steps (text), or
    None: a free body or a particle faster than the contact model's 1000 m/s, a free body spinning faster at
    its surface, or a position farther outside the domain than that speed takes it. Checked for a
    checkpoint (:func:`check_state`) and after every stretch of a run, which stops there: a run that went on
    would write checkpoints that cannot be resumed."""
    from agglo.run import motion_invariant
    from agglo.materials import magnitudes
    from agglo.scene import SPEED_MAX
    N = len(m.r)
    bid, state = np.asarray(st["bid"]), np.asarray(st["state"])
    heads = np.nonzero(bid == np.arange(N))[0]
    free = heads[state[heads] == kernels().FREE]
    spin = magnitudes(np.asarray(st["W"])[free]) * (2.0 * float(m.r.max()) * np.asarray(st["nmem"])[free])
    bad = motion_invariant(np.asarray(st["X"])[free], np.asarray(st["V"])[free], m.scene.lo, m.scene.hi,
                           step * m.h, float(m.r.max()) * N)
    if bad:
        return "body: " + bad
    if len(spin) and spin.max() > SPEED_MAX:
        return f"a free body spins with a surface speed of about {spin.max():.6g} m/s, above {SPEED_MAX:g} m/s"
    return motion_invariant(np.asarray(st["x"]), np.asarray(st["v"]), m.scene.lo, m.scene.hi, step * m.h,
                            float(m.r.max()))


class CriterionRun:
    """The run loop of the criterion model: frames, progress, checkpoints, summary, using agglo's writers
    and analysis. Checkpoints follow agglo.run: output.checkpoint_every (DEM steps, converted to this model's
    steps) writes OUT/checkpoint.h5 atomically with the format version, the scene's physics (and this
    model's step) and a SHA-256 of the rest; ``resume=True`` refuses, with one line, an unreadable file,
    another version or model, a checksum mismatch, another physics, or a state of the wrong shapes, and
    continues bit for bit."""

    def __init__(self, scene, out, progress=True, stream=None, always_stick=False, resume=False):
        # (stream: sys.stderr of the call, not of the import)
        self.scene, self.out, self.progress, self.resume = scene, out, progress, resume
        self.stream = stream or sys.stderr
        self.wall0 = time.perf_counter()
        self.model = CriterionModel(scene, always_stick=always_stick)
        ddt = dem_dt(scene)
        self.t_end = scene.stop_time if scene.stop_time is not None else scene.stop_steps * ddt
        if scene.stop_steps is not None:
            self.t_end = min(self.t_end, scene.stop_steps * ddt)
        self.total = max(1, int(math.ceil(self.t_end / self.model.h * (1 - 1e-12))))
        self.model.h = self.t_end / self.total          # a whole number of steps ends at the stop time
        self.physics = dict(scene.physics(ddt), collisions="criterion", criterion_dt=self.model.h,
                            always_stick=bool(always_stick))
        if resume:          # refuse a damaged or foreign checkpoint before running anything
            self._verified()
        every = max(1, int(round(max(scene.out_every * ddt, self.t_end / 50) / self.model.h)))
        self.every = every
        self.keep_every = max(every, int(math.ceil(self.total / FRAMES)))
        self.ck_every = max(1, int(round(scene.checkpoint_every * ddt / self.model.h))) \
            if scene.checkpoint_every else 0
        self.frames, self.series = [], []
        self.saved_step = None          # the step of the last checkpoint this run wrote
        self.last_print = 0.0
        self.report = dict(scene=scene.name, collisions="criterion", dt=self.model.h, dt_from=self.model.h_from,
                           flow=scene.flow, walls=len(scene.walls), sources=len(scene.sources),
                           capacity=len(self.model.r), checkpoint_every_steps=self.ck_every,
                           not_represented=self.model.not_represented,
                           ignored=["scene.dt (a DEM contact step)"] if scene.dt is not None else [])

    @property
    def checkpoint_path(self):
        return os.path.join(self.out, "checkpoint.h5")

    def injected(self):
        C_INJECTED = kernels().C_INJECTED
        return int(self.model.counts[C_INJECTED])

    def run(self):
        from agglo.io import check_new_or_own, folder_lock
        from agglo.run import OWN_PART
        check_new_or_own(self.out)
        with folder_lock(self.out):
            for f in os.listdir(self.out):          # our own temporary files left by a killed run
                if OWN_PART.match(f):
                    os.remove(os.path.join(self.out, f))
            if self.resume:
                self._load()
            return self._loop()

    def _loop(self):
        m, sc = self.model, self.scene
        if not self.resume:
            self._frame()
        nxt_of = lambda every: ((m.step // every) + 1) * every
        chunk, reason = 16, None
        while True:
            if m.step >= self.total:
                reason = "time" if sc.stop_steps is None or self.t_end < sc.stop_steps * dem_dt(sc) else "steps"
                break
            if (sc.stop_injected or sc.stop_settled) and m.exhausted():
                reason = "injected and settled" if sc.stop_injected else "settled"
                break
            nxt = min(nxt_of(self.every), self.total, m.step + chunk,
                      nxt_of(self.ck_every) if self.ck_every else self.total)
            t0 = time.perf_counter()
            m.advance(nxt - m.step)
            el = time.perf_counter() - t0
            bad = motion_problem(m, {k: getattr(m, k) for k in MOTION}, m.step)
            if bad:
                from agglo.errors import InputError
                raise InputError(f"{sc.src}: the run went unstable at step {m.step} ({bad}): a body force, speed or "
                                 "time step too large for the contacts? " + (
                                     f"the checkpoint of step {self.saved_step} is kept"
                                     if self.saved_step is not None else "no checkpoint was written"))
            chunk = int(min(max(1, chunk * (2 if el < 0.25 else 0.5 if el > 1.0 else 1)), 1 << 20))
            if m.step % self.every == 0:
                self._frame()
            if self.ck_every and m.step % self.ck_every == 0:
                self._save()
            self._print()
        if self.frames[-1][0] != m.time:
            self._frame(force_keep=True)
        elif self.series[-1]["step"] != m.step:         # the HDF5 series always ends with the final state
            self._frame(force_keep=True, vtk=False)
        return self._finish(reason)

    # ------------------------------------------------------------------ checkpoints
    def _save(self):
        import hashlib
        import json
        from agglo.output import write_h5
        from agglo.run import checksum
        m = self.model
        phys = json.dumps(self.physics)
        meta = dict(version=CHECKPOINT_VERSION, model="criterion", step=m.step, frames=json.dumps(self.frames),
                    scene=self.scene.name, physics=phys, physics_sha256=hashlib.sha256(phys.encode()).hexdigest())
        series = {f"series_{i:05d}": dict(fr, _attrs=dict(time=fr["time"], step=fr["step"])) for i, fr in
                  enumerate(self.series)}
        groups = dict(state=dict({k: getattr(m, k) for k in STATE}, _attrs=meta), **series)
        meta["checksum"] = checksum(groups)
        write_h5(self.checkpoint_path, groups)
        self.saved_step = m.step

    def _refuse(self, msg):
        from agglo.errors import InputError
        raise InputError(f"--resume: {self.checkpoint_path}: {msg}")

    def _verified(self):
        """The checkpoint's groups, once it proved readable, complete, undamaged, of this model and physics,
        and of this scene's shapes."""
        import json
        from agglo.output import read_h5
        from agglo.run import check_record, checksum, first_difference
        path = self.checkpoint_path
        if not os.path.isfile(path):
            self._refuse("no checkpoint (set output.checkpoint_every to write one)")
        try:
            d = read_h5(path)
        except Exception as e:          # any damage: h5py/HDF5 raise OSError, KeyError, ValueError, ...
            self._refuse(f"unreadable, truncated or not a checkpoint ({type(e).__name__}: "
                         f"{' '.join(str(e).split())[:100]})")
        st = d.get("state")
        meta = dict(st.get("_attrs", {})) if isinstance(st, dict) else {}
        if meta.get("model") != "criterion":
            self._refuse("not a checkpoint of the criterion model (resume it with the collision model that "
                         "wrote it)")
        if meta.get("version") != CHECKPOINT_VERSION:
            self._refuse(f"format version {meta.get('version')!r}; this agglo reads version {CHECKPOINT_VERSION} "
                         "(rerun from the start)")
        missing = [k for k in STATE if k not in st]
        if missing:
            self._refuse(f"incomplete: no {', '.join(missing)}")
        if meta.pop("checksum", None) != checksum(d):
            self._refuse("checksum mismatch: the file was changed or damaged after it was written")
        try:
            then = json.loads(meta["physics"])
        except (KeyError, ValueError, TypeError):
            self._refuse("no readable scene physics")
        now = json.loads(json.dumps(self.physics))
        if then != now:
            where, a, b = first_difference(then, now)
            self._refuse(f"written for another scene: {where} was {a!r}, the scene now gives {b!r} "
                         "(resume needs the same physics; start a new run for the edited scene)")
        m = self.model
        for k in STATE:
            want, got = getattr(m, k), np.asarray(st[k])
            if got.shape != want.shape or got.dtype != want.dtype:
                self._refuse(f"state fails its invariants: {k} is {got.dtype}{list(got.shape)}, the scene needs "
                             f"{want.dtype}{list(want.shape)}")
        step = meta.get("step")
        if not isinstance(step, (int, np.integer)):
            self._refuse(f"state fails its invariants: step {step!r} is not a whole number")
        if not 0 <= step <= self.total:
            self._refuse(f"state fails its invariants: step {int(step)} is outside [0, {self.total}] (the run's end)")
        bad = check_state(m, st, int(step)) or check_record(meta, d, int(step) * m.h, every_frame=False)
        if bad:
            self._refuse(f"state fails its invariants: {bad}")
        return d

    def _load(self):
        import json
        from agglo.run import series_of
        d = self._verified()
        st, m = d["state"], self.model
        for k in STATE:
            getattr(m, k)[...] = st[k]
        m.step = self.saved_step = int(st["_attrs"]["step"])
        self.frames = [tuple(f) for f in json.loads(st["_attrs"]["frames"])]
        self.series = series_of(d)
        self.stream.write(f"resumed from {self.checkpoint_path} at step {m.step} (t = {m.time:.4e} s)\n")

    def _print(self, force=False):
        if not self.progress:
            return
        now = time.perf_counter()
        if not force and now - self.last_print < 1.0:
            return
        self.last_print = now
        m = self.model
        el = now - self.wall0
        frac = min(1.0, m.step / self.total)
        eta = el / frac * (1 - frac) if frac > 0 else float("nan")
        c = m.event_counts()
        self.stream.write(f"\r t = {m.time:.3e} s  step {m.step}/{self.total}  free {int(m.nfree[0])}  deposited "
                          f"{c['sticks_on_walls'] + c['sticks_on_deposit']}  (injected {c['injected']})  "
                          f"rebounds {c['rebounds']}  ETA {eta:6.1f} s   ")
        self.stream.flush()

    def _frame(self, force_keep=False, vtk=True):
        from agglo.analysis import analyse
        from agglo.output import write_pvd, write_vtu
        m, sc = self.model, self.scene
        v = m.view()
        stats, lab = analyse(v, self.injected())
        a = np.nonzero(v.alive)[0]
        k = len(self.frames)
        name = None
        if sc.out_vtk and vtk:
            lines = None
            if sc.out_contacts and len(v.pairs):
                remap = -np.ones(v.N, np.int64)
                remap[a] = np.arange(len(a))
                lines = remap[v.pairs]
            name = f"frame_{k:05d}.vtu"
            write_vtu(os.path.join(self.out, name), m.x[a], dict(
                radius=m.r[a], velocity=m.v[a], spin=v.w[a], agglomerate_id=lab["agglomerate"][a],
                coordination=lab["coordination"][a], deposited=lab["deposited"][a].astype(np.int64)), lines)
            write_pvd(os.path.join(self.out, "frames.pvd"), self.frames + [(m.time, name)])
        if vtk:
            self.frames.append((m.time, name))
        if force_keep or m.step % self.keep_every == 0:
            self.series.append(dict(time=m.time, step=m.step, id=a, x=m.x[a].copy(), v=m.v[a].copy(),
                                    w=v.w[a].copy(), r=m.r[a].copy(), rho=m.m[a] / (4 / 3 * np.pi * m.r[a] ** 3),
                                    mat=m.mat[a].copy(), agglomerate=lab["agglomerate"][a].copy(),
                                    deposited=lab["deposited"][a].copy(), contacts=stats["contacts"],
                                    kinetic=float(0.5 * (m.m[a] * (m.v[a] ** 2).sum(1)).sum())))

    def _finish(self, reason):
        from agglo.analysis import analyse
        from agglo.io import write_json
        from agglo.output import plots, write_h5
        m, sc = self.model, self.scene
        self._print(force=True)
        if self.progress:
            self.stream.write("\n")
        if sc.out_hdf5:
            write_h5(os.path.join(self.out, "timeseries.h5"), {
                f"frame_{i:05d}": dict(fr, _attrs=dict(time=fr["time"], step=fr["step"])) for i, fr in
                enumerate(self.series)})
        v = m.view()
        stats, lab = analyse(v, self.injected())
        ev = m.event_counts()
        summary = dict(scene=sc.name, collisions="criterion", stopped_by=reason, time_s=m.time, steps=m.step,
                       dt=m.h, dt_from=m.h_from, wall_time_s=time.perf_counter() - self.wall0,
                       escaped=ev["escaped"], **stats, events=ev, energy=None, selection=self.report)
        write_json(os.path.join(self.out, "summary.json"), summary)
        if sc.out_png:
            plots(os.path.join(self.out, "deposit.png"), v, stats, lab)
        return summary


def run(scene, out, progress=True, always_stick=False, resume=False):
    """Run a scene with the criterion model; returns the summary dict (also in OUT/summary.json)."""
    return CriterionRun(scene, out, progress=progress, always_stick=always_stick, resume=resume).run()


def run_cli(scene, args):
    """``agglo run SCENE --collisions criterion``: the selection line, the progress line, the summary."""
    from agglo.io import json_text
    r = CriterionRun(scene, args.out, progress=not args.quiet, always_stick=False, resume=args.resume)
    rep = r.report
    if not args.quiet:
        print(f"scene {rep['scene']}: collisions = criterion; dt = {rep['dt']:.3e} s ({STEP_FRACTION:g} x "
              f"{rep['dt_from']}); flow {rep['flow']}; {rep['walls']} wall(s), {rep['sources']} source(s), "
              f"{rep['capacity']} particles" + (f"; not used: {', '.join(rep['ignored'])}" if rep['ignored'] else "")
              + (f"; not represented (the default DEM's fit is used): {', '.join(rep['not_represented'])}"
                 if rep['not_represented'] else ""), flush=True, file=sys.stderr if args.json else sys.stdout)
    s = r.run()
    if args.json:
        print(json_text(s, other=str))
        return
    ev = s["events"]
    print(f"stopped by {s['stopped_by']} at t = {s['time_s']:.4e} s after {s['steps']} steps "
          f"({s['wall_time_s']:.1f} s wall)")
    from agglo.output import outcome_phrase
    made = outcome_phrase(s) + (f"; merges {ev['merges']}" if s["capture_efficiency"] is None else "")
    print(f"injected {s['particles_injected']}, {made}, escaped {s['escaped']}, rebounds {ev['rebounds']}, "
          f"blocked injections {ev['blocked_injections']}, mean coordination {s['mean_coordination']:.2f}")
    print(f"outputs in {os.path.abspath(args.out)}: frames.pvd, "
          + ("timeseries.h5, " if scene.out_hdf5 else "") + "summary.json"
          + (", deposit.png" if scene.out_png else ""))
