"""The many-body adhesive DEM engine (the contact laws are the pair engine's, composed the same way).

Method: velocity Verlet (kick-drift-kick) with a fixed step for translation and rotation; dampers see the
predictor ``v + a dt``, springs advance with the drift velocity (as in the pair engine). A bond forms when a
listed pair first overlaps (its contact parameters are computed then, from the two radii and materials)
and breaks when delta falls to delta_break; the stored energy is measured from where the touch was seen,
so the late touch inside a fixed step is a timing error, not created energy. Forces are computed per
pair into per-pair buffers, then each particle gathers its own: no scatter, no race. Both loops run over
fixed blocks (prange over blocks) and every sum is taken in block order, so the result is the same for
any thread count. Two passes per step: pairs, then particles (gather, closing half kick, and the next
step's opening half kick and drift); see templates/contacts.py (the pair pass, which depends on the
contact models alone) and templates/many.py (the particle pass and the step loop, with the scene's pieces).

Energy: the kick-drift-kick work of every mechanism (both half kicks, as in the pair engine) and of the
body forces is accumulated; with the slip dissipation, the energy left at bond breaks and the stiffness
work, ``KE + U + sum(D) - S - KE0 - W_body`` is the closure error (integration error only).
"""
from __future__ import annotations

import time

import numpy as np

from .contact import layout as L
from .contact.jkr import bond_reach
from .contact.wrench import NW as NMECH, W_ND, W_NEL, W_QD, W_QS, W_RD, W_RS, W_TD, W_TF, W_TS
from .errors import check_range, check_whole, real_array
from .fluid import FLOWS
from .jit import load_numba
from .materials import M_E, M_GAMMA, M_NU, RANGES, material_table, too_fast
from .partition import PB, carry_rows, cell_counts, match_pairs, pair_list, particle_pairs
from .reorder import renumber
from .state import (NREL, NRULE, NSLIP, NTOT, RULE_BREAK_OVERLAP, RULE_DAMP_FACTOR, RULE_REGION_WALLS, TOT_HYST,
                    TOT_IN, TOT_OUT, TOT_ROLL, TOT_SLIDE, TOT_SPRING, TOT_STIFF, TOT_TWIST, TRAV_REBUILD, W_BODY, Field,
                    Pairs, Particles, Tallies, Walls)
from .threads import ThreadChooser
from .walls import REGION_WALL_MODES, lammps_region_wall


# the functions of the contact passes (agglo/templates/contacts.py) that the step (templates/many.py) calls
CONTACT_PASSES = ("add_pair_pass", "boundary_velocity", "evaluate", "form_contact", "kick_drift", "max_displacement2",
                  "pair_pass", "pair_power", "wrap")
SERIAL_BELOW = 4000     # live particles below which one thread is faster than two (measured here: 3000 vs 6000)


class System:
    """All arrays of a many-body run, in the named containers of agglo/state.py, plus the compiled kernel of
    its scene's pieces: ``particles`` (Particles), ``pair_list`` (Pairs), ``wall_contacts`` (Walls),
    ``tallies`` (Tallies), ``field`` (Field). The arrays are also readable under their flat names
    (:data:`VIEWS`: ``s.x``, ``s.ph`` = ``s.pair_list.h``, ``s.wh`` = ``s.wall_contacts.h``, ...).

    ``region_walls = "lammps2025"``: the walls LAMMPS can take only as fix wall/gran/region
    (:func:`agglo.walls.lammps_region_wall`: cylinders, tilted planes) break their bonds at zero overlap, as
    LAMMPS 22 Jul 2025's region walls do (templates/many.py break_at_zero_overlap); "agglo" (default): at
    break_at, as every contact.

    ``renumber``: put the particles in cell order at every list build (agglo/reorder.py; ``ids[slot]`` is then
    the id a particle was added with, :meth:`live_by_id` the live slots in id order). A scene's system has it
    on; off (the default here) keeps slot = the index ``add`` returned."""

    def __init__(self, capacity, materials, box_lo, box_hi, periodic, walls=(), wall_materials=(),
                 sel=None, flow=None, flow_params=(), grid=None, gravity=None, gas=None, brownian=False,
                 finite_re=False, break_at="overlap", damping_mass="effective", region_walls="agglo", dt=1e-9,
                 skin=None, seed=0, renumber=False):
        from .contact import BREAK_MODES, DAMPING_MASS, DEFAULT_SELECTION
        from .contact.damping import mass_factor
        for key, val, allowed in (("region_walls", region_walls, REGION_WALL_MODES), ("break_at", break_at, BREAK_MODES),
                                  ("damping_mass", damping_mass, DAMPING_MASS)):
            if val not in allowed:
                raise ValueError(f"{key} {val!r} is not one of {', '.join(allowed)}")
        lo, hi = check_box(box_lo, box_hi, periodic)
        check_whole("System: capacity", capacity)
        dt = check_range("System: dt", dt, 0.0, None, unit="s")
        if not len(materials):
            raise ValueError("System: no materials (give at least one agglo.Material)")
        self.N = int(capacity)
        self.hi = hi
        wgeom = np.array(walls, dtype=np.float64).reshape(-1, 8)
        self.sel = dict(sel or DEFAULT_SELECTION)
        self.pieces = dict(walls=len(wgeom) > 0, gravity=gravity is not None, drag=flow is not None,
                           brownian=bool(brownian), finite_re=bool(finite_re and flow is not None),
                           lammps_region_walls=region_walls == "lammps2025" and any(map(lammps_region_wall, wgeom)))
        self.contact_kernel, self.kernel = step_kernels(
            self.sel, flow, HAS_WALLS=self.pieces["walls"], HAS_GRAVITY=self.pieces["gravity"],
            HAS_DRAG=self.pieces["drag"], HAS_BROWNIAN=self.pieces["brownian"], FINITE_RE=self.pieces["finite_re"],
            HAS_BODY=self.pieces["gravity"] or self.pieces["drag"] or self.pieces["brownian"])
        rules = np.zeros(NRULE)
        rules[RULE_BREAK_OVERLAP] = break_at == "overlap"
        rules[RULE_DAMP_FACTOR] = mass_factor(damping_mass)
        rules[RULE_REGION_WALLS] = self.pieces["lammps_region_walls"]
        self.flow = flow
        self.field = Field(
            mp=material_table(materials), lo=lo, Lb=hi - lo, periodic=np.asarray(periodic, dtype=np.bool_),
            gvec=np.asarray(gravity if gravity is not None else (0, 0, 0), float),
            fp=np.array(flow_params, dtype=np.float64).reshape(-1) if flow else np.zeros(3),
            grid=np.asarray(grid, dtype=np.float64) if grid is not None else np.zeros((2, 2, 2, 3)),
            gas=np.asarray(gas if gas is not None else (1.81e-5, 66e-9, 1.2, 293.15), float),  # GAS_MU .. GAS_T
            seed=int(seed), rules=rules)
        self.dt = float(dt)
        self.skin = skin
        N, NWl = self.N, len(wgeom)
        z3 = lambda: np.zeros((N, 3))
        self.particles = Particles(x=z3(), v=z3(), w=z3(), F=z3(), T=z3(), fb=z3(), r=np.ones(N), invm=np.ones(N),
                                   invI=np.ones(N), mat=np.zeros(N, np.int64), alive=np.zeros(N, np.bool_), xref=z3())
        # per-block wall/body power sums (only when the scene has walls or body forces)
        nbw = (N + PB - 1) // PB if self.pieces["walls"] or self.pieces["gravity"] or self.pieces["drag"] \
            or self.pieces["brownian"] else 0
        self.wall_contacts = Walls(
            geom=wgeom, mat=np.array(wall_materials, dtype=np.int64).reshape(-1), h=np.zeros((N, NWl, L.NH)),
            p=np.zeros((N, NWl, L.NP)), g=np.zeros((N, NWl, L.NG)), n=np.zeros((N, NWl, 3)),
            rel=np.zeros((N, NWl, NREL)), slip=np.zeros((N, NWl, NSLIP)), part=np.zeros((nbw, NMECH + 1)))
        self.tallies = Tallies(work=np.zeros(NMECH + 1), totals=np.zeros(NTOT), trav=np.zeros(2), dbuf=np.zeros(N),
                               busy=np.zeros(N, np.bool_))
        self.pair_list = self.new_pairs(np.zeros((0, 2), np.int64))
        self.step = 0
        self.time = 0.0
        self.ke0 = None
        self.rebuilds = 0
        self.count = 0                  # particles ever added
        self.threads = ThreadChooser()
        self.renumber = bool(renumber)  # (see the class docstring); ids[slot] = the particle's id
        self.bonded_first = True       # the pairs in contact first at each build (contact_order)
        self.ids = np.arange(N)

    @property
    def seed(self):
        return self.field.seed

    # ------------------------------------------------------------------ particles
    def add(self, x, v, r, rho, mat=0, w=None):
        """Add particles (arrays: x, v (n, 3), r (n,), rho and mat one per particle or one for all, w (n, 3)
        or None). Returns their ids (their slots until a renumbering, System.ids). Each value is checked
        (:func:`check_particles`: shapes, finite, radius, speed and density in their ranges, a defined
        material, inside the box); overlaps are not (a loaded deposit overlaps by its bonds; scenes refuse
        overlapping placements)."""
        x, v, r, rho, mat, w = check_particles(x, v, r, rho, mat, w, len(self.mp), self.lo, self.hi)
        n = len(r)
        idx = np.arange(self.count, self.count + n)
        if idx[-1] >= self.N if n else False:
            raise ValueError(f"capacity {self.N} exceeded")
        self.x[idx], self.v[idx], self.r[idx] = x, v, r
        if w is not None:
            self.w[idx] = w
        m = 4.0 / 3.0 * np.pi * r ** 3 * rho
        self.invm[idx] = 1.0 / m
        self.invI[idx] = 1.0 / (0.4 * m * r * r)
        self.mat[idx] = mat
        self.alive[idx] = True
        self.count += n
        if self.ke0 is not None:        # injected during the run: its kinetic energy enters the budget
            self.totals[TOT_IN] += float(0.5 * ((self.v[idx] ** 2).sum(1) * m).sum())
        self.rebuild()
        return idx

    def remove(self, idx):
        """Take particles out (outflow). Their kinetic energy and the energy stored in their contacts leave
        the budget as 'energy out'; their bonds are released on purpose. ``idx``: live slots."""
        idx = np.atleast_1d(idx)
        if idx.dtype.kind not in "iu" or idx.ndim != 1 or np.any((idx < 0) | (idx >= self.N)) \
                or not self.alive[idx].all():
            raise ValueError(f"System.remove: {idx.tolist()!r} are not all slots of live particles "
                             f"(whole numbers in [0, {self.N}))")
        gone = np.zeros(self.N, bool)
        gone[idx] = True
        out = 0.5 * ((self.v[idx] ** 2).sum(1) / self.invm[idx]).sum() \
            + 0.5 * ((self.w[idx] ** 2).sum(1) / self.invI[idx]).sum()
        if len(self.pairs):
            hit = (gone[self.pairs[:, 0]] | gone[self.pairs[:, 1]]) & (self.ph[:, L.H_BOND] > 0)
            out += self.pg[hit][:, [L.G_UN, L.G_UT, L.G_UR, L.G_UQ]].sum()
            self.ph[hit] = 0.0
            self.pg[hit] = 0.0
        if self.wh.shape[1]:
            wb = self.wh[idx][..., L.H_BOND] > 0
            out += self.wg[idx][wb][:, [L.G_UN, L.G_UT, L.G_UR, L.G_UQ]].sum()
        self.totals[TOT_OUT] += float(out)
        self.alive[idx] = False
        self.v[idx] = 0.0
        self.w[idx] = 0.0
        self.wh[idx] = 0.0
        self.wg[idx] = 0.0
        self.rebuild()

    # ------------------------------------------------------------------ neighbour list
    def reach(self, rmax=None):
        """Gap up to which a pair is listed: the largest JKR break distance, with margin, plus the skin (set
        at the first build from the live particles' largest radius). ``rmax``: that of a particle yet to come
        (the skin is then not set)."""
        build = rmax is None
        if build:
            live = self.r[self.alive] if self.alive.any() else self.r[:1]
            rmax = float(live.max())
        dC = self.break_reach(rmax)
        skin = self.skin if self.skin is not None else max(0.1 * rmax, 4 * dC)
        if build:
            self.skin = skin
        return 1.5 * dC + skin, rmax

    def break_reach(self, rmax):
        """The largest JKR break distance delta_C of spheres up to radius ``rmax``: delta_C grows with R and
        gamma and falls with E*, so the largest equal pair of the softest, stickiest material bounds it."""
        mp = self.mp
        gmax = float(mp[:, M_GAMMA].max())
        Emin = float((mp[:, M_E] / (1 - mp[:, M_NU] ** 2)).min()) / 2
        return bond_reach(rmax / 2, Emin, gmax)

    def check_box(self, rmax=None):
        """The cell edge 2 r_max + reach of the neighbour list (``rmax``: see :meth:`reach`); ValueError if a
        periodic box edge is below twice it (a particle would meet its own image)."""
        reach, rmax = self.reach(rmax)
        cell = 2 * rmax + reach
        for k in range(3):
            if self.periodic[k] and self.Lb[k] < 2 * cell:
                raise ValueError(f"periodic box edge {self.Lb[k]:.3g} m on axis {'xyz'[k]} is below twice the "
                                 f"interaction cutoff {cell:.3g} m (2 r_max + break reach + skin)")
        return reach, rmax, cell

    def new_pairs(self, ij, carried=False):
        """A Pairs container for the listed pairs ``ij`` (P, 2), zeroed; ``carried``: h, p, g, n are left unset,
        for a caller that fills every row (the history carried at a build)."""
        P = len(ij)
        start, idx, sgn, own = particle_pairs(ij, self.N)
        make = np.empty if carried else np.zeros
        return Pairs(ij=ij, h=make((P, L.NH)), p=make((P, L.NP)), g=make((P, L.NG)), n=make((P, 3)),
                     f=np.zeros((P, 3)), ti=np.zeros((P, 3)), tj=np.zeros((P, 3)), rel=np.zeros((P, NREL)),
                     bond=np.zeros(P, np.bool_),                             # bond = h[:, H_BOND] > 0 (pair_pass)
                     part=np.zeros(((P + PB - 1) // PB, NMECH + NSLIP)),     # per-block power and slip sums
                     start=start, idx=idx, sgn=sgn, own=own)

    def rebuild(self):
        reach, rmax, cell = self.check_box()
        nc = cell_counts(self.Lb, self.periodic, cell, int(self.alive.sum()))
        if self.renumber:
            renumber(self, nc)
        new = pair_list(self.x, self.r, self.alive, self.lo, self.Lb, self.periodic, reach, nc)
        self.fold_pair_tallies()
        old = self.pair_list
        old_order = np.argsort(old.ij[:, 0] * self.N + old.ij[:, 1])     # (the keys are distinct)
        src = match_pairs(old.ij, old_order, new, self.N)                # sorted new pair -> old row, or -1
        bond = np.zeros(len(new), np.bool_)
        listed = src >= 0
        bond[listed] = old.h[src[listed], L.H_BOND] > 0
        perm = contact_order(bond) if self.bonded_first else np.arange(len(new))  # row q: sorted pair perm[q]
        C = self.new_pairs(np.ascontiguousarray(new[perm]), carried=True)
        rows = src[perm]
        for a, b in ((old.h, C.h), (old.p, C.p), (old.g, C.g), (old.n, C.n)):
            carry_rows(rows, a, b)
        C.bond[:] = bond[perm]
        lost = int(old.h[:, L.H_BOND].sum() - C.h[:, L.H_BOND].sum()) if len(old.h) else 0
        if lost:
            raise RuntimeError(f"{lost} bonded pairs fell out of the neighbour list (cutoff too short)")
        self.pair_list = C
        self.xref[:] = self.x
        self.trav[:] = 0.0
        self.rebuilds += 1

    def fold_pair_tallies(self):
        C, W, t = self.pair_list, self.wall_contacts, self.totals
        t[TOT_HYST] += C.rel[:, 0].sum() + W.rel[..., 0].sum()
        t[TOT_SPRING] += C.rel[:, 1].sum() + W.rel[..., 1].sum()
        t[TOT_SLIDE:TOT_SLIDE + NSLIP] += W.slip.reshape(-1, NSLIP).sum(0)     # (the pairs' go there each step)
        for a in (C.rel, W.rel, W.slip):
            a[:] = 0

    # ------------------------------------------------------------------ time stepping
    def run(self, nsteps):
        """Advance nsteps (rebuilding the neighbour list whenever a particle moved skin/2). Below
        SERIAL_BELOW live particles the kernels run on one thread: there the cost of starting and joining
        the threads twice a step exceeds the work (COAG2K: 0.0148 us per particle-step on one thread,
        0.0182 on two). The result does not depend on the thread count."""
        nsteps = check_whole("System.run: nsteps", nsteps)
        if not self.alive.any():                # nothing to move: the clock runs on
            self.step += nsteps
            self.time = self.step * self.dt
            return
        if self.ke0 is None:
            self.ke0 = self.kinetic()
            self._first_forces()
        numba = load_numba()
        threads = numba.get_num_threads()
        most = 1 if int(self.alive.sum()) < SERIAL_BELOW else threads
        try:
            self._run(nsteps, most)
        finally:
            numba.set_num_threads(threads)
        if not (np.isfinite(self.x).all() and np.isfinite(self.v).all() and np.isfinite(self.w).all()):
            raise RuntimeError("positions or velocities became NaN or inf")    # (agglo.run: one line, the step)
        fast = too_fast(self.v[self.alive])     # past the contact model's range: stopped here, not only on resume
        if fast:
            raise RuntimeError(fast)

    def _run(self, nsteps, most):
        done = 0
        k = self.kernel
        while done < nsteps:
            # stretches end at multiples of threads.CHUNK steps, each on the thread count that pays (agglo/threads.py)
            n = self.threads.begin(self.step, nsteps - done, most, self.count)
            t0 = time.perf_counter()
            s = k.advance(n, self.step, self.dt, self.skin, self.particles, self.pair_list, self.wall_contacts,
                          self.tallies, self.field)
            self.threads.end(s, time.perf_counter() - t0)
            done += s
            self.step += s
            self.time = self.step * self.dt
            if self.trav[TRAV_REBUILD]:
                self.rebuild()

    def _first_forces(self):
        """Forces at the initial state: both passes with no kick and no spring advance (dt = 0 there)."""
        k = self.kernel
        zero = np.zeros_like(self.F)
        tp = k.pair_pass(self.particles._replace(F=zero, T=zero), self.pair_list, self.field, 0.0, 0.0, 0)
        k.add_pair_pass(tp, self.work, self.totals, 0.0)
        self.F[:], self.T[:], self.busy[:] = 0.0, 0.0, False
        k.particle_pass(self.particles, self.pair_list, self.wall_contacts, self.dbuf, self.busy, self.field,
                        self.step, self.dt, False, 0)

    # ------------------------------------------------------------------ diagnostics
    def live_by_id(self):
        """Slots of the live particles in id order (``ids[slot]``; slots are renumbered in cell order at list
        builds, agglo/reorder.py): what every per-particle output lists, so its rows do not depend on the
        numbering."""
        a = np.nonzero(self.alive)[0]
        return a[np.argsort(self.ids[a], kind="stable")]

    def slot_of(self, ids):
        """The slots of the particles with these ids (``ids`` as ``add`` returned them)."""
        inv = np.empty(self.N, np.int64)
        inv[self.ids] = np.arange(self.N)
        return inv[np.asarray(ids)]

    def kinetic(self):
        a = self.alive
        return float(0.5 * ((self.v[a] ** 2).sum(1) / self.invm[a]).sum()
                     + 0.5 * ((self.w[a] ** 2).sum(1) / self.invI[a]).sum())

    def momentum(self):
        a = self.alive
        return (self.v[a] / self.invm[a, None]).sum(0)

    def contacts(self):
        return int(self.ph[:, L.H_BOND].sum()) + int(self.wh[..., L.H_BOND].sum())

    def energy(self):
        """The energy budget (J) and its closure error relative to the initial kinetic energy."""
        self.fold_pair_tallies()
        bonded = self.ph[:, L.H_BOND] > 0
        wb = self.wh[..., L.H_BOND] > 0
        U = float(self.pg[bonded][:, [L.G_UN, L.G_UT, L.G_UR, L.G_UQ]].sum()
                  + self.wg[wb][:, [L.G_UN, L.G_UT, L.G_UR, L.G_UQ]].sum())
        W = self.work
        diss = dict(normal_damping=-W[W_ND], tangential_damping=-W[W_TD],
                    sliding=self.totals[TOT_SLIDE] - W[W_TF], rolling=self.totals[TOT_ROLL] - W[W_RD],
                    twisting=self.totals[TOT_TWIST] - W[W_QD], adhesion_hysteresis=self.totals[TOT_HYST],
                    springs_at_break=self.totals[TOT_SPRING])
        ke = self.kinetic()
        ke0 = self.ke0 if self.ke0 is not None else ke
        t = self.totals
        closure = ke + U + sum(diss.values()) - t[TOT_STIFF] - ke0 - W[W_BODY] + t[TOT_OUT] - t[TOT_IN]
        scale = max(ke0 + t[TOT_IN], abs(W[W_BODY]), 1e-300)
        return dict(initial=ke0, kinetic=ke, elastic=U, dissipated={k: float(v) for k, v in diss.items()},
                    stiffness_work=float(t[TOT_STIFF]), body_force_work=float(W[W_BODY]),
                    energy_in_injected=float(t[TOT_IN]), energy_out_removed=float(t[TOT_OUT]),
                    conservative_work=float(W[W_NEL] + W[W_TS] + W[W_RS] + W[W_QS]),
                    closure_error=float(closure / scale), closure_error_J=float(closure))


def step_functions(contacts, flow=None):
    """What the step's template (templates/many.py) binds besides its constants: the flow (by name; the
    uniform stub when there is none) and the contact passes of module ``contacts``."""
    return {"flow": FLOWS[flow or "uniform"], **{f: getattr(contacts, f) for f in CONTACT_PASSES}}


def step_kernels(sel, flow=None, **pieces):
    """The two kernel modules of a scene (agglo.kernels.generate): the contact passes of the contact models
    ``sel`` (templates/contacts.py, the law inlined), shared by every scene with those models, and the step of
    the scene's ``pieces`` (HAS_WALLS ... FINITE_RE; templates/many.py), which calls them. Returns both."""
    from .kernels import generate
    contacts = generate("contacts", sel, inline=True)
    return contacts, generate("many", sel, functions=step_functions(contacts, flow), inline=True, law=False, **pieces)


def check_box(lo, hi, periodic):
    """(lo, hi) as float arrays of three finite coordinates with lo < hi, and three periodic flags; else
    ValueError in one line."""
    try:
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"System: box corners {lo!r}, {hi!r} are not three numbers each") from None
    if lo.shape != (3,) or hi.shape != (3,) or len(periodic) != 3:
        raise ValueError(f"System: box corners and periodic flags need three values each (got {lo.shape}, "
                         f"{hi.shape}, {len(periodic)})")
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo < hi).all()):
        raise ValueError(f"System: box {lo.tolist()} .. {hi.tolist()} m needs finite corners with lo < hi on "
                         "every axis")
    return lo, hi


def check_particles(x, v, r, rho, mat, w, nmat, lo, hi):
    """The arguments of :meth:`System.add` as arrays of the engine's types, each value checked: r (n,) in
    RANGES['radius']; x, v (and w when given) (n, 3) and finite; |v| at most RANGES['speed']'s largest; rho
    (one, or one per particle) in RANGES['rho'] or FIXED_BODY_RHO; mat (one, or one per particle) whole
    numbers in [0, nmat); x inside the box [lo, hi] on every axis. Else ValueError in one line naming the
    first bad value and its range."""
    from .materials import FIXED_BODY_RHO

    def floats(a, name, shape, one_for_all=False):
        a = real_array(a, f"System.add: {name} is not numbers (in SI units)")
        if one_for_all and a.ndim == 0:
            a = np.broadcast_to(a, shape)
        if a.shape != shape:
            raise ValueError(f"System.add: {name} has shape {a.shape}, need {shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"System.add: {name} holds NaN or inf")
        return a

    r = floats(np.atleast_1d(r), "r", (np.size(r),))
    n = len(r)
    x, v = floats(np.atleast_2d(x), "x", (n, 3)), floats(np.atleast_2d(v), "v", (n, 3))
    w = None if w is None else floats(np.atleast_2d(w), "w", (n, 3))
    rho = floats(rho, "rho", (n,), one_for_all=True)
    speed = np.sqrt((v * v).sum(1))
    (rlo, rhi), vmax, (dlo, dhi) = RANGES["radius"][:2], RANGES["speed"][1], RANGES["rho"][:2]
    for bad, value, what in (
            (~((r >= rlo) & (r <= rhi)), r, f"radius {{}} m is outside [{rlo:g}, {rhi:g}] m"),
            (speed > vmax, speed, f"speed {{}} m/s is above {vmax:g} m/s, the fastest impact the contact model takes"),
            (~(((rho >= dlo) & (rho <= dhi)) | (rho == FIXED_BODY_RHO)), rho,
             f"density {{}} kg/m^3 is outside [{dlo:g}, {dhi:g}] kg/m^3"),
            (~((x >= lo) & (x <= hi)).all(1), x, f"position {{}} m is outside the box {lo.tolist()} .. {hi.tolist()} m")):
        if bad.any():
            k = int(np.argmax(bad))
            shown = value[k].tolist() if value.ndim == 2 else float(value[k])
            raise ValueError(f"System.add: particle {k}'s " + what.format(shown))
    mat = np.asarray(mat)
    mat = np.broadcast_to(mat, (n,)) if mat.ndim == 0 else mat
    if mat.shape != (n,) or mat.dtype.kind not in "iu" or np.any((mat < 0) | (mat >= nmat)):
        raise ValueError(f"System.add: mat {mat.tolist()!r} is not one whole number in [0, {nmat}) (a row of the "
                         "materials) for all or for each particle")
    return x, v, r, rho, mat.astype(np.int64), w


# the flat names of the containers' arrays (the System API of the benchmarks, tests, analysis and output)
VIEWS = dict(
    **{k: ("particles", k) for k in Particles._fields},
    pairs=("pair_list", "ij"), ph=("pair_list", "h"), pp=("pair_list", "p"), pg=("pair_list", "g"),
    pn=("pair_list", "n"), pf=("pair_list", "f"), pti=("pair_list", "ti"), ptj=("pair_list", "tj"),
    prel=("pair_list", "rel"), pbond=("pair_list", "bond"), ppart=("pair_list", "part"),
    wgeom=("wall_contacts", "geom"), wmat=("wall_contacts", "mat"), wh=("wall_contacts", "h"),
    wpp=("wall_contacts", "p"), wg=("wall_contacts", "g"), wn=("wall_contacts", "n"), wrel=("wall_contacts", "rel"),
    wslip=("wall_contacts", "slip"), wpart=("wall_contacts", "part"),
    **{k: ("tallies", k) for k in Tallies._fields},
    **{k: ("field", k) for k in ("mp", "lo", "Lb", "periodic", "gvec", "fp", "grid", "gas")},
)


def contact_order(bond):
    """The order of the listed pairs at a build: row q of the new list is sorted pair ``perm[q]``. Each run of
    PB rows (a block of the pair loops) holds its even share of the bonded pairs first, then its share of
    the pairs that are apart, each part in key order. So the pair pass reads the rows of the pairs in
    contact in runs instead of picking them one by one out of the whole list, and every block, so every
    thread, gets its share of them (``python benchmarks/pair_order.py``)."""
    nvb = max(1, (len(bond) + PB - 1) // PB)
    on, off = np.flatnonzero(bond), np.flatnonzero(~bond)
    rows = np.concatenate([on, off])
    block = np.concatenate([np.arange(len(on)) * nvb // max(len(on), 1),
                            np.arange(len(off)) * nvb // max(len(off), 1)])
    apart = np.concatenate([np.zeros(len(on), np.int64), np.ones(len(off), np.int64)])
    return rows[np.lexsort((rows, apart, block))]


def _view(container, field):
    return property(lambda s: getattr(getattr(s, container), field), doc=f"``{container}.{field}``")


for _name, (_c, _f) in VIEWS.items():
    setattr(System, _name, _view(_c, _f))
