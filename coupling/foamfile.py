"""OpenFOAM ASCII files, written and read by hand (foamlib parses ``positions`` in quadratic time and
writes forms one reader or the other rejects; see docs/openfoam/OPENFOAM.md).

Forms used (all accepted by OpenFOAM v1912 and by pyvista's OpenFOAM reader):
- fields: ``N``, ``(``, one value per line, ``)``; classes scalarField, vectorField, labelField;
- Cartesian cloud positions: ``N``, ``(``, one ``(x y z) celli`` per line, ``)``, celli = -1 meaning
  "find the cell";
- dictionaries: ``key value;`` lines and ``name { ... }`` blocks.
"""
from __future__ import annotations

import os
import re

import numpy as np

from agglo.errors import InputError

BANNER = ("/*--------------------------------*- C++ -*----------------------------------*\\\n"
          "  written by agglo (coupling.foamfile)\n"
          "\\*---------------------------------------------------------------------------*/\n")


def header(cls, location, obj):
    return (f"{BANNER}FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       {cls};\n"
            f"    location    \"{location}\";\n    object      {obj};\n}}\n"
            "// * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //\n\n")


def _num(a):
    return np.char.mod("%.17g", np.asarray(a, np.float64))


def field_text(values, kind):
    """Body of a scalarField / vectorField / labelField (``kind``: 'scalar', 'vector', 'label')."""
    v = np.asarray(values)
    if kind == "label":
        rows = np.char.mod("%d", v.astype(np.int64))
    elif kind == "scalar":
        rows = _num(v)
    else:
        s = _num(v.reshape(-1, 3))
        rows = np.char.add(np.char.add(np.char.add(np.char.add(np.char.add("(", s[:, 0]), " "), s[:, 1]), " "),
                           np.char.add(s[:, 2], ")"))
    return f"{len(rows)}\n(\n" + "\n".join(rows.tolist()) + ("\n" if len(rows) else "") + ")\n"


def positions_text(x, celli=None):
    x = np.asarray(x, np.float64).reshape(-1, 3)
    c = np.full(len(x), -1, np.int64) if celli is None else np.asarray(celli, np.int64)
    s = _num(x)
    rows = [f"({a} {b} {d}) {k}" for a, b, d, k in zip(s[:, 0], s[:, 1], s[:, 2], c)]
    return f"{len(rows)}\n(\n" + "\n".join(rows) + ("\n" if rows else "") + ")\n"


CLASS = {"scalar": "scalarField", "vector": "vectorField", "label": "labelField"}


def dict_text(d, indent=0):
    """A nested dict as OpenFOAM dictionary entries (lists become ``( a b c )``)."""
    pad = " " * indent
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out.append(f"{pad}{k}\n{pad}{{\n{dict_text(v, indent + 4)}{pad}}}\n")
        else:
            out.append(f"{pad}{k:<15} {value_text(v)};\n")
    return "".join(out)


def value_text(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "(" + " ".join(value_text(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:.17g}"
    return str(v)


# ---------------------------------------------------------------------- reading (the tracker)
_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def blank_comments(text):
    """``text`` with each comment's characters (newlines kept) turned into spaces: the offsets are those of
    ``text``, so an entry found in the result is where it is in ``text`` and is never one in a comment."""
    return _COMMENT.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)


def depth_at(code, pos):
    """How many ``{ }`` blocks of ``code`` (comments blanked) enclose offset ``pos``: 0 is the top level."""
    return code.count("{", 0, pos) - code.count("}", 0, pos)


def strip(text):
    """Remove comments and the FoamFile header block."""
    text = _COMMENT.sub("", text)
    return re.sub(r"FoamFile\s*\{[^}]*\}", "", text, count=1)


def read_list(path):
    """A counted ASCII list (field or positions) as a list of strings, one per entry; also the uniform
    short form ``N{value}``."""
    with open(path) as fh:
        body = strip(fh.read()).strip()
    m = re.match(r"(\d+)\s*\{([^}]*)\}", body)
    if m:
        return [m.group(2).strip()] * int(m.group(1))
    m = re.match(r"(\d+)\s*\(", body)
    if not m:
        raise ValueError(f"{path}: not a counted ASCII list")
    n = int(m.group(1))
    inner = body[m.end():body.rstrip().rfind(")")]
    if n == 0:
        return []
    if "(" in inner:        # vectors or positions: one entry per line
        rows = [ln.strip() for ln in inner.strip().splitlines() if ln.strip()]
    else:
        rows = inner.split()
    if len(rows) != n:
        raise ValueError(f"{path}: count {n} but {len(rows)} entries")
    return rows


def write_case_file(path, cls, location, obj, body):
    from agglo.io import write_text
    write_text(path, header(cls, location, obj) + body)


def time_name(t):
    """An OpenFOAM time-directory name (timeFormat general, 9 significant digits)."""
    return "0" if t == 0 else f"{t:.9g}"


# ---------------------------------------------------------------------- a polyMesh, checked
MESH_FILES = ("points", "faces", "owner", "neighbour", "boundary")


def read_boundary(path):
    """[(name, type, nFaces, startFace)] of a polyMesh boundary file; a patch without a whole nFaces or
    startFace is refused."""
    with open(path) as fh:
        body = strip(fh.read())
    out = []
    for m in re.finditer(r"(\w+)\s*\{([^}]*)\}", body):
        d = {k: v.strip() for k, v in re.findall(r"(\w+)\s+([^;]+);", m.group(2))}
        try:
            nfaces, start = int(d["nFaces"]), int(d["startFace"])
        except (KeyError, ValueError):
            raise InputError(f"{path}: patch {m.group(1)} needs whole nFaces and startFace entries "
                             f"(got nFaces {d.get('nFaces')!r}, startFace {d.get('startFace')!r})") from None
        out.append((m.group(1), d.get("type", "patch"), nfaces, start))
    return out


def read_poly_mesh(case):
    """(points (P, 3), faces [index arrays], owner (F,), neighbour (I,), patches) of ``case``'s
    constant/polyMesh, checked for what OpenFOAM's own mesh check takes for granted: finite points, faces
    of at least three points that exist, an owner per face, neighbours for the internal faces only, cells
    numbered from 0 with at least one, and patches that cover the boundary faces in order (startFace of
    each = the end of the one before, the first at the end of the internal faces, the last at the last
    face). Any other mesh is refused in one line naming the file (a short owner list, a patch's nFaces
    off by some faces, or a face index past the points was read on silently or ended in a traceback)."""
    pm = os.path.join(case, "constant", "polyMesh")
    for f in MESH_FILES:
        path = os.path.join(pm, f)
        if not os.path.isfile(path):
            if os.path.isfile(path + ".gz"):
                raise InputError(f"{case}: constant/polyMesh/{f}.gz is compressed; write the mesh uncompressed "
                                 "(writeCompression off in system/controlDict, then foamFormatConvert)")
            raise InputError(f"{case}: no mesh (constant/polyMesh/{f} is missing; run blockMesh first)")
    try:
        pts = np.array([[float(t) for t in r.strip("()").split()] for r in read_list(os.path.join(pm, "points"))])
        faces = [np.array(r[r.index("(") + 1:r.rindex(")")].split(), np.int64)
                 for r in read_list(os.path.join(pm, "faces"))]
        owner = np.array(read_list(os.path.join(pm, "owner")), np.int64)
        nbr = np.array(read_list(os.path.join(pm, "neighbour")), np.int64)
    except ValueError as e:
        raise InputError(f"{pm}: cannot read the mesh ({e}); write it in ASCII (foamFormatConvert)") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.isfinite(pts).all():
        raise InputError(f"{pm}/points: give three finite coordinates per point (got "
                         f"{'no points' if pts.size == 0 else 'another shape or NaN/inf'})")
    nf = len(faces)
    for k, f in enumerate(faces):
        if len(f) < 3 or f.min() < 0 or f.max() >= len(pts):
            raise InputError(f"{pm}/faces: face {k} {f.tolist()} needs at least 3 points numbered 0 .. "
                             f"{len(pts) - 1}")
    if len(owner) != nf:
        raise InputError(f"{pm}/owner: {len(owner)} entries for {nf} faces (one owner cell per face)")
    if len(nbr) > nf:
        raise InputError(f"{pm}/neighbour: {len(nbr)} entries for {nf} faces (one per internal face)")
    if nf == 0 or len(owner) == 0:
        raise InputError(f"{pm}: the mesh has no cells")
    ncells = int(owner.max()) + 1
    if owner.min() < 0 or (len(nbr) and (nbr.min() < 0 or nbr.max() >= ncells)):
        raise InputError(f"{pm}: owner and neighbour cells must be numbered 0 .. {ncells - 1}")
    patches = read_boundary(os.path.join(pm, "boundary"))
    end = len(nbr)
    for name, typ, n, start in patches:
        if n < 0 or start != end:
            raise InputError(f"{pm}/boundary: patch {name} has startFace {start} and nFaces {n}; the patches must "
                             f"cover the boundary faces {len(nbr)} .. {nf - 1} in order (expected startFace {end})")
        end = start + n
    if end != nf:
        raise InputError(f"{pm}/boundary: the patches end at face {end}, the mesh has {nf} faces ({len(nbr)} "
                         "internal): nFaces and startFace do not match faces and neighbour")
    return pts, faces, owner, nbr, patches
