"""How the hot numba helpers are compiled, and why importing agglo does not import numba.

:func:`hot` marks the small functions called per contact or per particle inside the kernels' loops
(kinematics, walls, flows, minimum image, the contact laws, the JKR closed forms). It returns the function
itself: called from Python it is plain Python (a single collision runs without numba, see
:mod:`agglo.pair`), and once numba is loaded it is registered with ``numba.extending.register_jitable``
(``_nrt=False``), so numba code that calls it compiles it into the caller. Consequences:

- No helper has a numba cache of its own. numba checks a cached function only against its own file, so a
  cached law reading the slot indices of the contact layout (assembled from every law's declarations)
  would load code compiled for an older layout when another law added a slot. A helper is compiled inside
  each kernel that calls it and cached only there, under the kernel's key, which covers every source the
  kernel is built from (:func:`agglo.kernels.kernel_key`).
- No reference counting: with it, the arrays passed to a compiled helper cost atomic incref/decref pairs on
  every call (8 ns per call in a parallel loop, 24 ns in a serial one, against about 1 ns without:
  ``python benchmarks/call_overhead.py``). numba refuses to compile an allocation in such a helper, so that
  promise is checked at compile time.

numba itself (about 0.7 s of a process: its import, scipy's BLAS probe, its target set-up) is loaded by the
first module that takes ``njit`` or ``prange`` from here (``from agglo.jit import njit``): that call
registers every helper marked so far, and later marks register at once. :func:`interpreted_njit` is the
stand-in decorator of a kernel generated to run as plain Python (:func:`agglo.kernels.generate`).
"""
import sys

_PENDING = []              # helpers marked and not yet registered
_REGISTERED = set()        # ids of the helpers registered with numba
_NUMBA = None              # the numba module, once loaded
_INLINED = set()           # ids of the inlined copies made by inlined()
_COPIES = {}               # id of a helper -> (the helper, kept alive so that its id stays its own; its copy)


def _register(fn):
    if id(fn) not in _REGISTERED:
        from numba.extending import register_jitable
        register_jitable(_nrt=False, inline="always" if id(fn) in _INLINED else "never")(fn)
        _REGISTERED.add(id(fn))


def cache_beside_agglos(numba, package=None):
    """numba caches a compiled function beside its source (``__pycache__``) when that folder can be written,
    else under NUMBA_CACHE_DIR, else in the home folder: for agglo installed by another user, with a home
    that cannot be written, each cached function failed ("no locator available"). Then numba's cache goes
    into agglo's cache folder (:func:`agglo.kernels.cache_dir`, which honours AGGLO_CACHE_DIR); a cache
    folder the user chose for numba is kept."""
    import os
    package = package or os.path.dirname(os.path.abspath(__file__))
    pyc = os.path.join(package, "__pycache__")
    if numba.config.CACHE_DIR or os.access(pyc if os.path.isdir(pyc) else package, os.W_OK):
        return
    from .kernels import cache_dir
    numba.config.CACHE_DIR = str(cache_dir() / "numba")


def load_numba():
    """Import numba (once) and register every helper marked so far; returns the numba module."""
    global _NUMBA
    if _NUMBA is None:
        import numba
        cache_beside_agglos(numba)
        _NUMBA = numba
    for fn in _PENDING:
        _register(fn)
    _PENDING.clear()
    return _NUMBA


def numba_loaded():
    """True once numba has been loaded through :func:`load_numba`."""
    return _NUMBA is not None


def hot(fn):
    """Mark ``fn`` as a helper of the kernels (see the module docstring); returns ``fn`` itself. If numba is
    already imported (by the caller's own code, say), it is loaded here and fn registered at once; else
    fn waits for :func:`load_numba`, which your own njit code calling these helpers (criteria.kernel's
    outcome_scalar in a tracker) must call first if it imported agglo before numba."""
    _PENDING.append(fn)
    if _NUMBA is not None or "numba" in sys.modules:
        load_numba()
    return fn


def hot_large(fn):
    """:func:`hot`, for the few large helpers of the per-contact chain (the JKR normal slot, the sliding and
    rolling springs; the composed law of templates/law.py): a kernel that asks for it
    (:func:`agglo.kernels.generate` with ``inline=True``, the many-body engine) binds an :func:`inlined`
    copy of each. Marking changes nothing else: everywhere else they stay calls."""
    fn.large_helper = True
    return hot(fn)


def inlined(fn):
    """A copy of helper ``fn`` that numba inlines into each caller (``register_jitable(inline="always")``),
    one copy per helper and process; ``fn`` itself stays a call. Also a decorator (``@inlined``: the
    function is only ever inlined). LLVM leaves functions as large as the composed law, the JKR normal
    slot and the sliding spring as calls, and a call passes every array argument as a structure of seven
    words, so those calls cost about as much as the arithmetic they make: the composed law on the bonded
    rows of DENSE20K after 20000 steps takes 58 ns inlined against 108 ns called (``python
    benchmarks/call_cost.py``). The copies go into the many-body kernel only: inlined into the pair
    kernels too they doubled a pair kernel's cold compile (21.8 and 18.7 s, against 11.8 and 10.0 s called)
    for no gain (``python benchmarks/pair.py``); in an earlier trial every helper inlined made a cold
    DENSE20K kernel 135 s, against 32 s with none and 40 s with these."""
    if id(fn) not in _COPIES:
        import types
        copy = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
        copy.__doc__, copy.__qualname__, copy.__module__ = fn.__doc__, fn.__qualname__, fn.__module__
        _COPIES[id(fn)] = (fn, copy)
        _INLINED.add(id(copy))
        hot(copy)
    return _COPIES[id(fn)][1]


_COMPILED = {}


def compiled(fn, **options):
    """``njit(cache=True, **options)`` of plain function ``fn``, made once per function: the numba kernel of a
    loop that small calls run as Python (criteria.formula.outcome). (Not for a helper passed to a kernel as
    an argument: numba types that argument by the function object, new in each process, so the kernel's
    on-disk cache would never match; see agglo.fluid.flow_numbered.) Compiled from the copy of fn's module
    that :func:`agglo.kernels.load_module` imports, so its cache covers the helpers of other modules it
    compiles in."""
    key = (fn, tuple(sorted(options.items())))
    if key not in _COMPILED:
        from .kernels import load_module
        same = getattr(load_module(fn.__module__), fn.__name__)
        _COMPILED[key] = load_numba().njit(cache=True, **options)(same)
    return _COMPILED[key]


def interpreted_njit(*args, **options):
    """``njit`` for a kernel run as plain Python: ``@interpreted_njit`` and ``@interpreted_njit(...)`` return
    the function unchanged."""
    if len(args) == 1 and callable(args[0]) and not options:
        return args[0]
    return lambda fn: fn


def __getattr__(name):
    """``njit`` and ``prange`` load numba (module ``__getattr__``, PEP 562): ``from agglo.jit import njit``."""
    if name in ("njit", "prange"):
        return getattr(load_numba(), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
