"""A small OpenFOAM case for particle-wall work: a box meshed by blockMesh, a frozen carrier velocity
(given per cell, for ``icoUncoupledKinematicParcelFoam``), a kinematic cloud fed per particle by
``injectedParticleInjection``. Used by the plugin and tracker tests and the tracker benchmark; a template
for users' own cases.

Patches are the six faces ``xmin xmax ymin ymax zmin zmax``; each is a ``wall`` or an open ``patch``
(parcels escape through it).
"""
from __future__ import annotations

import os
import subprocess

import numpy as np

from .foamfile import dict_text, field_text, write_case_file
from .openfoam import write_injection, write_system

FACES = {  # blockMesh hex vertex numbering: 0 (lo lo lo) 1 (hi lo lo) 2 (hi hi lo) 3 (lo hi lo), +4 at z hi
    "xmin": (0, 4, 7, 3), "xmax": (1, 2, 6, 5), "ymin": (0, 1, 5, 4), "ymax": (3, 7, 6, 2),
    "zmin": (0, 3, 2, 1), "zmax": (4, 5, 6, 7)}


def cell_centres(lo, hi, cells):
    """Centres of blockMesh's cells of a uniform box, in its order (x fastest, then y, then z)."""
    lo, hi, n = np.asarray(lo, float), np.asarray(hi, float), np.asarray(cells)
    ax = [lo[k] + (np.arange(n[k]) + 0.5) * (hi[k] - lo[k]) / n[k] for k in range(3)]
    z, y, x = np.meshgrid(ax[2], ax[1], ax[0], indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def impact_box(case, lo, hi, cells, walls=("ymin",), U=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, 0.0), drag=False,
               rho0=2500.0, nu=1.5e-5, rho_gas=1.2, end_time=0.05, dt=1e-3, max_co=0.3, cloud="kinematicCloud",
               injection_cloud="demInput", particles=None, write_interval=None, integration="analytical"):
    """Write the case (and run blockMesh). ``U``: one vector or a callable of the (n, 3) cell centres.
    ``particles``: dict(x, d, U[, soi]) written as the injectedParticleInjection input."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    os.makedirs(case, exist_ok=True)
    verts = [(lo[0], lo[1], lo[2]), (hi[0], lo[1], lo[2]), (hi[0], hi[1], lo[2]), (lo[0], hi[1], lo[2]),
             (lo[0], lo[1], hi[2]), (hi[0], lo[1], hi[2]), (hi[0], hi[1], hi[2]), (lo[0], hi[1], hi[2])]
    bnd = "".join(f"    {name}\n    {{\n        type {'wall' if name in walls else 'patch'};\n"
                  f"        faces ( ({' '.join(map(str, f))}) );\n    }}\n" for name, f in FACES.items())
    write_case_file(os.path.join(case, "system", "blockMeshDict"), "dictionary", "system", "blockMeshDict",
                    "scale 1;\nvertices\n(\n" + "".join(f"    ({a:.17g} {b:.17g} {c:.17g})\n" for a, b, c in verts)
                    + f")\n;\nblocks\n(\n    hex (0 1 2 3 4 5 6 7) ({cells[0]} {cells[1]} {cells[2]}) "
                    "simpleGrading (1 1 1)\n);\nedges ();\nboundary\n(\n" + bnd + ");\nmergePatchPairs ();\n")
    write_system(case, dict(application="icoUncoupledKinematicParcelFoam", startFrom="startTime", startTime=0,
                            stopAt="endTime", endTime=end_time, deltaT=dt, writeControl="runTime",
                            writeInterval=write_interval or end_time, runTimeModifiable="no"))
    cc = cell_centres(lo, hi, cells)
    u = np.asarray(U(cc) if callable(U) else np.tile(np.asarray(U, float), (len(cc), 1)), float)
    bf = "".join(f"    {name}\n    {{\n        type {'noSlip' if name in walls else 'zeroGradient'};\n    }}\n"
                 for name in FACES)
    write_case_file(os.path.join(case, "0", "U"), "volVectorField", "0", "U",
                    "dimensions [0 1 -1 0 0 0 0];\n\ninternalField nonuniform List<vector>\n"
                    + field_text(u, "vector") + ";\n\nboundaryField\n{\n" + bf + "}\n")
    write_case_file(os.path.join(case, "constant", "transportProperties"), "dictionary", "constant",
                    "transportProperties", dict_text({"rhoInf": rho_gas, "transportModel": "Newtonian", "nu": nu}))
    write_case_file(os.path.join(case, "constant", "g"), "uniformDimensionedVectorField", "constant", "g",
                    f"dimensions [0 1 -2 0 0 0 0];\nvalue ({gravity[0]:.17g} {gravity[1]:.17g} {gravity[2]:.17g});\n")
    write_case_file(os.path.join(case, "constant", "turbulenceProperties"), "dictionary", "constant",
                    "turbulenceProperties", "simulationType laminar;\n")
    forces = ("sphereDrag;\n" if drag else "") + ("gravity;\n" if any(gravity) else "")
    props = {
        "solution": {"active": True, "coupled": False, "transient": "yes", "cellValueSourceCorrection": "off",
                     "maxCo": max_co, "interpolationSchemes": {"rho": "cell", "U": "cell", "mu": "cell"},
                     "integrationSchemes": {"U": integration}},
        "constantProperties": {"rho0": rho0, "youngsModulus": 1e10, "poissonsRatio": 0.3},
    }
    sub = {"injectionModels": {"model1": {"type": "injectedParticleInjection", "SOI": 0, "massTotal": 0,
                                          "parcelBasisType": "fixed", "nParticle": 1, "cloud": injection_cloud,
                                          "positionOffset": [0, 0, 0]}},
           "dispersionModel": "none", "patchInteractionModel": "standardWallInteraction",
           "standardWallInteractionCoeffs": {"type": "rebound", "e": 1, "mu": 0},
           "surfaceFilmModel": "none", "stochasticCollisionModel": "none", "collisionModel": "none"}
    text = dict_text(props) + "subModels\n{\n    particleForces\n    {\n" + "".join(
        f"        {ln}\n" for ln in forces.splitlines()) + "    }\n" + dict_text(sub, 4) + "}\n\ncloudFunctions\n{\n}\n"
    write_case_file(os.path.join(case, "constant", f"{cloud}Properties"), "dictionary", "constant",
                    f"{cloud}Properties", text)
    run_foam(["blockMesh"], case)
    if particles is not None:
        write_injection(case, injection_cloud, particles["x"], particles["d"], particles["U"],
                        particles.get("soi"), check_mesh=False)
    open(os.path.join(case, "case.foam"), "w").close()
    return case


def run_foam(cmd, case, log=None):
    """Run an OpenFOAM utility or solver in ``case``; returns its output (raises with the tail on failure)."""
    from .plugin import foam_env
    p = subprocess.run(cmd + ["-case", case], capture_output=True, text=True, env=foam_env())
    out = p.stdout + p.stderr
    if log:
        with open(log, "w") as fh:
            fh.write(out)
    if p.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed in {case}:\n{out[-2000:]}")
    return out


CHANNEL = dict(L=1e-2, H=2e-3, Z=4e-3, U0=2.0, W=0.1, cells=(20, 8, 8), T=0.05, nu=1.5e-5, rho_gas=1.2)


def channel_flow(c, f=CHANNEL):
    """The channel's frozen gas velocity: shear u_x = U0 y/H over a downwash u_y = -W (1 + sin(pi x/L)/2)."""
    return np.column_stack([f["U0"] * c[:, 1] / f["H"], -f["W"] * (1 + 0.5 * np.sin(np.pi * c[:, 0] / f["L"])),
                            0 * c[:, 0]])


def channel_case(case, n, seed=7, f=CHANNEL):
    """Deposition in a 10 x 2 x 4 mm channel: floor, ceiling and side walls, open ends; n particles
    (log-normal, median 6 um, gsd 1.8, clipped to 2-40 um) released in the gas at rest relative to it.
    Returns the particles dict (x, v, d)."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(0.5e-3, 5e-3, n), rng.uniform(0.3e-3, 1.9e-3, n), rng.uniform(2e-4, 3.8e-3, n)])
    d = np.clip(6e-6 * np.exp(np.log(1.8) * rng.standard_normal(n)), 2e-6, 4e-5)
    p = dict(x=x, d=d, U=channel_flow(x, f))
    impact_box(case, (0, 0, 0), (f["L"], f["H"], f["Z"]), f["cells"], walls=("ymin", "ymax", "zmin", "zmax"),
               U=lambda c: channel_flow(c, f), drag=True, end_time=f["T"], dt=1e-4, nu=f["nu"],
               rho_gas=f["rho_gas"], particles=p)
    return p
