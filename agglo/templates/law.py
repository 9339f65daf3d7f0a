"""TEMPLATE of the composed contact law (both engines call it). agglo.kernels.generate() replaces the
``BOUND_BY_GENERATOR`` import with the bindings of ``normal, damping, sliding, rolling, twisting`` (agglo.contact.SLOTS) to the selected
sub-model functions of agglo/contact/.

law(p, h, delta, n, vn, vs, vs_drift, wrel, wrel_drift, dt, g): the ``vn``/``vs``/``wrel`` velocities are
those at the evaluation time (dampers use them), the ``_drift`` ones those that moved the bodies over the
last step (springs advance with them). Fills ``g`` (agglo/contact/layout.py) and updates the history ``h``.
In the many-body kernel the generator rebinds ``law`` to an inlined copy (agglo.jit.inlined).
"""
from BOUND_BY_GENERATOR import damping, normal, rolling, sliding, twisting
from agglo.jit import hot_large

from agglo.contact import layout as L


@hot_large
def law(p, h, delta, n, vn, vs, vs_drift, wrel, wrel_drift, dt, g):
    a = normal(p, h, delta, g)
    damping(p, a, vn, g)
    sliding(p, h, a, n, vs, vs_drift, dt, g)
    rolling(p, h, a, n, wrel, wrel_drift, dt, g)
    twisting(p, h, a, n, wrel, wrel_drift, dt, g)
    h[L.H_A] = a
