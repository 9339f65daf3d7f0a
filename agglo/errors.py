"""The one exception type for bad input.

Every entry point (API and CLI) raises :class:`InputError` with a single line that names the value
and the allowed range; the CLI turns it into that line on stderr and exit status 2.
"""


class InputError(ValueError):
    """Bad user input: the message is one line naming the value and what is allowed."""


def allowed_range(lo=None, hi=None, lo_open=True, hi_open=True, unit="", why=""):
    """The range as the messages write it: ``[1e-06, 1000] m/s: why`` (``(`` for an open end)."""
    left = "-inf" if lo is None else f"{lo:g}"
    right = "inf" if hi is None else f"{hi:g}"
    rng = f"{'(' if lo_open or lo is None else '['}{left}, {right}{')' if hi_open or hi is None else ']'}"
    return rng + (f" {unit}" if unit else "") + (f": {why}" if why else "")


def check_finite(name, value, allowed=""):
    """Return ``float(value)``; refuse NaN, inf and non-numbers (strings and booleans too: ``"0.1"`` and ``True``
    are not speeds), naming ``allowed`` (the range) if given."""
    tail = f"; the allowed range is {allowed}" if allowed else ""
    try:
        if isinstance(value, (str, bytes)) or type(value).__name__ in ("bool", "bool_"):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {value!r} is not a number{tail}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise InputError(f"{name} = {value!r} must be a finite number{tail}")
    return v


def check_whole(name, value, least=0):
    """``value`` as an int if it is a whole number >= ``least`` (an int or numpy integer: not a bool, float or
    string, so that 10.5, inf and "100" are refused); else InputError naming the range."""
    if isinstance(value, bool) or type(value).__name__ == "bool_" or not hasattr(value, "__index__") \
            or isinstance(value, str) or value < least:
        raise InputError(f"{name} = {value!r} is not a whole number in [{least}, inf)")
    return int(value)


def real_array(x, refusal):
    """``x`` (a number, list or array) as a float64 array; InputError(``refusal``) for what is no real number:
    strings, booleans, complex numbers, objects, ragged lists (numpy would take the first three as numbers)."""
    import numpy as np
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):                    # ragged lists
        a = np.asarray(None)
    if a.dtype.kind not in "fiu":
        raise InputError(refusal)
    return a.astype(np.float64)


def check_range(name, value, lo=None, hi=None, lo_open=True, hi_open=True, unit="", why=""):
    """Finite ``value`` inside (lo, hi) (open or closed ends); one-line message otherwise, naming the range
    and ending with ``why`` (the reason for the range) when given."""
    allowed = allowed_range(lo, hi, lo_open, hi_open, unit, why)
    v = check_finite(name, value, allowed)
    bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (
        hi is not None and (v > hi or (hi_open and v == hi)))
    if bad:
        raise InputError(f"{name} = {value!r} is outside the allowed range {allowed}")
    return v
