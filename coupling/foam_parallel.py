"""Particles into a decomposed OpenFOAM case (``decomposePar`` done; ``mpirun -np N SOLVER -parallel``).

``decomposePar`` carries a Lagrangian cloud written before it into the processor folders only as barycentric
``coordinates`` without the fields an injection reads, so each processor's part is written there directly
(replacing decomposePar's copy of a cloud agglo wrote, never a cloud of the user's): every particle goes to the processor that owns the mesh cell
holding it (``processorK/constant/polyMesh/cellProcAddressing`` maps the processor's cells to the whole
mesh's), as ``injectedParticleInjection`` input, with the serial writer (coupling.openfoam.write_injection).
"""
from __future__ import annotations

import glob
import os
import re
import shutil

import numpy as np

from agglo.errors import InputError


def processors(case):
    """The processor folders of a decomposed case, in rank order."""
    found = glob.glob(os.path.join(case, "processor*"))
    dirs = sorted((d for d in found if re.fullmatch(r"processor\d+", os.path.basename(d))),
                  key=lambda d: int(os.path.basename(d)[9:]))
    if not dirs:
        raise InputError(f"{case}: no processor* folders (run decomposePar first)")
    return dirs


def cell_owner(case):
    """Rank owning each cell of the whole mesh (from each processor's cellProcAddressing)."""
    parts = []
    for k, d in enumerate(processors(case)):
        path = os.path.join(d, "constant", "polyMesh", "cellProcAddressing")
        if not os.path.isfile(path):
            raise InputError(f"{path} is missing (decomposePar writes it)")
        txt = open(path).read()
        body = txt[txt.index("(", txt.rindex("}")) + 1:txt.rindex(")")]
        parts.append((k, np.array(body.split(), dtype=np.int64)))
    owner = np.full(sum(len(c) for _, c in parts), -1, np.int64)
    for k, c in parts:
        owner[c] = k
    return owner


def plan_injection_decomposed(case, cloud, x):
    """Every check of :func:`write_injection_decomposed`, nothing written: the rank owning each point (points
    outside the mesh are refused, naming the first), and whether each processor's cloud of that name is
    decomposePar's copy of agglo's whole-case cloud (replaced) or absent; a processor cloud of the user's is
    refused."""
    from .foamfile import time_name
    from .openfoam import check_case, check_inside, check_replaceable, mesh_cells
    x = np.asarray(x, float).reshape(-1, 3)
    check_case(case)
    check_inside(case, x)
    rank = cell_owner(case)[mesh_cells(case, x)]
    dirs = processors(case)
    t = time_name(0.0)
    whole = os.path.join(case, t, "lagrangian", cloud)
    if os.path.isdir(whole):
        # the whole case's cloud must be agglo's; decomposePar's copies of it in the processor folders
        # (OpenFOAM-written 'coordinates', no positions) are then ours to replace
        check_replaceable(case, t, cloud, "injectedParticle", "cloud")
    copies = [os.path.isdir(whole) and os.path.isdir(os.path.join(p, t, "lagrangian", cloud)) for p in dirs]
    for p, copy in zip(dirs, copies):
        if not copy:
            check_replaceable(p, t, cloud, "injectedParticle", "cloud")   # a processor cloud of the user's
    return rank, dirs, copies


def write_injection_decomposed(case, cloud, x, d, U):
    """Each processor's share of the particles as ``injectedParticleInjection`` input cloud ``cloud`` at time 0
    (checked first by :func:`plan_injection_decomposed`). Returns the particle count per rank."""
    from .openfoam import write_injection
    x = np.asarray(x, float).reshape(-1, 3)
    rank, dirs, copies = plan_injection_decomposed(case, cloud, x)
    d, U = np.asarray(d, float).reshape(len(x)), np.asarray(U, float).reshape(len(x), 3)
    for k, (p, copy) in enumerate(zip(dirs, copies)):
        if copy:
            shutil.rmtree(os.path.join(p, "0", "lagrangian", cloud))
        m = rank == k
        write_injection(p, cloud, x[m], d[m], U[m], check_mesh=False)
    return np.bincount(rank, minlength=len(dirs))


def is_decomposed(case):
    """True if ``case`` holds processor folders (decomposePar ran)."""
    return any(re.fullmatch(r"processor\d+", os.path.basename(d)) and os.path.isdir(d)
               for d in glob.glob(os.path.join(glob.escape(case), "processor*")))
