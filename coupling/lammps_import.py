"""A LAMMPS run of an exported scene back into agglo's outputs: ``agglo import lammps DIR --out RUN_DIR``.

Reads ``DIR/dump.agglo`` (the deck's custom dump: id type radius mass x v omega, every output interval)
and ``DIR/agglo_export.json`` (walls, domain, time step, the atom type -> material map, what was exported;
an atom's material is ``type_material[type - 1]``: the deck has one type per material and size class),
and writes what an agglo run writes -- ``frame_NNNNN.vtu`` + ``frames.pvd``, ``timeseries.h5``,
``summary.json``, ``deposit.png`` -- with the same writers (agglo.output) and statistics
(agglo.analysis.analyse), so ``agglo export openfoam RUN_DIR`` works on it too.

The dump holds no contact history, so contacts are geometric: a particle pair (or particle and wall) is
bonded when the surfaces overlap (gap < 0), the convention of the deck's NCONTACTS_OVERLAP. A JKR neck
stretched into tension (gap between 0 and the break gap, at most delta_C) is missed; a bond at rest sits
at positive overlap (delta_0 = a0^2/(3R)), so this counts settled agglomerates and deposits fully.
Energies other than the kinetic one are not in the dump: summary.json's ``energy`` holds the kinetic
energy only.
"""
from __future__ import annotations

import json
import os
from types import SimpleNamespace

import numpy as np

from agglo.errors import InputError
from agglo.walls import wall_gaps

from .lammps import DATA, DUMP, DUMP_COLUMNS, META, RAN


def read_dump(path):
    """[(step, {column: array})] of a LAMMPS custom dump (text) in file order; a frame of the same step as the
    one before it (the deck's closing write_dump after the last dump frame) is left out."""
    frames = []
    with open(path) as f:
        lines = f.read().splitlines()
    i = 0
    while i < len(lines):        # each frame: its 9 ITEM lines, then exactly NUMBER OF ATOMS rows
        if not (lines[i] == "ITEM: TIMESTEP" and lines[i + 2] == "ITEM: NUMBER OF ATOMS"
                and lines[i + 4].startswith("ITEM: BOX BOUNDS") and lines[i + 8].startswith("ITEM: ATOMS ")):
            raise ValueError(f"line {i + 1} is not the start of a frame (ITEM: TIMESTEP ...): a NUMBER OF ATOMS "
                             "that is not the frame's row count, or lines that are not the deck's dump")
        step = int(lines[i + 1])
        n = int(lines[i + 3])
        cols = lines[i + 8].split()[2:]
        rows = np.array([ln.split() for ln in lines[i + 9:i + 9 + n]], float).reshape(n, len(cols))
        if not frames or frames[-1][0] != step:
            frames.append((step, {c: rows[:, k] for k, c in enumerate(cols)}))
        i += 9 + n
    return frames


# what import_run reads of agglo_export.json (coupling.lammps.export writes them)
META_KEYS = ("scene", "lammps_version", "dt", "steps", "every", "lo", "hi", "periodic", "walls", "mat_rho",
             "injected", "initial", "insert_steps", "differences", "not_exported")


def last_run(frames):
    """The frames of the dump's last LAMMPS run: the deck appends to the dump, so a deck run again in its
    folder adds a second sequence of steps from 0 after the first."""
    k = max([i for i in range(1, len(frames)) if frames[i][0] < frames[i - 1][0]], default=0)
    return frames[k:]


def check_dump_of_deck(src, meta, frames):
    """Refuse a dump that is not the complete run of the deck now in ``src``: the deck's id (printed into
    RAN by LAMMPS when it starts the deck; folders exported before it carry none) must be the export's,
    the dump must hold every frame the deck writes (steps 0..steps at each output interval), and each frame's
    atoms must be those the deck can hold, with finite values, radii in agglo's range, positive masses and
    speeds the contact model takes."""
    rerun = f"rerun the deck (cd {src} && lmp -in in.agglo)"
    if "deck_id" in meta:
        try:
            with open(os.path.join(src, RAN)) as f:
                ran = f.read().strip()
        except OSError:
            raise InputError(f"{src}: no {RAN}: the deck exported there has not run; {rerun}") from None
        if ran != meta["deck_id"]:
            raise InputError(f"{src}: {DUMP} is from another deck than the one exported there last "
                             f"({RAN} holds {ran[:16]!r}, the export {meta['deck_id']!r}); {rerun}")
    from agglo.materials import RANGES, magnitudes
    from agglo.scene import SPEED_MAX
    steps, every = int(meta["steps"]), int(meta["every"])
    want = list(range(0, steps, every)) + [steps]
    got = [st for st, _ in frames]
    if got != want:
        missing = sorted(set(want) - set(got))
        raise InputError(f"{src}: {DUMP} holds the steps {got[0]}..{got[-1]} ({len(got)} frames), the deck writes "
                         f"0..{steps} every {every} ({len(want)} frames)" + (f"; step {missing[0]} is missing"
                                                                            if missing else "") +
                         f" (a run stopped early, a damaged dump or the dump of another deck); {rerun}")
    lo_r, hi_r = RANGES["radius"][:2]
    ntypes = len(type_materials(meta))
    for step, d in frames:
        t = np.asarray(d["type"])
        if len(t) and not (np.all(t == np.round(t)) and t.min() >= 1 and t.max() <= ntypes):
            raise InputError(f"{src}: {DUMP} at step {step} holds atom types outside the deck's 1..{ntypes}: "
                             f"not this deck's; {rerun}")
        ids = np.asarray(d["id"])
        if len(ids) > meta["injected"] or len(np.unique(ids)) != len(ids) or (
                len(ids) and (ids.min() < 1 or ids.max() > meta["injected"])):
            raise InputError(f"{src}: {DUMP} at step {step} holds {len(ids)} atoms with ids outside "
                             f"1..{meta['injected']} or repeated: not this deck's; {rerun}")
        cols = np.column_stack([d[c] for c in DUMP_COLUMNS.split()]) if len(ids) else np.zeros((0, 1))
        v = np.column_stack([d["vx"], d["vy"], d["vz"]])
        bad = ("NaN or inf" if not np.isfinite(cols).all() else
               f"a radius outside [{lo_r:g}, {hi_r:g}] m" if np.any((d["radius"] < lo_r) | (d["radius"] > hi_r)) else
               "a mass that is not positive" if np.any(d["mass"] <= 0) else
               f"a speed above {SPEED_MAX:g} m/s" if len(v) and magnitudes(v).max() > SPEED_MAX else None)
        if bad:
            raise InputError(f"{src}: {DUMP} at step {step} holds {bad}: damaged, or a run gone unstable; {rerun}")


def data_atoms(path):
    """{id: (type, radius, (x, y, z))} of the ``Atoms # sphere`` section of the deck's data file (rows id type
    diameter density x y z; none without the section), or None when the folder has no data file."""
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        lines = f.read().splitlines()
    out = {}
    k = next((i for i, ln in enumerate(lines) if ln.split("#")[0].strip() == "Atoms"), None)
    if k is None:
        return out            # (a scene whose particles all come from sources)
    k += 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    for ln in lines[k:]:
        t = ln.split()
        if not t:
            break
        try:
            out[int(t[0])] = (int(t[1]), 0.5 * float(t[2]), np.array(t[4:7], float))
        except (ValueError, IndexError):
            raise InputError(f"{path}: the Atoms row {ln[:60]!r} is not 'id type diameter density x y z'") from None
    return out


def check_first_frame(src, meta, frame):
    """The atoms of the deck's data file are those of the dump's first frame (step 0): the same ids, types,
    radii and positions (to round-off; across a periodic face, to the box's length). A dump of another
    scene copied into the folder (with or without its deck id) is refused."""
    atoms = data_atoms(os.path.join(src, DATA))
    if atoms is None:
        return
    ids = frame["id"].astype(np.int64)
    at = {int(i): k for k, i in enumerate(ids)}
    lo, hi, per = np.array(meta["lo"], float), np.array(meta["hi"], float), np.array(meta["periodic"], bool)
    L = hi - lo
    tol = 1e-9 * float(np.max(np.abs(np.concatenate([lo, hi]))) or 1.0)
    for i, (typ, r, x) in atoms.items():
        k = at.get(i)
        why = None
        if k is None:
            why = "is missing"
        else:
            dx = np.array([frame[c][k] for c in ("x", "y", "z")]) - x
            dx[per] -= L[per] * np.round(dx[per] / L[per])
            if int(frame["type"][k]) != typ or abs(frame["radius"][k] - r) > 1e-9 * r or np.abs(dx).max() > tol:
                why = "differs in type, radius or position"
        if why:
            raise InputError(f"{src}: atom {i} of {DATA} {why} in {DUMP}'s first frame: the dump is not a run of "
                             f"this deck; rerun the deck (cd {src} && lmp -in in.agglo)")


def _state(d, meta):
    """A duck-typed System (the attributes agglo.analysis reads) from one dump frame."""
    from agglo.contact import layout as L
    from agglo.partition import cell_counts, pair_list
    x = np.column_stack([d["x"], d["y"], d["z"]])
    r = d["radius"]
    n = len(r)
    lo, hi = np.array(meta["lo"]), np.array(meta["hi"])
    per = np.array(meta["periodic"], bool)
    alive = np.ones(n, bool)
    pairs = np.zeros((0, 2), np.int64)
    if n > 1:
        Lb = hi - lo
        inside = x.copy()
        for k in range(3):                 # pair_list bins positions in the box; shrink-wrapped axes may exceed it
            if not per[k]:
                lo[k], hi[k] = min(lo[k], x[:, k].min()), max(hi[k], x[:, k].max() * (1 + 1e-12) + 1e-30)
        Lb = hi - lo
        nc = cell_counts(Lb, per, 2 * r.max(), n)
        pairs = pair_list(inside, r, alive, lo, Lb, per, 0.0, nc)
    bond = np.zeros(len(pairs), bool)
    for p, (i, j) in enumerate(pairs):
        dx = x[j] - x[i]
        for k in range(3):
            if per[k]:
                dx[k] -= Lb[k] * np.floor(dx[k] / Lb[k] + 0.5)
        bond[p] = np.linalg.norm(dx) < r[i] + r[j]
    walls = np.array(meta["walls"], float).reshape(-1, 8)
    wh = np.zeros((n, len(walls), L.NH))
    for k, w in enumerate(walls):
        wh[wall_gaps(w, x, r) < 0, k, L.H_BOND] = 1.0
    ph = np.zeros((len(pairs), L.NH))
    ph[bond, L.H_BOND] = 1.0
    mass = d["mass"]
    I = 0.4 * mass * r * r
    return SimpleNamespace(N=n, alive=alive, pairs=pairs, ph=ph, wh=wh, invm=1.0 / mass, invI=1.0 / I,
                           lo=lo, hi=hi, Lb=hi - lo, periodic=np.asarray(per, bool),
                           count=n, wgeom=walls, x=x, r=r, v=np.column_stack([d["vx"], d["vy"], d["vz"]]),
                           w=np.column_stack([d["omegax"], d["omegay"], d["omegaz"]]),
                           mat=type_materials(meta)[d["type"].astype(np.int64) - 1], id=d["id"].astype(np.int64) - 1)


def type_materials(meta):
    """The material index of each LAMMPS atom type (type t at [t - 1]): agglo_export.json's type_material (one
    type per material and size class); a folder exported before size classes had type = material + 1."""
    tm = meta.get("type_material")
    return np.asarray(tm if tm is not None else range(len(meta["mat_rho"])), np.int64)


def import_run(src, out):
    """Turn the LAMMPS run in ``src`` into agglo's run outputs in ``out``; returns the summary dict."""
    from agglo.analysis import analyse
    from agglo.io import check_new_or_own, folder_lock, write_json
    from agglo.output import plots, write_h5, write_pvd, write_vtu
    mpath, dpath = os.path.join(src, META), os.path.join(src, DUMP)
    if not os.path.isfile(mpath):
        raise InputError(f"{src}: no {META} (not a folder written by 'agglo export lammps')")
    if not os.path.isfile(dpath):
        raise InputError(f"{src}: no {DUMP} (run the deck first: cd {src} && lmp -in in.agglo)")
    if os.path.exists(os.path.join(out, "summary.json")):
        raise InputError(f"--out {out}: already holds a run (summary.json); choose a new folder")
    check_new_or_own(out)
    try:
        with open(mpath) as f:
            meta = json.load(f)
        missing = [k for k in META_KEYS if k not in meta] if isinstance(meta, dict) else list(META_KEYS)
        if missing:                                     # a damaged or foreign agglo_export.json
            raise KeyError(missing[0])
        frames = read_dump(dpath)
    except (ValueError, KeyError, IndexError, TypeError) as e:  # damaged: truncated, or not numbers where numbers go
        raise InputError(f"{src}: {META} or {DUMP} is damaged ({type(e).__name__}: {str(e)[:80]}); rerun the "
                         "deck to write them again") from None
    frames = last_run(frames)
    if not frames:
        raise InputError(f"{dpath}: no frames")
    missing = sorted({c for _, d in frames for c in DUMP_COLUMNS.split() if c not in d})
    if missing:
        raise InputError(f"{dpath}: missing column(s) {missing}; the deck's dump must hold {DUMP_COLUMNS}")
    check_dump_of_deck(src, meta, frames)
    check_first_frame(src, meta, frames[0][1])
    with folder_lock(out):                   # everything above refuses before a file is written
        pvd, series = [], []
        for k, (step, d) in enumerate(frames):
            s = _state(d, meta)
            injected = meta["initial"] + int(np.searchsorted(meta["insert_steps"], step, side="right"))
            stats, lab = analyse(s, injected)
            t = step * meta["dt"]
            name = f"frame_{k:05d}.vtu"
            write_vtu(os.path.join(out, name), s.x, dict(
                radius=s.r, velocity=s.v, spin=s.w, agglomerate_id=lab["agglomerate"], coordination=lab["coordination"],
                deposited=lab["deposited"].astype(np.int64)))
            pvd.append((t, name))
            ke = float(0.5 * ((s.v ** 2).sum(1) / s.invm).sum() + 0.5 * ((s.w ** 2).sum(1) / s.invI).sum())
            series.append(dict(time=t, step=step, id=s.id, x=s.x, v=s.v, w=s.w, r=s.r,
                               rho=1.0 / (s.invm * 4.0 / 3.0 * np.pi * s.r ** 3), mat=s.mat,
                               agglomerate=lab["agglomerate"], deposited=lab["deposited"], contacts=stats["contacts"],
                               kinetic=ke))
        write_pvd(os.path.join(out, "frames.pvd"), pvd)
        write_h5(os.path.join(out, "timeseries.h5"), {
            f"frame_{i:05d}": dict(fr, _attrs=dict(time=fr["time"], step=fr["step"])) for i, fr in enumerate(series)})
        summary = dict(scene=meta["scene"], source=f"LAMMPS ({meta['lammps_version']} generation), imported from {src}",
                       stopped_by="steps", time_s=series[-1]["time"], steps=series[-1]["step"], dt=meta["dt"],
                       escaped=int(injected - s.N), **stats,
                       energy=dict(kinetic=series[-1]["kinetic"]), contacts_from="geometric overlap (gap < 0)",
                       differences=meta["differences"], not_exported=meta["not_exported"])
        write_json(os.path.join(out, "summary.json"), summary)
        plots(os.path.join(out, "deposit.png"), s, stats, lab)
    return summary
