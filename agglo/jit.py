"""How the hot numba helpers are compiled.

:data:`hot` is ``njit(cache=True, _nrt=False)``: for the small functions called per contact or per
particle inside the kernels' loops (contact laws, kinematics, walls, flows, minimum image). They allocate
nothing, so they need none of numba's reference counting; with it, the arrays passed to a compiled helper
cost atomic incref/decref pairs on every call: 8 ns per call in a parallel loop and 24 ns in a serial one
against about 1 ns without (``python benchmarks/call_overhead.py``, three array arguments). numba refuses
to compile an allocation in such a function, so the promise is checked at compile time.
"""
from numba import njit

hot = njit(cache=True, _nrt=False)
