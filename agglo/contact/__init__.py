"""Contact sub-models and their composition.

Slots (DESIGN.md section 4, after LAMMPS GRANULAR's sub-model registry): ``normal`` (``jkr``; gamma = 0
gives Hertz), ``damping`` (``viscous`` | ``none``), ``sliding`` (``spring`` | ``none``), ``rolling``
(``spring`` | ``none``), ``twisting`` (``spring`` | ``none``). :func:`agglo.kernels.generate` composes one
numba kernel of exactly the selected pieces (``agglo/templates/law.py``): a slot that is ``none`` is a
no-op function inlined into the kernel, not a run-time branch. Material values travel in the ``p`` array,
so changing a value never recompiles; changing a model does.

Law signature (both engines call it): ``law(p, h, delta, n, vn, vs, vs_drift, wrel, wrel_drift, dt, g)``
-- the ``vs``/``wrel``/``vn`` velocities are those at the evaluation time (used by dampers), the ``_drift``
ones those that moved the bodies over the last step (used to advance the springs).
"""
import numpy as np

from . import layout as L
# the laws declare their slots on import, in this order (the layout, agglo/contact/layout.py)
from .jkr import BREAK_MODES, landmarks, normal_jkr  # noqa: I001
from .damping import DAMPING_MASS, damping_none, damping_viscous, effective_alpha
from .sliding import sliding_none, sliding_spring
from .rolling import rolling_none, rolling_spring
from .twisting import twisting_none, twisting_spring

# the engines' own slots: the torque arms (i, j) they used with a law's forces, kept in g so the power of
# a stored force is taken with its own arms
L.declare("engine", output=(("ARM", 2),))
L.freeze()

from .params import fill_params  # noqa: E402  (after the layout is complete)

REGISTRY = {
    "normal": {"jkr": normal_jkr},
    "damping": {"viscous": damping_viscous, "none": damping_none},
    "sliding": {"spring": sliding_spring, "none": sliding_none},
    "rolling": {"spring": rolling_spring, "none": rolling_none},
    "twisting": {"spring": twisting_spring, "none": twisting_none},
}
SLOTS = tuple(REGISTRY)
DEFAULT_SELECTION = dict(normal="jkr", damping="viscous", sliding="spring", rolling="spring",
                         twisting="spring")

def selection_key(sel):
    return tuple(sel[s] for s in SLOTS)


def validate_selection(sel):
    for slot in SLOTS:
        if sel.get(slot) not in REGISTRY[slot]:
            raise ValueError(f"{slot} = {sel.get(slot)!r}: choose one of {sorted(REGISTRY[slot])}")
    return sel


def contact_params(pp, break_at="overlap", damping_mass="effective", damping_on=True):
    """The ``p`` array of one contact from :class:`agglo.materials.PairProperties`."""
    if break_at not in BREAK_MODES:
        raise ValueError(break_at)
    p = np.zeros(L.NP)
    alpha = effective_alpha(pp.e0, damping_mass) if damping_on else 0.0
    fill_params(p, pp.R, pp.m_eff, pp.E_eff, pp.G_eff, pp.gamma, pp.mu, pp.xi_crit, alpha, break_at == "overlap")
    return p


__all__ = ["REGISTRY", "SLOTS", "DEFAULT_SELECTION", "selection_key", "validate_selection", "contact_params",
           "BREAK_MODES", "DAMPING_MASS", "landmarks"]
