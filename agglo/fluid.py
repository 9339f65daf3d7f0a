"""Fluid and body forces: prescribed flows, Stokes drag with Cunningham slip, Brownian force.

Drag (Stokes with the Cunningham correction, Davies 1945 constants; optional Schiller & Naumann 1933
finite-Reynolds factor)::

    F = 6 pi mu r (u - v) f(Re) / C_c,   C_c = 1 + Kn (1.257 + 0.4 exp(-1.1/Kn)),  Kn = lambda/r,
    f = 1 + 0.15 Re^0.687 (if finite_re),  Re = 2 r rho_gas |u - v| / mu

Terminal settling speed in still gas (tested): ``v_t = m g C_c/(6 pi mu r)`` (buoyancy neglected).
Brownian force (Einstein/Langevin fluctuation-dissipation): each component ``sqrt(2 k T zeta/dt) N(0,1)``
with ``zeta = 6 pi mu r/C_c``; the normal deviates come from a counter-based generator (splitmix64 of seed,
step, particle, component), so a run is reproducible and independent of the thread count.

Flows ``u(x)`` (``FLOWS``), each a numba function of the position and a parameter array ``fp``:
- ``uniform``: fp = (Ux, Uy, Uz)
- ``shear``: u_f = rate * x_g along axis f; fp = (rate, g, f)
- ``stagnation`` (plane stagnation flow onto a wall at x_n = s): u_n = -a (x_n - s), u_t = a (x_t - t0);
  fp = (a, n, t, s, t0)
- ``cylinder`` (potential flow past a cylinder of radius Rc on the z axis through (cx, cy), free stream U
  along x): u = U (1 - Rc^2 (x'^2 - y'^2)/rho^4, -2 Rc^2 x' y'/rho^4, 0); fp = (U, Rc, cx, cy); zero inside
- ``grid``: trilinear interpolation of a velocity field on a regular grid (the interface CFD output
  feeds); fp = (x0, y0, z0, hx, hy, hz), the field (nx, ny, nz, 3) passed separately; zero outside.
"""
import math

import numpy as np

from .jit import hot

K_B = 1.380649e-23


@hot
def flow_uniform(x, fp, grid, u):
    u[0], u[1], u[2] = fp[0], fp[1], fp[2]


@hot
def flow_shear(x, fp, grid, u):
    u[0] = u[1] = u[2] = 0.0
    u[int(fp[2])] = fp[0] * x[int(fp[1])]


@hot
def flow_stagnation(x, fp, grid, u):
    u[0] = u[1] = u[2] = 0.0
    n, t = int(fp[1]), int(fp[2])
    u[n] = -fp[0] * (x[n] - fp[3])
    u[t] = fp[0] * (x[t] - fp[4])


@hot
def flow_cylinder(x, fp, grid, u):
    U, Rc = fp[0], fp[1]
    X, Y = x[0] - fp[2], x[1] - fp[3]
    r2 = X * X + Y * Y
    u[2] = 0.0
    if r2 <= Rc * Rc:
        u[0] = u[1] = 0.0
        return
    k = Rc * Rc / (r2 * r2)
    u[0] = U * (1.0 - k * (X * X - Y * Y))
    u[1] = -U * 2.0 * k * X * Y


@hot
def flow_grid(x, fp, grid, u):
    nx, ny, nz = grid.shape[0], grid.shape[1], grid.shape[2]
    fx, fy, fz = (x[0] - fp[0]) / fp[3], (x[1] - fp[1]) / fp[4], (x[2] - fp[2]) / fp[5]
    u[0] = u[1] = u[2] = 0.0
    if fx < 0 or fy < 0 or fz < 0 or fx > nx - 1 or fy > ny - 1 or fz > nz - 1:
        return
    i, j, k = min(int(fx), nx - 2), min(int(fy), ny - 2), min(int(fz), nz - 2)
    a, b, c = fx - i, fy - j, fz - k
    for di in range(2):
        for dj in range(2):
            for dk in range(2):
                wgt = (a if di else 1 - a) * (b if dj else 1 - b) * (c if dk else 1 - c)
                for d in range(3):
                    u[d] += wgt * grid[i + di, j + dj, k + dk, d]


FLOWS = {"uniform": flow_uniform, "shear": flow_shear, "stagnation": flow_stagnation,
         "cylinder": flow_cylinder, "grid": flow_grid}
FLOW_NPARAMS = {"uniform": 3, "shear": 3, "stagnation": 5, "cylinder": 4, "grid": 6}
FLOW_NUMBER = {name: k for k, name in enumerate(FLOWS)}


@hot
def flow_numbered(k, x, fp, grid, u):
    """u(x) of flow number ``k`` (``FLOW_NUMBER``): the flow chosen at run time, for a kernel compiled once
    for every flow (criteria.collisions_kernel). A flow passed to a kernel as a function argument instead
    is typed by the function object, which is new in each process, so numba's on-disk cache never matched
    and each process compiled the kernel again (and added an entry to the cache)."""
    if k == 0:
        flow_uniform(x, fp, grid, u)
    elif k == 1:
        flow_shear(x, fp, grid, u)
    elif k == 2:
        flow_stagnation(x, fp, grid, u)
    elif k == 3:
        flow_cylinder(x, fp, grid, u)
    else:
        flow_grid(x, fp, grid, u)


@hot
def cunningham(r, mfp):
    kn = mfp / r
    return 1.0 + kn * (1.257 + 0.4 * math.exp(-1.1 / kn)) if mfp > 0 else 1.0



@hot
def splitmix(z):
    z = (z + np.uint64(0x9E3779B97F4A7C15))
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@hot
def normal_deviate(seed, step, i, k):
    """A standard normal deviate that depends only on (seed, step, i, k) (Box-Muller on two uniforms)."""
    base = splitmix(np.uint64(seed) * np.uint64(0x100000001B3) + np.uint64(step))
    z1 = splitmix(base ^ (np.uint64(i) * np.uint64(6) + np.uint64(2 * k)))
    z2 = splitmix(base ^ (np.uint64(i) * np.uint64(6) + np.uint64(2 * k + 1)))
    u1 = ((z1 >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)
    u2 = (z2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
