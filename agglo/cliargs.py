"""Parsing helpers shared by the command lines of all three packages (``agglo.cli``, ``criteria.cli``,
``coupling.cli``): the parser class with one-line errors, value types, the material flags and the
subcommand table helper. Imports only the standard library and :mod:`agglo.materials`, so building a
parser stays cheap.

Argument types only parse (a number, three numbers, on/off); the ranges are checked by the public API
(:class:`agglo.Material`, :func:`agglo.collide`, ...), which raises :class:`agglo.errors.InputError` with one
line naming the value and the allowed range, and the CLI prints that line and exits with status 2.
"""
from __future__ import annotations

import argparse
import re
import sys

# flag (without '--') and what it is; attribute names replace '-' by '_' (xi-crit -> xi_crit)
MATERIAL_FLAGS = (("E", "Young's modulus [Pa]"), ("nu", "Poisson ratio"), ("rho", "density [kg/m^3]"),
                  ("gamma", "surface energy of one surface [J/m^2]"), ("e0", "nominal restitution of the damping law (the dry restitution without adhesion it gives, e_dry, is higher: 0.70 for 0.6)"),
                  ("mu", "sliding friction coefficient"), ("xi-crit", "critical rolling displacement [m]"))

# body -> (flag prefix, flag suffix, title of its help group)
BODIES = {"particle": ("", "", "material of particle 1"),
          "particle2": ("", "2", "material of particle 2 (unset: as particle 1)"),
          "wall": ("wall-", "", "material of the wall (unset: as particle 1)")}


# a value that starts like a negative number: -1e-6, -.5, -inf, -nan, -1,0,0 (a vector)
NEGATIVE_VALUE = re.compile(r"-(\d|\.\d|inf|nan)", re.IGNORECASE)


def join_negative_values(args):
    """``--flag -1e-6`` as ``--flag=-1e-6``: argparse takes a token that starts with ``-`` for an option
    unless it looks like a plain negative number (``-1``, ``-0.5``; not ``-1e-6``, ``-inf`` or ``-1,0,0``),
    so the range check would never see the value. Tokens after ``--`` stay as they are."""
    out = []
    for i, tok in enumerate(args):
        if tok == "--":
            return out + list(args[i:])
        if out and out[-1].startswith("--") and "=" not in out[-1] and out[-1] != "--" \
                and NEGATIVE_VALUE.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line ``agglo: error: ...`` and exit status 2, and which reads
    a negative number after a flag as its value (:func:`join_negative_values`)."""

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(join_negative_values(args), namespace)

    def error(self, message):
        sys.stderr.write(f"agglo: error: {message}\n")
        sys.exit(2)


def real(s, tail=""):
    """A float (range checks are the API's); ``'nan'``/``'inf'`` parse and are refused there. A number beyond
    a float's range (``1e400``, which float() reads as inf) is refused here, naming what was typed."""
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number{tail}") from None
    if v in (float("inf"), float("-inf")) and "inf" not in s.lower():
        raise argparse.ArgumentTypeError(f"{s!r} is beyond a float's range (1.8e308){tail}")
    return v


def real_in(allowed):
    """The argparse type of a real flag whose range, enforced by the API, reads ``allowed`` (as
    agglo.errors.allowed_range writes it): a non-number is refused naming the range,
    ``argument --v: 'x' is not a number; the allowed range is [1e-06, 1000] m/s``."""
    def parse(s):
        return real(s, f"; the allowed range is {allowed}")
    parse.__name__ = "number"
    return parse


def quantity(kind):
    """``real_in`` for a quantity of agglo.materials.RANGES (a material field, 'radius', 'speed')."""
    from .errors import allowed_range
    from .materials import RANGES
    lo, hi, lo_open, hi_open, unit, _ = RANGES[kind]
    zero = " or exactly 0" if kind in ("gamma", "mu") else ""   # (agglo.materials.check_quantity)
    return real_in(allowed_range(lo, hi, lo_open, hi_open, unit) + zero)


def vec3(s):
    """Three comma-separated numbers ``x,y,z``."""
    parts = s.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"{s!r} is not three comma-separated numbers x,y,z")
    return [real(x) for x in parts]


def onoff(s):
    """``on`` -> True, ``off`` -> False."""
    if s not in ("on", "off"):
        raise argparse.ArgumentTypeError(f"{s!r} is not 'on' or 'off'")
    return s == "on"


def radius_or_wall(s):
    """A radius [m], the word ``wall`` (returned as ``'wall'``) or ``fibre:RC`` (a fibre of radius RC [m],
    returned as the string; criteria.parse_r2 reads it). NaN and inf are refused (a wall is 'wall')."""
    t = s.strip().lower()
    if t == "wall":
        return "wall"
    if t.startswith(("fibre:", "fiber:")):
        return s                          # checked by criteria.parse_r2, which names the range
    try:
        float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r}: give a radius in m, 'wall' or 'fibre:RC' (RC the fibre radius "
                                         "in m)") from None
    from .errors import allowed_range
    from .materials import RANGES
    tail = f"; the allowed range is {allowed_range(*RANGES['radius'][:5])}, or 'wall', or 'fibre:RC'"
    r = real(s, tail)                     # (refuses a number beyond a float's range)
    if r != r or r in (float("inf"), float("-inf")):  # the API reads r2 = inf as a wall: here that is 'wall'
        raise argparse.ArgumentTypeError(f"{s!r} must be a finite number{tail}")
    return r


def whole(lo=None, hi=None):
    """The argparse type of a whole-number flag in [lo, hi] (None: unbounded); both refusals name the range:
    ``argument --n: 'x' is not a whole number in [1, inf)``."""
    from .errors import allowed_range
    rng = allowed_range(lo, hi, False, False)

    def parse(s):
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{s!r} is not a whole number in {rng}") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"{v} is outside the allowed range {rng}")
        return v
    parse.__name__ = "whole number"
    return parse


def add_material_flags(p, bodies=("particle", "particle2", "wall")):
    """``--E --nu --rho --gamma --e0 --mu --xi-crit`` for each body: no prefix for particle 1, a ``2``
    suffix for particle 2 (``--E2``), a ``wall-`` prefix for the wall (``--wall-E``). All shown in --help."""
    for body in bodies:
        pre, suf, title = BODIES[body]
        g = p.add_argument_group(title)
        for key, what in MATERIAL_FLAGS:
            g.add_argument(f"--{pre}{key}{suf}", type=quantity(key.replace("-", "_")), metavar="X", help=what)


def material_values(a, body):
    """{field: value or None} of one body's material flags in the parsed namespace ``a``."""
    pre, suf, _ = BODIES[body]
    return {k.replace("-", "_"): getattr(a, f"{pre}{k}{suf}".replace("-", "_")) for k, _ in MATERIAL_FLAGS}


def materials_from_args(a, bodies=("particle", "particle2", "wall")):
    """One :class:`agglo.Material` per body; unset values of particle 2 and of the wall are particle 1's.
    Raises :class:`agglo.errors.InputError` (one line) for a value outside its range, and, where ``a`` has an
    ``r2``, for the flags of the body that is not there (``--E2`` with ``--r2 wall``: it was dropped)."""
    from .errors import InputError
    from .materials import Material, check_quantity, material_from
    for body in bodies:                 # name the flag in the message: --wall-E = -1.0 is outside ...
        pre, suf, _ = BODIES[body]
        for key, v in material_values(a, body).items():
            if v is not None:
                check_quantity(key, f"--{pre}{key.replace('_', '-')}{suf}", v)
    if "particle2" in bodies and "wall" in bodies and hasattr(a, "r2"):
        wall = isinstance(a.r2, str)                    # 'wall' or 'fibre:RC': the --wall-* material
        other, there = ("particle2", "wall") if wall else ("wall", "particle2")
        given = [k for k, v in material_values(a, other).items() if v is not None]
        if given:
            pre, suf, _ = BODIES[other]
            tp, ts, _ = BODIES[there]
            flag = lambda p, k, s: f"--{p}{k.replace('_', '-')}{s}"
            raise InputError(f"{flag(pre, given[0], suf)} sets {'particle 2' if wall else 'the wall'}'s material, "
                             f"but --r2 {a.r2 if wall else format(a.r2, 'g')} makes body 2 "
                             f"{'a wall' if a.r2 == 'wall' else 'a fibre' if wall else 'a sphere'}; give its "
                             f"material as {flag(tp, given[0], ts)}")
    m1 = material_from(material_values(a, "particle"), Material())
    return tuple(m1 if b == "particle" else material_from(material_values(a, b), m1) for b in bodies)


def add_subcommands(subparsers, table, only=None, arguments=True):
    """Add the subcommands of ``table`` ({name: (help, fill)}; ``fill(parser)`` adds the arguments and
    ``set_defaults(func=...)``) to ``subparsers``: all, or only the one named ``only``; with
    ``arguments=False`` only their names and help (for the top-level listing)."""
    for name, (text, fill) in table.items():
        if only is None or name == only:
            p = subparsers.add_parser(name, help=text, description=text)
            if arguments:
                fill(p)
