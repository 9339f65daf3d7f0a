"""The run loop: ``agglo run SCENE.toml --out DIR [--resume]``.

Between kernel calls the loop injects particles from the sources (particle k of source s enters at
``start + k/rate``; its position, size and velocity come from a generator seeded by (seed, s, k), so they do
not depend on when the run was interrupted), removes particles that leave through a non-periodic face
(outflow), checks the stop conditions every CHECK steps, writes frames (VTU + PVD, HDF5 time series),
checkpoints (HDF5 with the complete state: particles, neighbour list, contact history, energy tallies,
counters) and prints a progress line. ``--resume`` continues from the last checkpoint; the resumed run equals
the uninterrupted one to round-off (tested by killing a run). All files are written atomically.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from .io import write_json
from .output import plots, read_h5, write_h5, write_pvd, write_vtu

CHECK = 200
STATE_ARRAYS = ("x", "v", "w", "F", "T", "fb", "r", "invm", "invI", "mat", "alive", "wh", "wpp", "wg", "wn",
                "wrel", "wslip", "pairs", "ph", "pp", "pg", "pn", "prel", "pslip", "xref", "trav", "work", "totals")


class Runner:
    def __init__(self, scene, out, resume=False, progress=True, stream=sys.stderr):
        self.scene, self.out, self.progress, self.stream = scene, out, progress, stream
        self.sysm, self.report = scene.build()
        self.n_src = [0] * len(scene.sources)
        self.escaped = 0
        self.frames = []
        self.series = []
        self.wall0 = time.perf_counter()
        self.last_print = 0.0
        self.sysm.dt = float(self.sysm.dt)
        if resume:
            self._load(os.path.join(out, "checkpoint.h5"))

    # ------------------------------------------------------------------ sources and outflow
    def _inject(self):
        s = self.sysm
        for k, src in enumerate(self.scene.sources):
            while self.n_src[k] < src["count"] and src["start"] + self.n_src[k] / src["rate"] <= s.time + 1e-15:
                rng = np.random.default_rng([self.scene.seed, k, self.n_src[k]])
                kind, a, b = src["size"]
                r = a if kind == "mono" else float(a * np.exp(np.log(b) * rng.standard_normal()))
                placed = False
                for _ in range(50):
                    x = src["lo"] + rng.uniform(size=3) * (src["hi"] - src["lo"])
                    live = s.alive[:s.count]
                    if live.any():
                        dx = s.x[:s.count][live] - x
                        for ax in range(3):         # minimum image on periodic axes
                            if s.periodic[ax]:
                                dx[:, ax] -= s.Lb[ax] * np.floor(dx[:, ax] / s.Lb[ax] + 0.5)
                        d = np.linalg.norm(dx, axis=1) - s.r[:s.count][live] - r
                        if d.min() <= 0:
                            continue
                    placed = True
                    break
                if not placed:
                    break          # region full for now: try again at the next check
                if isinstance(src["velocity"], str):
                    u = np.zeros(3)
                    if s.flow:
                        from .fluid import FLOWS
                        FLOWS[s.flow](x, s.fp, s.grid, u)
                else:
                    u = src["velocity"]
                s.add(x, u, r, self.scene.materials[src["mat"]].rho, src["mat"])
                self.n_src[k] += 1

    def _outflow(self):
        s = self.sysm
        if not self.scene.outflow:
            return
        live = np.nonzero(s.alive)[0]
        bad = np.zeros(len(live), bool)
        for k in range(3):
            if not s.periodic[k]:
                bad |= (s.x[live, k] < s.lo[k]) | (s.x[live, k] > s.hi[k])
        if bad.any():
            self.escaped += int(bad.sum())
            s.remove(live[bad])

    def injected(self):
        return sum(self.n_src) if self.scene.sources else self.sysm.count

    def _done(self):
        sc, s = self.scene, self.sysm
        if sc.stop_steps is not None and s.step >= sc.stop_steps:
            return "steps"
        if sc.stop_time is not None and s.time >= sc.stop_time * (1 - 1e-12):
            return "time"
        exhausted = all(n >= src["count"] for n, src in zip(self.n_src, sc.sources))
        if (sc.stop_settled or sc.stop_injected) and exhausted:
            from .analysis import deposited_mask
            free = int((s.alive & ~deposited_mask(s)).sum())
            if sc.stop_injected and exhausted and free == 0:
                return "injected and settled"
            if sc.stop_settled and exhausted and free == 0:
                return "settled"
        return None

    # ------------------------------------------------------------------ main loop
    def run(self):
        sc, s = self.scene, self.sysm
        os.makedirs(self.out, exist_ok=True)
        total = sc.stop_steps or int(np.ceil(sc.stop_time / s.dt))
        if sc.stop_time is not None:
            total = min(total, int(np.ceil(sc.stop_time / s.dt)))
        if s.step == 0:
            self._inject()
            self._frame()
        reason = None
        while True:
            reason = self._done()
            if reason:
                break
            nxt = min(self._next(sc.out_every), self._next(CHECK), total,
                      self._next(sc.checkpoint_every) if sc.checkpoint_every else total)
            s.run(max(1, nxt - s.step))
            if s.step % CHECK == 0 or s.step >= total:
                self._outflow()
                self._inject()
            if s.step % sc.out_every == 0:
                self._frame()
            if sc.checkpoint_every and s.step % sc.checkpoint_every == 0:
                self._save(os.path.join(self.out, "checkpoint.h5"))
            self._print(total)
        if not self.frames or self.frames[-1][0] != s.time:
            self._frame()
        return self._finish(reason)

    def _next(self, every):
        return (self.sysm.step // every + 1) * every

    def _print(self, total, force=False):
        if not self.progress:
            return
        now = time.perf_counter()
        if not force and now - self.last_print < 1.0:
            return
        self.last_print = now
        s = self.sysm
        el = now - self.wall0
        frac = min(1.0, s.step / max(total, 1))
        eta = el / frac * (1 - frac) if frac > 0 else float("nan")
        self.stream.write(f"\r t = {s.time:.3e} s  step {s.step}/{total}  particles {int(s.alive.sum())} "
                          f"(injected {self.injected()})  contacts {s.contacts()}  ETA {eta:6.1f} s   ")
        self.stream.flush()

    # ------------------------------------------------------------------ outputs
    def _frame(self):
        from .analysis import analyse
        s, sc = self.sysm, self.scene
        stats, lab = analyse(s, self.injected())
        a = np.nonzero(s.alive)[0]
        k = len(self.frames)
        if sc.out_vtk:
            lines = None
            if sc.out_contacts and len(s.pairs):
                from .contact import layout as L
                bonded = s.pairs[s.ph[:, L.H_BOND] > 0]
                remap = -np.ones(s.N, np.int64)
                remap[a] = np.arange(len(a))
                lines = remap[bonded]
            name = f"frame_{k:05d}.vtu"
            write_vtu(os.path.join(self.out, name), s.x[a], dict(
                radius=s.r[a], velocity=s.v[a], spin=s.w[a], agglomerate_id=lab["agglomerate"][a],
                coordination=lab["coordination"][a], deposited=lab["deposited"][a].astype(np.int64)), lines)
            self.frames.append((s.time, name))
            write_pvd(os.path.join(self.out, "frames.pvd"), self.frames)
        else:
            self.frames.append((s.time, None))
        self.series.append(dict(time=s.time, step=s.step, id=a, x=s.x[a].copy(), v=s.v[a].copy(), w=s.w[a].copy(),
                                r=s.r[a].copy(), rho=1.0 / (s.invm[a] * 4.0 / 3.0 * np.pi * s.r[a] ** 3),
                                mat=s.mat[a].copy(), agglomerate=lab["agglomerate"][a].copy(),
                                deposited=lab["deposited"][a].copy(), contacts=stats["contacts"],
                                kinetic=s.kinetic()))
        if sc.out_hdf5:
            write_h5(os.path.join(self.out, "timeseries.h5"), {
                f"frame_{i:05d}": dict(fr, _attrs=dict(time=fr["time"], step=fr["step"])) for i, fr in
                enumerate(self.series)})

    def _finish(self, reason):
        from .analysis import analyse
        s = self.sysm
        self._print(1, force=True)
        if self.progress:
            self.stream.write("\n")
        stats, lab = analyse(s, self.injected())
        E = s.energy()
        summary = dict(scene=self.scene.name, stopped_by=reason, time_s=s.time, steps=s.step, dt=s.dt,
                       wall_time_s=time.perf_counter() - self.wall0, neighbour_rebuilds=s.rebuilds,
                       escaped=self.escaped, **stats, energy=E, selection=self.report)
        write_json(os.path.join(self.out, "summary.json"), summary)
        if self.scene.out_png:
            plots(os.path.join(self.out, "deposit.png"), s, stats, lab)
        return summary

    # ------------------------------------------------------------------ checkpoints
    def _save(self, path):
        s = self.sysm
        s.fold_pair_tallies()
        state = {k: getattr(s, k) for k in STATE_ARRAYS}
        meta = dict(step=s.step, time=s.time, count=s.count, rebuilds=s.rebuilds, ke0=s.ke0, skin=s.skin,
                    escaped=self.escaped, n_src=json.dumps(self.n_src),
                    frames=json.dumps(self.frames), scene=self.scene.name)
        series = {f"series_{i:05d}": dict(fr, _attrs=dict(time=fr["time"], step=fr["step"])) for i, fr in
                  enumerate(self.series)}
        write_h5(path, dict(state=dict(state, _attrs=meta), **series))

    def _load(self, path):
        if not os.path.exists(path):
            from .errors import InputError
            raise InputError(f"--resume: no checkpoint at {path}")
        d = read_h5(path)
        s = self.sysm
        st = d["state"]
        meta = st.pop("_attrs")
        for k in STATE_ARRAYS:
            setattr(s, k, np.array(st[k]))
        s.mat = s.mat.astype(np.int64)
        s.alive = s.alive.astype(np.bool_)
        s.pairs = s.pairs.astype(np.int64)
        from .contact import layout as L
        from .partition import PB, particle_pairs
        s.pf, s.pti, s.ptj = (np.zeros((len(s.pairs), 3)) for _ in range(3))
        s.ppart = np.zeros(((len(s.pairs) + PB - 1) // PB, s.ppart.shape[1]))
        s.pbond = s.ph[:, L.H_BOND] > 0
        s.csr = particle_pairs(s.pairs, s.N)
        s.step, s.time, s.count, s.rebuilds = int(meta["step"]), float(meta["time"]), int(meta["count"]), \
            int(meta["rebuilds"])
        s.ke0, s.skin = float(meta["ke0"]), float(meta["skin"])
        self.escaped = int(meta["escaped"])
        self.n_src = json.loads(meta["n_src"])
        self.frames = [tuple(f) for f in json.loads(meta["frames"])]
        self.series = []
        for key in sorted(k for k in d if k.startswith("series_")):
            fr = d[key]
            at = fr.pop("_attrs")
            self.series.append(dict(fr, time=float(at["time"]), step=int(at["step"])))
