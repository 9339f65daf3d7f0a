"""How the hot numba helpers are compiled.

:data:`hot` is ``njit(cache=True, _nrt=False)``: for the small functions called per contact or per
particle inside the kernels' loops (kinematics, walls, flows, minimum image, the JKR closed forms). They
allocate nothing, so they need none of numba's reference counting; with it, the arrays passed to a compiled
helper cost atomic incref/decref pairs on every call: 8 ns per call in a parallel loop and 24 ns in a serial
one against about 1 ns without (``python benchmarks/call_overhead.py``, three array arguments). numba
refuses to compile an allocation in such a function, so the promise is checked at compile time.

:data:`hot_layout` is the same without numba's own cache, for the helpers that read the contact layout
(``agglo.contact.layout``'s slot indices, assembled from every law's declarations) or call another
module's helpers. numba's cache of a function is checked only against that function's own file: a law
whose file is unchanged would load code compiled for the slot indices of an older layout (a slot added by
another law shifts them), and the kernels that call it would embed it. These helpers are compiled in the
process that compiles a kernel and cached only inside it, under the kernel's key, which covers every source
the kernel is built from (:func:`agglo.kernels.kernel_key`).
"""
from numba import njit

hot = njit(cache=True, _nrt=False)
hot_layout = njit(cache=False, _nrt=False)
