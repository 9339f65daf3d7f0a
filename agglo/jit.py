"""How the hot numba helpers are compiled.

:data:`hot` is ``njit(cache=True, _nrt=False)``: for the small functions called per contact or per
particle inside the kernels' loops (contact laws, kinematics, walls, flows, minimum image). They allocate
nothing, so they need none of numba's reference counting; with it, every array passed to a compiled
helper costs an atomic incref/decref pair per call, which measured 20 ns (parallel loop) to 70 ns
(serial loop) per call here, more than the arithmetic of a contact law. numba refuses to compile an
allocation in such a function, so the promise is checked at compile time.
"""
from numba import njit

hot = njit(cache=True, _nrt=False)
