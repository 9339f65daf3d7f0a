"""Scenes: a TOML file (or the same dict in Python) naming materials, particles or sources, walls, forces,
flow, periodicity, contact sub-models, run length and outputs. ``Scene.build()`` validates everything,
reports what it selected, and compiles the kernels of exactly those pieces (agglo.engine.step_kernels).

Sections and keys (SI units; every key is checked, unknown keys are refused)::

    [scene]    name, dt (default: from the contact physics), steps_per_period (30), seed (0)
    [domain]   lo, hi (3-vectors), periodic (3 booleans), outflow (remove particles leaving a
               non-periodic face; default true)
    [models]   damping, sliding, rolling, twisting ("viscous"/"spring" or "none"), break_at, damping_mass,
               region_walls ("agglo", default: every wall breaks at break_at; "lammps2025": cylinders and
               tilted planes break at zero overlap, as LAMMPS 2025's fix wall/gran/region, see
               agglo.walls.lammps_region_wall), collisions ("dem": the full contact model, default;
               "criterion": the fitted criterion as an event model, criteria.collisions)
    [[materials]]  name, E, nu, rho, gamma, e0, mu, xi_crit (defaults: agglo.Material())
    [[particles]]  file (npz with x, v, radius[, density]) | positions, radius (one or per particle),
                   velocity (one or per particle); material, density
    [[sources]]    region = {lo, hi} (a plane when one extent is zero), rate (1/s), count, start (s),
                   size = {dist = "mono", radius} | {dist = "lognormal", median, gsd}, velocity = "flow" | [3]
    [[walls]]      type = "plane" {point, normal} | "box" {lo, hi} | "cylinder" {point, axis, radius}; material
    [forces]   gravity = [3]
    [fluid]    flow = "uniform" {velocity} | "shear" {rate, gradient_axis, flow_axis} |
               "stagnation" {strain_rate, normal_axis, tangential_axis, wall_position, origin} |
               "cylinder" {velocity, radius, center} | "grid" {file: npz with origin, spacing, u};
               viscosity, mean_free_path, density, temperature, finite_re, brownian
    [output]   every (steps), vtk, contacts (lines in the VTK), hdf5, png, checkpoint_every (steps)
    [stop]     time, steps (at least one: the bound on the run length), settled (stop earlier when no
               free particle is left), injected (stop earlier when the sources are exhausted and
               everything has settled)

Validation (one line naming the file, the key and the value; :class:`SceneError`, exit 2 from the CLI):

- types: numbers are TOML numbers (a quoted ``"1e-9"`` is refused, so are booleans where numbers
  belong), integers (steps, counts, seed) are whole numbers, booleans are ``true``/``false``, vectors have
  exactly 3 (``center``: 2) numbers, choices are one of the listed strings; NaN and inf are refused;
- ranges: radii in [RADIUS_MIN, RADIUS_MAX] (continuum JKR contact needs radii above a nanometre), a given
  dt at most the fastest contact period (checked when the scene is built, where contacts can happen;
  above a quarter of it a warning), the
  material ranges of :class:`agglo.Material`, densities > 0, rates, viscosity, temperature, strain rate
  > 0, gsd in [1, GSD_MAX], counts >= 1; a run of at most MAX_STEPS steps;
- consistency: domain hi > lo; box walls hi > lo; wall normals and cylinder axes non-zero; no wall listed
  twice (the same side of the same plane, a box face on it, or the same cylinder); material names
  unique and defined; initial particles inside a non-periodic domain with their whole radius, clear of
  every wall and of each other; source regions inside the domain (a sphere's radius inside each
  non-periodic face) and on the particle side of every plane wall; sources starting before the stop;
  plane walls (box faces) facing along no periodic axis, cylinders along a periodic axis or square to it
  and then inside the domain along it, and every plane with the domain partly on its particle side (and,
  with outflow, partly behind it); ``settled``/``injected`` only with a wall to settle on
  (and ``injected`` only with sources); a flow that varies along an axis (shear: its gradient axis;
  stagnation: its normal and tangential axes; cylinder: x and y) cannot be periodic along it (the flow
  is not periodic there); fluid keys that the chosen flow does not use are refused; the smallest radius
  must be resolvable in float64 at the domain's coordinates (``r >= 1e-9 max|x|``);
- size: the particle arrays must fit in half the machine's memory (MEMORY_PER_PARTICLE bytes per
  particle plus the wall-contact history per particle and wall), refused before anything is allocated,
  with the memory it would need;
- files (particles, flow grid): npz read without pickles; a missing, unreadable, truncated or
  incomplete file, a wrong shape or a non-finite value is refused.
"""
from __future__ import annotations

import hashlib
import math
import numbers
import os
import sys

import numpy as np

from .errors import InputError, allowed_range
from .io import physical_memory
from .materials import RANGES, magnitudes

COLLISION_MODELS = ("dem", "criterion")
AXES = {"x": 0, "y": 1, "z": 2}
RADIUS_MIN, RADIUS_MAX = 1e-9, 1e-2          # m
GSD_MAX = 10.0
SPEED_MAX = RANGES["speed"][1]               # m/s: the fastest impact the contact model takes
MAX_TEMPERATURE = 1e4                        # K: a gas above this is a plasma
MAX_VISCOSITY = 1e3                          # Pa s: far above any fluid a particle is carried in (glycerol 1.4)
DRAG_STEPS = 10                              # steps per drag relaxation time of the quickest-relaxing particle
SIGMAS = 3                                   # a log-normal source's radii lie within median gsd^(-/+ SIGMAS)
MAX_GRAVITY = 1e8                            # m/s^2 (1e7 g): beyond any centrifuge, so a larger value is a typing error
MAX_STEPS = 10 ** 12
MAX_SCENE_BYTES = 64 * 2 ** 20                # a scene file is read whole: a device or a runaway file is refused above this
MEMORY_PER_PARTICLE = 201                    # bytes per particle slot of the engine (README, "Memory")
DEM_SECONDS_PER_PARTICLE_STEP = 2.8e-7       # the demo: 25 s once compiled for 8.8e7 particle-steps (run-time warning)
MEMORY_PER_PAIR = 632                        # bytes per listed pair (benchmarks/coag.py prints it)
FLOW_KEYS = {"uniform": {"velocity"}, "shear": {"rate", "gradient_axis", "flow_axis"},
             "stagnation": {"strain_rate", "normal_axis", "tangential_axis", "wall_position", "origin"},
             "cylinder": {"velocity", "radius", "center"}, "grid": {"file"}}
GAS_KEYS = {"viscosity", "mean_free_path", "density", "temperature", "finite_re", "brownian"}


def axis_distance(p, a, lo, hi, iterations=200):
    """The least distance from the line p + t a (|a| = 1) to a point of the box [lo, hi] (a source region,
    possibly flat): min |M (x - p)| over the box, M = I - a a^T, by projected gradient descent (a convex
    quadratic; M's eigenvalues are 0, 1, 1, so the step 1/2 = 1/Lipschitz converges in a few steps)."""
    M = np.eye(3) - np.outer(a, a)
    x = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    for _ in range(iterations):
        x = np.clip(x - M @ (x - p), lo, hi)
    return float(np.linalg.norm(M @ (x - p)))


def source_radii(size):
    """(smallest, largest) radius a source of ``size`` = ("mono", radius, 0) or ("lognormal", median, gsd)
    injects: the radius, or median gsd^(-/+ SIGMAS) (:func:`draw_radius`)."""
    kind, a, b = size
    if kind == "mono":
        return a, a
    small, large = lognormal_span(a, b)
    lo, hi = RANGES["radius"][:2]        # (the scene refuses a source beyond them; this absorbs round-off)
    return max(small, lo), min(large, hi)


def lognormal_span(median, gsd):
    """median gsd^-SIGMAS, median gsd^+SIGMAS: the radii a truncated log-normal source draws between."""
    return median / gsd ** SIGMAS, median * gsd ** SIGMAS


def draw_radius(size, rng):
    """One radius of a source: the mono radius, or median gsd^z with z a standard normal drawn by ``rng``
    and redrawn while |z| > SIGMAS (a log-normal truncated at SIGMAS standard deviations, 0.27 % of the draws
    redrawn, so that every radius lies in the range the scene checked: :func:`source_radii`)."""
    kind, a, b = size
    if kind == "mono":
        return a
    z = rng.standard_normal()
    while abs(z) > SIGMAS:
        z = rng.standard_normal()
    lo, hi = source_radii(size)
    return min(max(float(a * np.exp(np.log(b) * z)), lo), hi)


def _schema():
    from .contact import REGISTRY
    return {
        "scene": {"name", "dt", "steps_per_period", "seed"},
        "domain": {"lo", "hi", "periodic", "outflow"},
        "models": set(REGISTRY) | {"break_at", "damping_mass", "region_walls", "collisions"},
        "materials": {"name", "E", "nu", "rho", "gamma", "e0", "mu", "xi_crit"},
        "particles": {"file", "positions", "radius", "velocity", "material", "density"},
        "sources": {"region", "rate", "count", "start", "size", "velocity", "material"},
        "walls": {"type", "point", "normal", "lo", "hi", "axis", "radius", "material"},
        "forces": {"gravity"},
        "fluid": {"flow"} | set().union(*FLOW_KEYS.values()) | GAS_KEYS,
        "output": {"every", "vtk", "contacts", "hdf5", "png", "checkpoint_every"},
        "stop": {"time", "steps", "settled", "injected"},
    }


LISTS = {"materials", "particles", "sources", "walls"}


class SceneError(InputError):
    pass


def _is_num(v):
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _short(v):
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


class Scene:
    """A validated scene. ``Scene.load(path)`` reads TOML; ``Scene(dict, source='...')`` takes the same dict."""

    def __init__(self, data: dict, source="<scene>"):
        self.src = str(source)
        self.data = data
        self.base = os.path.dirname(os.path.abspath(self.src)) if os.path.isfile(self.src) else os.getcwd()
        if not isinstance(data, dict):
            raise SceneError(f"{self.src}: must be a table of sections, not {type(data).__name__}")
        self._validate_keys()
        self._parse()

    @classmethod
    def load(cls, path):
        import tomllib
        path = os.fspath(path)
        if os.path.isdir(path):
            raise SceneError(f"{path}: is a folder, not a scene file (TOML)")
        if not os.path.exists(path):
            raise SceneError(f"{path}: no such scene file")
        if not os.path.isfile(path):
            raise SceneError(f"{path}: not a regular file (a device or a pipe); a scene is a TOML file")
        try:
            with open(path, "rb") as f:
                raw = f.read(MAX_SCENE_BYTES + 1)
            if len(raw) > MAX_SCENE_BYTES:
                raise SceneError(f"{path}: larger than {MAX_SCENE_BYTES // 2 ** 20} MiB; a scene is a short TOML "
                                 "file (particles in bulk go in an npz file it names)")
        except OSError as e:
            raise SceneError(f"{path}: cannot read ({e.strerror or e})") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise SceneError(f"{path}: not a UTF-8 text file (byte {e.start}: {raw[e.start:e.start + 1]!r}); "
                             f"a scene is TOML in UTF-8") from None
        text = text.removeprefix("\ufeff")    # a byte-order mark some editors write: not part of the TOML
        if "\x00" in text:
            raise SceneError(f"{path}: holds NUL bytes (binary or UTF-16?); a scene is TOML in UTF-8")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"{path}: not valid TOML: {' '.join(str(e).split())}") from None
        return cls(data, path)

    # ----------------------------------------------------------------------------------- checks
    def err(self, key, msg):
        raise SceneError(f"{self.src}: {key}: {msg}")

    def _validate_keys(self):
        schema = _schema()
        for sec, val in self.data.items():
            if sec not in schema:
                self.err(sec, f"unknown section; allowed: {', '.join(sorted(schema))}")
            if sec in LISTS:
                if not isinstance(val, list):
                    self.err(sec, f"must be an array of tables ([[{sec}]])")
                items = val
            else:
                items = [val]
            for k, it in enumerate(items):
                where = f"{sec}[{k}]" if sec in LISTS else sec
                if not isinstance(it, dict):
                    self.err(where, f"{_short(it)} must be a table")
                for key in it:
                    if key not in schema[sec]:
                        self.err(f"{where}.{key}", f"unknown key; allowed: {', '.join(sorted(schema[sec]))}")

    def number(self, key, v, allowed=""):
        """A TOML number (not a string or boolean) as a float; ``allowed`` (the range) goes into the message."""
        if not _is_num(v):
            hint = " (a string: write the number without quotes)" if isinstance(v, str) else ""
            self.err(key, f"{_short(v)} is not a number{hint}{'; the allowed range is ' + allowed if allowed else ''}")
        return float(v)

    def num(self, key, v, lo=None, hi=None, lo_open=True, positive=False, unit=""):
        """A finite number in [lo, hi] (lo open with ``lo_open``; ``positive``: above 0); the messages name
        the allowed range."""
        if positive and (lo is None or lo <= 0):
            lo, lo_open = 0.0, True
        allowed = allowed_range(lo, hi, lo_open, False, unit) if lo is not None or hi is not None else ""
        x = self.number(key, v, allowed)
        if not math.isfinite(x):
            self.err(key, f"{v!r} must be a finite number{'; the allowed range is ' + allowed if allowed else ''}")
        if (lo is not None and (x < lo or (lo_open and x == lo))) or (hi is not None and x > hi):
            self.err(key, f"{v!r} is outside the allowed range {allowed}")
        return x

    def integer(self, key, v, lo=0, hi=2 ** 62):
        """A whole number in [lo, hi]."""
        x = self.num(key, v, lo, hi, lo_open=False)
        if x != math.floor(x):
            self.err(key, f"{v!r} must be a whole number in {allowed_range(lo, hi, False, False)}")
        return int(x)

    def flag(self, key, v):
        if not isinstance(v, (bool, np.bool_)):
            self.err(key, f"{_short(v)} must be true or false")
        return bool(v)

    def choice(self, key, v, choices):
        if not isinstance(v, str) or v not in choices:
            self.err(key, f"{_short(v)}: choose {', '.join(choices)}")
        return v

    def speeds(self, key, v):
        """Refuse the first of the velocities v (n, 3) [m/s] whose magnitude is above the largest impact speed the
        contact model takes (agglo.materials.RANGES['speed']): a faster particle's first contact is outside JKR,
        and a speed of 1e300 would only be refused later as a time step too short for it."""
        v = np.asarray(v, float).reshape(-1, 3)
        speed = magnitudes(v)
        for i in np.nonzero(speed > SPEED_MAX)[0][:1]:
            self.err(f"{key}[{i}]" if len(v) > 1 else key,
                     f"{v[i].tolist()} m/s has speed {speed[i]:.6g} m/s, above the allowed {SPEED_MAX:g} m/s "
                     f"({RANGES['speed'][5].split(';')[0]})")

    def vec(self, key, v, n=3):
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if not isinstance(v, (list, tuple)) or len(v) != n:
            self.err(key, f"{_short(v)} must be a list of {n} numbers")
        return np.array([self.num(f"{key}[{i}]", x) for i, x in enumerate(v)])

    def table(self, key, v):
        if not isinstance(v, dict):
            self.err(key, f"{_short(v)} must be a table")
        return v

    def need(self, table, key, where):
        if key not in table:
            self.err(f"{where}.{key}", "missing")
        return table[key]

    def radius(self, key, v):
        return self.num(key, v, lo=RADIUS_MIN, hi=RADIUS_MAX, lo_open=False, unit="m")

    def npz(self, key, name, arrays):
        """Arrays from an npz file: {name: (trailing shape, required)}; first axes must agree."""
        if not isinstance(name, str) or not name:
            self.err(key, f"{_short(name)} must be a file name")
        path = os.path.join(self.base, name)
        if not os.path.isfile(path):
            self.err(key, f"{name!r} not found" if not os.path.exists(path) else f"{name!r} is not a file")
        out = {}
        try:
            with open(path, "rb") as f:
                magic = f.read(6)
        except OSError as e:
            self.err(key, f"{name!r} cannot be read ({e.strerror})")
        if magic == b"\x93NUMPY":
            self.err(key, f"{name!r} is a single .npy array, not an npz archive of named arrays")
        if magic[:4] != b"PK\x03\x04":
            self.err(key, f"{name!r} is not an npz file (an npz is a zip archive of .npy arrays, as np.savez writes)")
        try:
            with np.load(path, allow_pickle=False) as z:
                for a, (_, required) in arrays.items():
                    if a in z.files:
                        out[a] = np.asarray(z[a])
                    elif required:
                        self.err(key, f"{name!r} has no array {a!r} (holds: {', '.join(z.files) or 'nothing'})")
        except SceneError:
            raise
        except Exception as e:          # any damage: zip, header, truncation, pickled objects
            self.err(key, f"{name!r} is not a readable npz file ({type(e).__name__}: {' '.join(str(e).split())[:80]})")
        for a, arr in out.items():
            tail = arrays[a][0]
            if arr.dtype.kind not in "fiu":
                self.err(f"{key}:{a}", f"has dtype {arr.dtype}; need real numbers")
            if arr.ndim != 1 + len(tail) or any(t is not None and t != m for t, m in zip(tail, arr.shape[1:])):
                self.err(f"{key}:{a}", f"has shape {arr.shape}; need (n{''.join(f', {t}' if t else ', any' for t in tail)})")
            arr = arr.astype(np.float64)
            if not np.all(np.isfinite(arr)):
                i = np.argwhere(~np.isfinite(arr))[0]
                self.err(f"{key}:{a}", f"holds NaN or inf ({a}[{', '.join(map(str, i))}] = {float(arr[tuple(i)])!r}); "
                                       "values must be finite numbers")
            out[a] = arr
        return out

    # ----------------------------------------------------------------------------------- parse
    def _parse(self):
        d = self.data
        sc = d.get("scene", {})
        self.name = sc.get("name", os.path.splitext(os.path.basename(self.src))[0])
        if not isinstance(self.name, str) or not self.name:
            self.err("scene.name", f"{_short(self.name)} must be a non-empty string")
        self.dt = self.num("scene.dt", sc["dt"], positive=True) if "dt" in sc else None
        self.steps_per_period = self.num("scene.steps_per_period", sc.get("steps_per_period", 30), lo=4,
                                         hi=1e6, lo_open=False)
        self.seed = self.integer("scene.seed", sc.get("seed", 0))
        self._parse_domain(d)
        self._parse_models(d.get("models", {}))
        self._parse_materials(d)
        self.particles = [self._parse_particles(f"particles[{k}]", p) for k, p in enumerate(d.get("particles", []))]
        self._parse_walls(d.get("walls", []))
        f = d.get("forces", {})
        self.gravity = self.vec("forces.gravity", f["gravity"]) if "gravity" in f else None
        if self.gravity is not None and float(magnitudes(self.gravity[None])[0]) > MAX_GRAVITY:
            self.err("forces.gravity", f"{self.gravity.tolist()} m/s^2 is above the allowed {MAX_GRAVITY:g} m/s^2 in "
                     "size (1e7 g, beyond any centrifuge)")
        self.flow, self.flow_params, self.grid, self.brownian, self.finite_re = None, (), None, False, False
        self.gas = (1.81e-5, 66e-9, 1.2, 293.15)
        if "fluid" in d:
            self._parse_fluid(d["fluid"])
        self._parse_output(d.get("output", {}))
        self._parse_stop(d)
        self.sources = [self._parse_source(f"sources[{k}]", s) for k, s in enumerate(d.get("sources", []))]
        self.capacity = sum(len(p["r"]) for p in self.particles) + sum(s["count"] for s in self.sources)
        if self.capacity == 0:
            self.err("particles", "the scene has no particles and no sources")
        self._check_memory()
        self._check_placement()
        self.check_overlaps()
        self._check_stop_consistency()
        if self.dt is not None:
            self._check_run_length(self.dt)

    def _parse_domain(self, d):
        dom = d.get("domain")
        if dom is None:
            self.err("domain", "missing (lo, hi, periodic)")
        self.lo = self.vec("domain.lo", self.need(dom, "lo", "domain"))
        self.hi = self.vec("domain.hi", self.need(dom, "hi", "domain"))
        if np.any(self.hi <= self.lo):
            self.err("domain.hi", f"{self.hi.tolist()} must exceed domain.lo {self.lo.tolist()} on every axis")
        per = dom.get("periodic", [False] * 3)
        if not (isinstance(per, (list, tuple, np.ndarray)) and len(per) == 3
                and all(isinstance(p, (bool, np.bool_)) for p in per)):
            self.err("domain.periodic", f"{_short(per)} must be 3 booleans")
        self.periodic = np.array(per, bool)
        self.outflow = self.flag("domain.outflow", dom.get("outflow", True))

    def _parse_models(self, models):
        from .contact import BREAK_MODES, DAMPING_MASS, DEFAULT_SELECTION, REGISTRY
        from .walls import REGION_WALL_MODES
        self.sel = dict(DEFAULT_SELECTION)
        for slot in REGISTRY:
            if slot in models:
                self.sel[slot] = self.choice(f"models.{slot}", models[slot], sorted(REGISTRY[slot]))
        self.break_at = self.choice("models.break_at", models.get("break_at", "overlap"), BREAK_MODES)
        self.damping_mass = self.choice("models.damping_mass", models.get("damping_mass", "effective"),
                                        DAMPING_MASS)
        self.collisions = self.choice("models.collisions", models.get("collisions", "dem"), COLLISION_MODELS)
        self.region_walls = self.choice("models.region_walls", models.get("region_walls", "agglo"), REGION_WALL_MODES)

    def _parse_materials(self, d):
        from .materials import Material
        mats = d.get("materials", [{"name": "default"}])
        if not mats:
            self.err("materials", "is empty: give at least one [[materials]] table (or leave the key out)")
        self.materials, self.mat_index = [], {}
        for k, m in enumerate(mats):
            name = m.get("name", f"material{k}")
            if not isinstance(name, str) or not name:
                self.err(f"materials[{k}].name", f"{_short(name)} must be a non-empty string")
            if name in self.mat_index:
                self.err(f"materials[{k}].name", f"{name!r} is already the name of materials[{self.mat_index[name]}]")
            vals = {key: self.number(f"materials[{k}].{key}", m[key], allowed_range(*RANGES[key]))
                    for key in m if key != "name"}      # ranges (and NaN/inf) checked by Material
            try:
                self.materials.append(Material().with_(**vals))
            except InputError as e:
                self.err(f"materials[{k}] ({name})", str(e))
            self.mat_index[name] = k

    def matof(self, where, t):
        nm = t.get("material", next(iter(self.mat_index)))
        if not isinstance(nm, str) or nm not in self.mat_index:
            self.err(f"{where}.material", f"{_short(nm)} is not a defined material ({', '.join(self.mat_index)})")
        return self.mat_index[nm]

    def _per_particle(self, key, v, n, width):
        """One value (a radius or a 3-vector) for all n particles, or a list of n of them."""
        one = self.radius if width == 1 else (lambda k, x: self.vec(k, x, width))
        if isinstance(v, (list, tuple)) and (width == 1 or (v and isinstance(v[0], (list, tuple)))):
            if len(v) != n:
                self.err(key, f"has {len(v)} entries for {n} particles")
            return np.array([one(f"{key}[{i}]", x) for i, x in enumerate(v)], float).reshape((n,) if width == 1
                                                                                          else (n, width))
        x = one(key, v)
        return np.broadcast_to(x, (n,) if width == 1 else (n, width)).astype(float).copy()

    def _parse_particles(self, w, p):
        mat = self.matof(w, p)
        if "file" in p:
            for k in ("positions", "radius", "velocity"):
                if k in p:
                    self.err(f"{w}.{k}", "cannot be given with file (the file holds x, v, radius)")
            z = self.npz(f"{w}.file", p["file"], dict(x=((3,), True), v=((3,), True), radius=((), True),
                                                      density=((), False)))
            x, v, r = z["x"], z["v"], z["radius"]
            for a in ("v", "radius", "density"):
                if a in z and len(z[a]) != len(x):
                    self.err(f"{w}.file:{a}", f"has {len(z[a])} entries for {len(x)} positions")
            rho = z["density"] if "density" in z else None
        else:
            pos = self.need(p, "positions", w)
            if not isinstance(pos, (list, tuple)) or not pos or not all(isinstance(q, (list, tuple)) for q in pos):
                self.err(f"{w}.positions", f"{_short(pos)} must be a non-empty list of [x, y, z]")
            x = np.array([self.vec(f"{w}.positions[{i}]", q) for i, q in enumerate(pos)])
            r = self._per_particle(f"{w}.radius", self.need(p, "radius", w), len(x), 1)
            v = self._per_particle(f"{w}.velocity", p.get("velocity", [0.0, 0.0, 0.0]), len(x), 3)
            rho = None
        self.speeds(f"{w}.file:v" if "file" in p else f"{w}.velocity", v)
        if "density" in p:
            if rho is not None:
                self.err(f"{w}.density", "given both in the file and in the scene")
            rho = np.full(len(x), self.num(f"{w}.density", p["density"], positive=True))
        if rho is None:
            rho = np.full(len(x), self.materials[mat].rho)
        for i in np.nonzero(~((r >= RADIUS_MIN) & (r <= RADIUS_MAX)))[0][:1]:
            self.err(f"{w}.radius[{i}]", f"{float(r[i]):g} must be in [{RADIUS_MIN:g}, {RADIUS_MAX:g}] m")
        rlo, rhi = RANGES["rho"][:2]          # the materials' range: a per-particle density is one too
        for i in np.nonzero(~((rho >= rlo) & (rho <= rhi)))[0][:1]:
            self.err(f"{w}.density" if "density" in p else f"{w}.file:density[{i}]",
                     f"{float(rho[i]):g} must be in [{rlo:g}, {rhi:g}] kg/m^3 ({RANGES['rho'][5]})")
        return dict(x=x, v=v, r=r, rho=rho, mat=mat)

    def _parse_walls(self, walls):
        from . import walls as W
        self.walls, self.wall_mats = [], []
        origin = []                      # (entry, type) of each wall row
        for k, wl in enumerate(walls):
            w = f"walls[{k}]"
            t = self.choice(f"{w}.type", self.need(wl, "type", w), ("plane", "box", "cylinder"))
            allowed = {"plane": {"point", "normal"}, "box": {"lo", "hi"}, "cylinder": {"point", "axis", "radius"}}[t]
            for key in set(wl) - allowed - {"type", "material"}:
                self.err(f"{w}.{key}", f"not used by a {t} wall (its keys: {', '.join(sorted(allowed))})")
            if t == "plane":
                rows = [W.plane(self.vec(f"{w}.point", self.need(wl, "point", w)),
                                self.unit(f"{w}.normal", self.need(wl, "normal", w)))]
            elif t == "box":
                lo, hi = self.vec(f"{w}.lo", self.need(wl, "lo", w)), self.vec(f"{w}.hi", self.need(wl, "hi", w))
                if np.any(hi <= lo):
                    self.err(f"{w}.hi", f"{hi.tolist()} must exceed {w}.lo {lo.tolist()} on every axis")
                rows = W.box(lo, hi)
            else:
                rows = [W.cylinder(self.vec(f"{w}.point", self.need(wl, "point", w)),
                                   self.unit(f"{w}.axis", self.need(wl, "axis", w)),
                                   self.radius(f"{w}.radius", self.need(wl, "radius", w)))]
            self.refuse_a_wall_twice(k, t, rows, origin)
            for row in rows:
                self.wall_fits_the_domain(k, t, row)
            self.walls += rows
            self.wall_mats += [self.matof(w, wl)] * len(rows)
            origin += [(k, t)] * len(rows)

    def wall_fits_the_domain(self, k, kind, row):
        """A wall is consistent with the domain's periodicity and lies where particles can meet it:
        - a plane (a box's face) normal to nothing periodic: across a periodic axis a particle leaving by one
          face comes back behind the plane (a particle so wrapped was shot out at 36 km/s, exit 0);
        - a cylinder along a periodic axis or square to it, and then within the domain along it (one that
          crosses a periodic face has no image on the far side);
        - a plane with some of the domain on its particle side, and, while particles leaving a face are
          removed (domain.outflow), some of it behind (else no particle can reach it);
        - a cylinder (a solid fibre) that leaves some of the domain outside it, and, with domain.outflow, whose
          solid reaches into the domain (as for planes, a particle's radius beyond the face is not counted)."""
        from . import walls as W
        name = f"walls[{k}]"
        this = "a face of this box" if kind == "box" else "the plane" if row[0] == W.PLANE else "the cylinder"
        a, p = row[4:7], row[1:4]
        for ax in np.nonzero(self.periodic)[0]:
            xyz = "xyz"[ax]
            if row[0] == W.PLANE and abs(a[ax]) > 1e-12:
                self.err(name, f"{this} (normal {a.tolist()}) faces along the periodic axis {xyz}: a particle "
                               f"leaving by one {xyz} face comes back behind it; make {xyz} non-periodic "
                               "(domain.periodic) or turn the wall")
            if row[0] == W.CYLINDER:
                if 1e-12 < abs(a[ax]) < 1.0 - 1e-12:
                    self.err(name, f"the cylinder's axis {a.tolist()} is tilted across the periodic axis {xyz}: "
                                   f"it crosses the {xyz} faces, where it has no periodic image")
                if abs(a[ax]) <= 1e-12 and (p[ax] - row[7] < self.lo[ax] or p[ax] + row[7] > self.hi[ax]):
                    self.err(name, f"the cylinder (radius {row[7]:g} m about {xyz} = {p[ax]:g} m) crosses a face of "
                                   f"the periodic axis {xyz} ({self.lo[ax]:g} .. {self.hi[ax]:g} m), where it has no "
                                   "periodic image; keep it inside the domain along that axis")
        corners = np.array([[(self.lo, self.hi)[(c >> i) & 1][i] for i in range(3)] for c in range(8)])
        if row[0] == W.CYLINDER:
            Rc = row[7]
            off = corners - p
            if np.linalg.norm(off - np.outer(off @ a, a), axis=1).max() < Rc:
                self.err(name, f"the whole domain lies inside the cylinder (radius {Rc:g} m, axis through "
                               f"{p.tolist()} along {a.tolist()}): the fibre is solid, particles live outside it")
            if self.outflow and axis_distance(p, a, self.lo, self.hi) > Rc * (1.0 + 1e-9):
                self.err(name, f"the cylinder (radius {Rc:g} m, axis through {p.tolist()} along {a.tolist()}) "
                               "lies outside the domain, where no particle reaches it (particles leaving the "
                               "domain are removed: domain.outflow)")
        if row[0] == W.PLANE:
            side = (corners - p) @ a
            if side.max() <= 0.0:
                self.err(name, f"the whole domain lies behind {this} (point {p.tolist()}, normal {a.tolist()}): "
                               "the normal points to the particles' side")
            if self.outflow and side.min() > 0.0:
                self.err(name, f"{this} (point {p.tolist()}, normal {a.tolist()}) lies outside the domain, where "
                               "no particle reaches it (particles leaving the domain are removed: domain.outflow)")

    def refuse_a_wall_twice(self, k, kind, rows, origin):
        """A plane (a box's face) or cylinder that coincides with one listed before (same side of the same
        plane, or the same axis line and radius) is refused: listed twice, it would push twice."""
        from . import walls as W
        for row in rows:
            for q, old in enumerate(self.walls):
                if W.same_wall(row, old):
                    j, jkind = origin[q]
                    this = "a face of this box is" if kind == "box" else "it is"
                    that = f"a face of walls[{j}]" if jkind == "box" else f"walls[{j}]"
                    what = "plane" if row[0] == W.PLANE else "cylinder"
                    self.err(f"walls[{k}]", f"{this} the same {what} as {that}: a wall listed twice pushes "
                                            "twice; list each wall once")

    def unit(self, key, v):
        a = self.vec(key, v)
        with np.errstate(over="ignore"):
            n = float(np.linalg.norm(a))
        if (math.isinf(n) or n < 1e-150) and np.abs(a).max() > 0:     # [0, 1e308, 1e308] and [0, 1e-300, 0] have
            a = a / np.abs(a).max()                                   # a direction: scaled first, the length is 1..3
            n = float(np.linalg.norm(a))
        if not n > 0:
            self.err(key, f"{a.tolist()} has no direction (length {n:g})")
        return a / n

    def _parse_fluid(self, fl):
        from .fluid import FLOWS
        self.table("fluid", fl)
        kind = self.choice("fluid.flow", self.need(fl, "flow", "fluid"), list(FLOWS))
        for key in set(fl) - FLOW_KEYS[kind] - GAS_KEYS - {"flow"}:
            self.err(f"fluid.{key}", f"not used by flow = {kind!r} (its keys: {', '.join(sorted(FLOW_KEYS[kind]))})")
        ax = lambda key, default: AXES[self.choice(f"fluid.{key}", fl.get(key, default), list(AXES))]
        varies = ()
        if kind == "uniform":
            fp = self.vec("fluid.velocity", self.need(fl, "velocity", "fluid"))
            self.speeds("fluid.velocity", fp)
        elif kind == "shear":
            g, f = ax("gradient_axis", "y"), ax("flow_axis", "x")
            if g == f:
                self.err("fluid.flow_axis", f"{'xyz'[f]!r} must differ from gradient_axis")
            fp = [self.num("fluid.rate", self.need(fl, "rate", "fluid")), g, f]
            varies = ((g, "gradient_axis"),)
        elif kind == "stagnation":
            n, t = ax("normal_axis", "y"), ax("tangential_axis", "x")
            if n == t:
                self.err("fluid.tangential_axis", f"{'xyz'[t]!r} must differ from normal_axis")
            fp = [self.num("fluid.strain_rate", self.need(fl, "strain_rate", "fluid"), positive=True), n, t,
                  self.num("fluid.wall_position", fl.get("wall_position", 0.0)),
                  self.num("fluid.origin", fl.get("origin", 0.0))]
            varies = ((n, "normal_axis"), (t, "tangential_axis"))
        elif kind == "cylinder":
            c = self.vec("fluid.center", fl.get("center", [0.0, 0.0]), 2)
            fp = [self.num("fluid.velocity", self.need(fl, "velocity", "fluid"), lo=-SPEED_MAX, hi=SPEED_MAX,
                           lo_open=False, unit="m/s"),
                  self.radius("fluid.radius", self.need(fl, "radius", "fluid")), c[0], c[1]]
            varies = ((0, "the x axis"), (1, "the y axis"))
        else:
            z = self.npz("fluid.file", self.need(fl, "file", "fluid"),
                         dict(u=((None, None, 3), True), origin=((), True), spacing=((), True)))
            u = z["u"]
            if u.ndim != 4 or u.shape[3] != 3 or min(u.shape[:3]) < 2:
                self.err("fluid.file:u", f"has shape {u.shape}; need (nx, ny, nz, 3) with n >= 2")
            if z["origin"].shape != (3,) or z["spacing"].shape != (3,):
                self.err("fluid.file", "origin and spacing must be 3 numbers each")
            if np.any(z["spacing"] <= 0):
                self.err("fluid.file:spacing", f"{z['spacing'].tolist()} must be > 0")
            self.speeds("fluid.file:u", u.reshape(-1, 3))
            fp = [*z["origin"], *z["spacing"]]
            self.grid = u
        if kind in ("shear", "stagnation"):          # linear flows: the fastest gas is at a corner of the domain
            corners = np.array(np.meshgrid(*zip(self.lo, self.hi), indexing="ij")).reshape(3, -1).T
            u = np.zeros((len(corners), 3))
            if kind == "shear":
                u[:, f] = fp[0] * corners[:, g]
            else:
                u[:, n] = -fp[0] * (corners[:, n] - fp[3])
                u[:, t] = fp[0] * (corners[:, t] - fp[4])
            with np.errstate(over="ignore", invalid="ignore"):
                top = float(magnitudes(u).max())
            if not top <= SPEED_MAX:
                key = "fluid.rate" if kind == "shear" else "fluid.strain_rate"
                self.err(key, f"{fp[0]!r} 1/s makes the gas move at {top:.6g} m/s in the domain, above the allowed "
                              f"{SPEED_MAX:g} m/s")
        for axis, name in varies:
            if self.periodic[axis]:
                self.err("domain.periodic", f"axis {'xyz'[axis]} is periodic but flow = {kind!r} varies along it "
                                            f"({name}): the flow is not periodic there; make that axis "
                                            "non-periodic (walls or outflow)")
        self.flow, self.flow_params = kind, np.array(fp, float)
        self.gas = (self.num("fluid.viscosity", fl.get("viscosity", 1.81e-5), positive=True, hi=MAX_VISCOSITY,
                             unit="Pa s"),
                    self.num("fluid.mean_free_path", fl.get("mean_free_path", 66e-9), lo=0.0, lo_open=False),
                    self.num("fluid.density", fl.get("density", 1.2), lo=0.0, lo_open=False),
                    self.num("fluid.temperature", fl.get("temperature", 293.15), positive=True, hi=MAX_TEMPERATURE,
                             unit="K"))
        self.finite_re = self.flag("fluid.finite_re", fl.get("finite_re", False))
        self.brownian = self.flag("fluid.brownian", fl.get("brownian", False))

    def _parse_output(self, o):
        self.out_every = self.integer("output.every", o.get("every", 1000), lo=1)
        self.out_vtk = self.flag("output.vtk", o.get("vtk", True))
        self.out_contacts = self.flag("output.contacts", o.get("contacts", False))
        self.out_hdf5 = self.flag("output.hdf5", o.get("hdf5", True))
        self.out_png = self.flag("output.png", o.get("png", True))
        self.checkpoint_every = self.integer("output.checkpoint_every", o.get("checkpoint_every", 0), lo=0)

    def _parse_stop(self, d):
        st = d.get("stop")
        if not st:
            self.err("stop", "missing: give time or steps (the bound on the run length); settled or injected "
                             "may end it earlier")
        self.stop_time = self.num("stop.time", st["time"], positive=True) if "time" in st else None
        self.stop_steps = self.integer("stop.steps", st["steps"], lo=1, hi=MAX_STEPS) if "steps" in st else None
        self.stop_settled = self.flag("stop.settled", st.get("settled", False))
        self.stop_injected = self.flag("stop.injected", st.get("injected", False))
        if self.stop_time is None and self.stop_steps is None:
            self.err("stop", "give time or steps (a bound on the run length); settled/injected may end it earlier")

    def _parse_source(self, w, s):
        reg = self.table(f"{w}.region", self.need(s, "region", w))
        for key in set(reg) - {"lo", "hi"}:
            self.err(f"{w}.region.{key}", "unknown key; allowed: hi, lo")
        rlo = self.vec(f"{w}.region.lo", self.need(reg, "lo", w + ".region"))
        rhi = self.vec(f"{w}.region.hi", self.need(reg, "hi", w + ".region"))
        if np.any(rhi < rlo):
            self.err(f"{w}.region.hi", f"{rhi.tolist()} must be >= region.lo {rlo.tolist()}")
        if np.any(rlo < self.lo) or np.any(rhi > self.hi):
            self.err(f"{w}.region", f"{rlo.tolist()} .. {rhi.tolist()} is not inside the domain "
                                    f"{self.lo.tolist()} .. {self.hi.tolist()}")
        size = self.table(f"{w}.size", self.need(s, "size", w))
        dist = self.choice(f"{w}.size.dist", size.get("dist", "mono"), ("mono", "lognormal"))
        keys = {"mono": {"dist", "radius"}, "lognormal": {"dist", "median", "gsd"}}[dist]
        for key in set(size) - keys:
            self.err(f"{w}.size.{key}", f"not used by dist = {dist!r} (its keys: {', '.join(sorted(keys - {'dist'}))})")
        if dist == "mono":
            sz = ("mono", self.radius(f"{w}.size.radius", self.need(size, "radius", w + ".size")), 0)
        else:
            sz = ("lognormal", self.radius(f"{w}.size.median", self.need(size, "median", w + ".size")),
                  self.num(f"{w}.size.gsd", self.need(size, "gsd", w + ".size"), lo=1.0, hi=GSD_MAX, lo_open=False))
            least, most = RANGES["radius"][:2]
            small, large = lognormal_span(sz[1], sz[2])
            if small < least * (1 - 1e-9) or large > most * (1 + 1e-9):
                self.err(f"{w}.size.gsd", f"{sz[2]!r} with median {sz[1]!r} m gives radii {small:.3g} .. {large:.3g} "
                                          f"m (median gsd^-+{SIGMAS:g}), outside the allowed radius range "
                                          f"[{least:g}, {most:g}] m")
        vel = s.get("velocity", "flow")
        if isinstance(vel, str):
            vel = self.choice(f"{w}.velocity", vel, ("flow",))
        else:
            vel = self.vec(f"{w}.velocity", vel)
            self.speeds(f"{w}.velocity", vel)
        start = self.num(f"{w}.start", s.get("start", 0.0), lo=0.0, lo_open=False)
        if self.stop_time is not None and start >= self.stop_time:
            self.err(f"{w}.start", f"{start!r} s is not before stop.time = {self.stop_time!r} s (nothing would enter)")
        return dict(lo=rlo, hi=rhi, rate=self.num(f"{w}.rate", self.need(s, "rate", w), positive=True),
                    count=self.integer(f"{w}.count", self.need(s, "count", w), lo=1),
                    start=start, size=sz, velocity=vel, mat=self.matof(w, s))

    def memory_needed(self):
        """Bytes of the engine's particle arrays for this scene (before any pair is listed)."""
        from .contact import layout as L
        per = MEMORY_PER_PARTICLE + len(self.walls) * 8 * (L.NH + L.NP + L.NG + 9)
        return self.capacity * per

    def _check_memory(self):
        need = self.memory_needed()
        avail = physical_memory()
        if need > avail / 2:
            n_src = [s["count"] for s in self.sources]
            what = "particles" if sum(n_src) <= self.capacity / 2 else f"sources[{int(np.argmax(n_src))}].count"
            self.err(what, f"{self.capacity:.4g} particles need {need / 1e9:.3g} GB ({MEMORY_PER_PARTICLE} B per "
                           f"particle{' plus the wall-contact history' if self.walls else ''}, then "
                           f"{MEMORY_PER_PAIR} B per listed pair); this machine has {avail / 1e9:.3g} GB, "
                           f"at most half of it may go to the particles")

    def _check_placement(self):
        """Particles inside the domain (whole sphere on non-periodic axes), resolvable in float64, clear of
        every wall; source regions on the particle side of every plane wall."""
        from .walls import CYLINDER, PLANE, wall_gaps
        big = float(max(np.abs(self.lo).max(), np.abs(self.hi).max()))
        rmin_src = [source_radii(s["size"])[0] for s in self.sources]
        for k, p in enumerate(self.particles):
            x, r = p["x"], p["r"]
            for ax in range(3):
                lo = x[:, ax] - (0 if self.periodic[ax] else r)
                hi = x[:, ax] + (0 if self.periodic[ax] else r)
                bad = (lo < self.lo[ax]) | (hi > self.hi[ax]) if not self.periodic[ax] else \
                    (x[:, ax] < self.lo[ax]) | (x[:, ax] > self.hi[ax])
                if bad.any():
                    i = int(np.argmax(bad))
                    self.err(f"particles[{k}].positions[{i}]",
                             f"{x[i].tolist()} (radius {r[i]:g}) is outside the domain {self.lo.tolist()} .. "
                             f"{self.hi.tolist()} on axis {'xyz'[ax]}")
            for wi, wg in enumerate(self.walls):
                gap = wall_gaps(wg, x, r)
                if np.any(gap < 0):
                    i = int(np.argmin(gap))
                    self.err(f"particles[{k}].positions[{i}]", f"{x[i].tolist()} overlaps wall row {wi} "
                                                               f"(gap {gap[i]:.3g} m)")
        rmin = min([float(p["r"].min()) for p in self.particles] + rmin_src)
        if rmin < 1e-9 * big:
            self.err("domain", f"coordinates up to {big:g} m cannot resolve the contact of radius {rmin:g} m in "
                               f"float64 (need radius >= 1e-9 of the largest coordinate); shift or shrink the domain")
        for k, s in enumerate(self.sources):
            rmax = source_radii(s["size"])[1]
            for ax in np.nonzero(~self.periodic)[0]:     # whole spheres inside the domain, as initial particles
                if s["lo"][ax] - rmax < self.lo[ax] or s["hi"][ax] + rmax > self.hi[ax]:
                    self.err(f"sources[{k}].region", f"{s['lo'][ax]:g} .. {s['hi'][ax]:g} m on axis {'xyz'[ax]} puts "
                                                     f"spheres of radius up to {rmax:g} m outside the domain "
                                                     f"({self.lo[ax]:g} .. {self.hi[ax]:g} m; the axis is not "
                                                     "periodic): keep the region that far inside")
            corners = np.array([[(s["lo"], s["hi"])[(c >> a) & 1][a] for a in range(3)] for c in range(8)])
            for wi, wg in enumerate(self.walls):
                if wg[0] == PLANE and np.any(wall_gaps(wg, corners, rmax) < 0):
                    self.err(f"sources[{k}].region", f"reaches within {rmax:g} m (largest radius) of the plane "
                                                     f"wall row {wi} or behind it")
                if wg[0] == CYLINDER:
                    near = axis_distance(wg[1:4], wg[4:7], s["lo"], s["hi"])
                    if near < (wg[7] + rmax) * (1 - 1e-9):
                        self.err(f"sources[{k}].region", f"comes within {near:.3g} m of the axis of the cylinder "
                                                         f"wall row {wi} (radius {wg[7]:g} m): a sphere of radius "
                                                         f"{rmax:g} m (the largest) would enter the cylinder")

    def _check_stop_consistency(self):
        if (self.stop_settled or self.stop_injected) and not self.walls:
            key = "stop.settled" if self.stop_settled else "stop.injected"
            self.err(key, "true, but the scene has no wall to settle on (a particle settles when its agglomerate "
                          "is bonded to a wall); the run would end by time or steps only")
        if self.stop_injected and not self.sources:
            self.err("stop.injected", "true, but the scene has no sources; use settled")

    def physics(self, dt):
        """The physics-relevant content of the scene (everything but the stop, the outputs and the name) as a
        JSON-ready dict, large arrays (initial particles, flow grid) by their SHA-256; the checkpoint stores
        it and resume compares it, part by part (the most telling parts first, dt last)."""
        arr = lambda a: hashlib.sha256(np.ascontiguousarray(a, np.float64).tobytes()).hexdigest()
        return dict(
            materials=[m.as_dict() for m in self.materials],
            walls=dict(rows=np.asarray(self.walls, float).tolist(), materials=list(self.wall_mats)),
            models=dict(self.sel, break_at=self.break_at, damping_mass=self.damping_mass,
                        **({} if self.region_walls == "agglo" else dict(region_walls=self.region_walls))),
            domain=dict(lo=self.lo.tolist(), hi=self.hi.tolist(), periodic=self.periodic.tolist(),
                        outflow=self.outflow),
            gravity=None if self.gravity is None else self.gravity.tolist(),
            flow=dict(kind=self.flow, params=np.asarray(self.flow_params, float).tolist(),
                      grid=None if self.grid is None else arr(self.grid), gas=list(self.gas),
                      brownian=self.brownian, finite_re=self.finite_re),
            sources=[dict(lo=s["lo"].tolist(), hi=s["hi"].tolist(), rate=s["rate"], count=s["count"],
                          start=s["start"], size=list(s["size"]),
                          velocity=s["velocity"] if isinstance(s["velocity"], str) else s["velocity"].tolist(),
                          material=s["mat"]) for s in self.sources],
            particles=[dict(n=len(p["r"]), x=arr(p["x"]), v=arr(p["v"]), r=arr(p["r"]), rho=arr(p["rho"]),
                            material=p["mat"]) for p in self.particles],
            seed=self.seed, capacity=self.capacity, dt=float(dt))

    # ----------------------------------------------------------------------------------- build
    def choose_dt(self, steps_per_period=None):
        """The pair-engine time-step rule for the smallest particle at the fastest speed in the scene, over
        every material pair that can meet (particles' and sources' materials, walls' materials);
        ``steps_per_period = 1`` gives the fastest contact period itself."""
        from .timestep import many_body_dt
        rs = [p["r"].min() for p in self.particles] + [source_radii(s["size"])[0] for s in self.sources]
        rmin = float(min(rs))
        speeds = [float(np.abs(p["v"]).max()) for p in self.particles if len(p["v"])]
        if self.flow is not None:
            speeds.append(float(np.abs(self.flow_params[:3]).max()) if self.flow in ("uniform", "cylinder")
                          else 1.0)
        V = max(speeds + [0.01])
        used = sorted({p["mat"] for p in self.particles} | {s["mat"] for s in self.sources})
        dt = many_body_dt([self.materials[k] for k in used], [self.materials[k] for k in sorted(set(self.wall_mats))],
                          rmin, V, self.sel, self.break_at, steps_per_period or self.steps_per_period)[0]
        tau = self.drag_time()
        if steps_per_period is None and tau is not None:     # the scene's own step also resolves the drag
            dt = min(dt, tau / DRAG_STEPS)
        return dt

    def drag_time(self):
        """A lower bound of the shortest drag relaxation time of the scene's particles and sources, tau = m Cc /
        (6 pi mu r) = 2 rho r^2 Cc(r) / (9 mu) (Stokes drag with the Cunningham slip correction,
        agglo.fluid.cunningham, which falls with r: a table's is taken at its largest radius), or None without a
        flow. The engine's drag is explicit (a kick by the drag at the predicted velocity), stable only for dt
        below about 2 tau: the scene's step is at most tau / DRAG_STEPS."""
        if self.flow is None:
            return None
        from .fluid import cunningham
        mu, mfp = self.gas[0], self.gas[1]
        low = [(float((p["rho"] * p["r"] ** 2).min()), float(p["r"].max())) for p in self.particles if len(p["r"])]
        for s in self.sources:
            rmin, rmax = source_radii(s["size"])
            low.append((self.materials[s["mat"]].rho * rmin ** 2, rmax))
        return min(2.0 * rho_r2 * cunningham(rmax, mfp) / (9.0 * mu) for rho_r2, rmax in low) if low else None

    def dem_cost_estimate(self):
        """Estimated wall time (s) of the full DEM run on one core: particle-steps at the scene's DEM step
        times DEM_SECONDS_PER_PARTICLE_STEP (a rough figure: the engine's cost varies with the contacts).
        Deposited particles stay in the DEM run, so a source particle counts from its injection to the end
        (an upper bound for the ones that escape)."""
        dt = self.dt or self.choose_dt()
        self._check_run_length(dt)                   # (a run too long is refused before it is estimated)
        T = self.stop_time if self.stop_time is not None else self.stop_steps * dt
        if self.stop_steps is not None:
            T = min(T, self.stop_steps * dt)
        live = sum(len(p["r"]) for p in self.particles) * T
        for s in self.sources:
            with np.errstate(over="ignore"):         # a source so slow that its later particles never enter
                t = s["start"] + np.arange(s["count"]) / s["rate"]
            live += float(np.clip(T - t, 0.0, None).sum())
        return live / dt * DEM_SECONDS_PER_PARTICLE_STEP

    def can_touch(self):
        """Whether any contact can happen: walls, or more than one particle over the run."""
        return bool(self.walls) or sum(len(p["r"]) for p in self.particles) + sum(s["count"] for s in self.sources) > 1

    def build(self):
        """(System, report dict): the compiled system with the scene's initial particles. Everything that can
        be refused is checked before any engine array is allocated or kernel compiled."""
        from .engine import System
        dt = self.dt or self.choose_dt()
        if self.dt is not None and self.can_touch():
            period = self.choose_dt(1)
            advice = f"leave dt out for {period / self.steps_per_period:.3g} s"
            if self.dt > period:
                self.err("scene.dt", f"{self.dt!r} s is longer than the fastest contact period ({period:.3g} s): "
                                     f"a contact would pass within one step; {advice}")
            if self.dt > period / 4:
                print(f"agglo: warning: {self.src}: scene.dt = {self.dt!r} s is more than a quarter of the "
                      f"fastest contact period ({period:.3g} s): a contact would not be resolved; {advice}",
                      file=sys.stderr)
        self._check_run_length(dt)
        sysm = System(self.capacity, self.materials, self.lo, self.hi, self.periodic, self.walls, self.wall_mats,
                      sel=self.sel, flow=self.flow, flow_params=self.flow_params, grid=self.grid, gravity=self.gravity,
                      gas=self.gas, brownian=self.brownian, finite_re=self.finite_re, break_at=self.break_at,
                      damping_mass=self.damping_mass, region_walls=self.region_walls, dt=dt, seed=self.seed,
                      renumber=True)
        for k, p in enumerate(self.particles):
            try:
                sysm.add(p["x"], p["v"], p["r"], p["rho"], p["mat"])
            except ValueError as e:
                self.err(f"particles[{k}]", str(e))
        for k, src in enumerate(self.sources):
            rmax = source_radii(src["size"])[1]
            try:
                sysm.check_box(rmax)
            except ValueError as e:
                self.err(f"sources[{k}].size", f"its largest radius {rmax:g} m: {e}")
        report = dict(scene=self.name, dt=dt, dt_from="scene.dt" if self.dt else
                      f"contact physics ({self.steps_per_period:g} steps per period)", models=self.sel,
                      pieces=sysm.pieces, flow=self.flow, walls=len(self.walls), sources=len(self.sources),
                      capacity=self.capacity, break_at=self.break_at, damping_mass=self.damping_mass,
                      kernel=sysm.kernel.__name__, stop=self.stop_text())
        return sysm, report

    def stop_text(self):
        """How the run stops, in words."""
        bound = [f"t = {self.stop_time:g} s" for _ in [0] if self.stop_time is not None] + \
            [f"step {self.stop_steps}" for _ in [0] if self.stop_steps is not None]
        early = [w for w, on in (("everything settled", self.stop_settled),
                                 ("sources exhausted and everything settled", self.stop_injected)) if on]
        return f"at {' or '.join(bound)}" + (f", earlier when {' or '.join(early)}" if early else "")

    def max_steps(self, dt):
        """The bound on the run length in steps."""
        n = [self.stop_steps] if self.stop_steps is not None else []
        if self.stop_time is not None:
            n.append(math.ceil(self.stop_time / dt))
        return min(n)

    def _check_run_length(self, dt):
        if self.stop_time is not None and self.stop_time / dt > MAX_STEPS:
            self.err("stop.time", f"{self.stop_time!r} s is {self.stop_time / dt:.3g} steps of dt = {dt:.3g} s; at "
                                  f"most {MAX_STEPS:.0e} steps")
        end = self.max_steps(dt) * dt
        for k, s in enumerate(self.sources):
            if s["start"] >= end:
                self.err(f"sources[{k}].start", f"{s['start']!r} s is not before the end of the run "
                                                f"({self.max_steps(dt)} steps of {dt:.3g} s = {end:.3g} s)")

    def check_overlaps(self):
        """No two initial particles (of any [[particles]] table) overlap."""
        from .partition import cell_counts, first_overlap
        if not self.particles:
            return
        x = np.concatenate([p["x"] for p in self.particles])
        r = np.concatenate([p["r"] for p in self.particles])
        group = np.concatenate([np.full(len(p["r"]), k) for k, p in enumerate(self.particles)])
        first = np.concatenate([[0], np.cumsum([len(p["r"]) for p in self.particles])])
        if len(r) < 2:
            return
        L = self.hi - self.lo
        nc = cell_counts(L, self.periodic, 2 * r.max(), len(r))
        i, j = first_overlap(x, r, self.lo, L, np.asarray(self.periodic), nc)
        if i >= 0:
            d = x[j] - x[i]
            for k in range(3):
                if self.periodic[k]:
                    d[k] -= L[k] * np.floor(d[k] / L[k] + 0.5)
            gi, gj = group[i], group[j]
            self.err(f"particles[{gj}].positions[{j - first[gj]}]",
                     f"overlaps particles[{gi}].positions[{i - first[gi]}] "
                     f"(gap {np.linalg.norm(d) - r[i] - r[j]:.3g} m)")
