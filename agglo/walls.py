"""Walls of their own material with the same contact laws: infinite planes, axis-aligned boxes (six
inward-facing planes), cylinders of any radius and axis (fibres; particles outside).

Geometry row per wall: ``(kind, px, py, pz, ax, ay, az, radius)``: kind 0 = plane through p with unit
normal a pointing into the particle side; kind 1 = cylinder with axis through p along unit a.
Contact: plane ``delta = r - (x - p).a``, normal (from particle to wall) ``-a``; cylinder
``delta = r + Rc - rho`` with rho the distance from the axis, normal towards the axis. The contact
curvature of a sphere on a cylinder is taken as that of a sphere on a sphere of radius Rc,
``R = r Rc/(r + Rc)`` (the usual DEM choice for fibres), with the wall immovable (m* = particle mass).
"""
import math

import numpy as np

from .jit import hot

PLANE, CYLINDER = 0, 1


@hot
def wall_contact(wg, x, r, n):
    """Overlap of a sphere (centre x, radius r) with one wall; fills n (particle -> wall)."""
    if wg[0] == PLANE:
        d = (x[0] - wg[1]) * wg[4] + (x[1] - wg[2]) * wg[5] + (x[2] - wg[3]) * wg[6]
        n[0], n[1], n[2] = -wg[4], -wg[5], -wg[6]
        return r - d
    d0, d1, d2 = x[0] - wg[1], x[1] - wg[2], x[2] - wg[3]
    al = d0 * wg[4] + d1 * wg[5] + d2 * wg[6]
    q0, q1, q2 = d0 - al * wg[4], d1 - al * wg[5], d2 - al * wg[6]
    rho = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    if rho == 0.0:
        n[0], n[1], n[2] = 1.0, 0.0, 0.0
    else:
        n[0], n[1], n[2] = -q0 / rho, -q1 / rho, -q2 / rho
    return r + wg[7] - rho


@hot
def wall_gap(wg, x, r):
    """-overlap of a sphere with one wall, without the normal (the cheap test before a contact)."""
    if wg[0] == PLANE:
        return (x[0] - wg[1]) * wg[4] + (x[1] - wg[2]) * wg[5] + (x[2] - wg[3]) * wg[6] - r
    d0, d1, d2 = x[0] - wg[1], x[1] - wg[2], x[2] - wg[3]
    al = d0 * wg[4] + d1 * wg[5] + d2 * wg[6]
    q0, q1, q2 = d0 - al * wg[4], d1 - al * wg[5], d2 - al * wg[6]
    return math.sqrt(q0 * q0 + q1 * q1 + q2 * q2) - r - wg[7]


def wall_gaps(wg, x, r):
    """:func:`wall_gap` of many spheres (rows of x, radii r) with one wall, in numpy (set-up and analysis
    code): plane ``(x - p).a - r``, cylinder ``|(x - p) - ((x - p).a) a| - r - Rc``."""
    d = np.asarray(x, float) - wg[1:4]
    a = wg[4:7]
    if wg[0] == PLANE:
        return d @ a - r
    return np.linalg.norm(d - np.outer(d @ a, a), axis=1) - r - wg[7]


def plane(point, normal):
    a = np.asarray(normal, float)
    a = a / np.linalg.norm(a)
    return np.array([PLANE, *point, *a, 0.0])


def cylinder(point, axis, radius):
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.array([CYLINDER, *point, *a, radius])


def box(lo, hi):
    """Six planes of an axis-aligned box holding the particles inside."""
    out = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        out.append(plane(lo, e))
        out.append(plane(hi, -e))
    return out


def same_wall(a, b, tol=1e-12):
    """Whether two wall rows are one wall: two planes with the same unit normal and offset n . point (the
    same side of the same plane), or two cylinders with the same radius and axis line (the axis up to its
    sign; the second point's distance from the first axis). ``tol`` is relative: to 1 for the directions, to
    the points' and radii's size for the lengths."""
    if a[0] != b[0]:
        return False
    pa, na, pb, nb = a[1:4], a[4:7], b[1:4], b[4:7]
    size = max(np.abs(pa).max(), np.abs(pb).max(), a[7], b[7])
    if a[0] == PLANE:
        return np.abs(na - nb).max() <= tol and abs(na @ pa - nb @ pb) <= tol * size
    sign = 1.0 if na @ nb > 0.0 else -1.0
    off = (pb - pa) - ((pb - pa) @ na) * na
    return (np.abs(na - sign * nb).max() <= tol and abs(a[7] - b[7]) <= tol * size
            and np.linalg.norm(off) <= tol * size)


REGION_WALL_MODES = ("agglo", "lammps2025")     # [models] region_walls: see lammps_region_wall


@hot
def lammps_region_wall(wg):
    """Whether LAMMPS can place wall row ``wg`` only as ``fix wall/gran/region``: a cylinder (fix wall/gran's
    zcylinder holds spheres inside it), or a plane whose normal is not along x, y or z (|n_k| within 1e-12 of
    1); an axis-aligned plane is ``fix wall/gran {x,y,z}plane``. The one rule of the exporter
    (coupling.lammps.wall_lines) and of the engine's ``region_walls = "lammps2025"`` mode, which mirrors LAMMPS
    22 Jul 2025's region walls: fix_wall_gran_region.cpp searches a sphere's contacts within
    radius + pulloff_distance(radius, 0), and GranSubModNormalJKR::pulloff_distance(radi, radj) is 0 for
    radi radj/(radi + radj) = 0, so such a contact ends at zero overlap (no JKR neck, no hysteresis)."""
    if wg[0] != PLANE:
        return True
    return abs(max(abs(wg[4]), abs(wg[5]), abs(wg[6])) - 1.0) > 1e-12

