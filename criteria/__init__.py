"""Sticking/rebound criteria for adhesive micron particles.

- :mod:`criteria.analytic` -- JKR scales, the exact energy-balance and head-on sticking velocities,
  literature formulas.
- :mod:`criteria.formula` -- the generalized, fitted criterion: :func:`sticks`, :func:`outcome`,
  :func:`vcn` (numpy arrays in, numpy arrays out), with :class:`Fibre` and :func:`parse_r2` to name body 2.
- :mod:`criteria.kernel` -- the same as scalar functions, also callable inside other njit code; the same again in
  plain C, ``criteria/c/agglo_criterion.h`` (:func:`c_header`), for C/C++ codes (the OpenFOAM plugin).
- :mod:`criteria.sweep`, :mod:`criteria.fit` -- the DEM sweeps (Dask) and the fit that produce the shipped
  coefficients (these, and only these, run the agglo engine).
- :mod:`criteria.cli` -- the ``agglo sweep``, ``agglo fit``, ``agglo criterion`` and ``agglo criterion-report``
  subcommands (registered by :mod:`agglo.cli`).
"""
_FORMULA = ("sticks", "outcome", "vcn", "pair_groups", "wall_groups", "CriterionDomainWarning", "coefficients",
            "Fibre", "parse_r2", "domain", "c_header")


def __getattr__(name):      # keep `import criteria` light: numba loads only for calls of many impacts
    if name in _FORMULA:
        from . import formula
        return getattr(formula, name)
    raise AttributeError(name)


__all__ = list(_FORMULA)
