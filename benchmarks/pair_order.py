"""The order of the data at a build, A/B in one invocation: ``--switch bonded-first`` (default), the
listed pairs with the contacts first in each block (``System.bonded_first = True``,
agglo.engine.contact_order) against plain key order (False); ``--switch renumber``, the particles
renumbered in cell order at every build (``System.renumber``, agglo/reorder.py) against the order of the
scene file (for ``--scene deposit`` the scene's first build renumbers both).

    python benchmarks/pair_order.py [--switch bonded-first|renumber] [--scene dense20k|deposit] [--steps 20000]
        [--chunk 200] [--threads 1]

Two systems are built from the same state, one per setting, and advanced in alternating chunks of
``--chunk`` steps until each has done ``--steps`` (so both see the same machine load and the same
trajectory: the contacts at the end are printed and must agree). Prints each setting's total and the
median per-chunk time in us/particle-step, and the ratio (on / off) of both.
"""
import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def systems(scene, renumber=True):
    import numpy as np
    if scene == "deposit":
        import tempfile
        from deposit import SCENE, STATE
        from agglo.scene import Scene
        f = os.path.join(tempfile.mkdtemp(prefix="agglo_order_"), "deposit.toml")
        with open(f, "w") as fh:
            fh.write(SCENE.format(fibre_gamma=0.015, state=STATE, steps=10 ** 9))
        sc = Scene.load(f)
        return [sc.build()[0] for _ in range(2)]
    from coag import build
    from gen_scene import scene_file
    d = dict(np.load(scene_file(scene)))
    return [build(d, renumber=r) for r in (renumber, False)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--switch", choices=("bonded-first", "renumber"), default="bonded-first")
    ap.add_argument("--scene", default="dense20k")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--chunk", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    import agglo.engine
    from agglo.jit import load_numba
    agglo.engine.SERIAL_BELOW = 0
    load_numba().set_num_threads(a.threads)
    warm = systems(a.scene)[0]
    warm.run(5)                                   # compile or load the kernels
    pair = systems(a.scene, renumber=a.switch == "renumber")
    attr = a.switch.replace("-", "_")
    for s, on in zip(pair, (True, False)):
        setattr(s, attr, on)
        if attr == "bonded_first":
            s.renumber = False                    # (as this comparison was first made)
        s.rebuild()                               # the first build in the setting under test
        s.run(1)
    per = {True: [], False: []}
    done = 0
    while done < a.steps:
        n = min(a.chunk, a.steps - done)
        for s in pair:
            t = time.perf_counter()
            s.run(n)
            per[getattr(s, attr)].append((time.perf_counter() - t) / n / int(s.alive.sum()) * 1e6)
        done += n
    print(f"{a.scene}: {int(pair[0].alive.sum())} particles, {a.steps} steps in chunks of {a.chunk}, "
          f"{a.threads} thread(s); contacts at the end {pair[0].contacts()} / {pair[1].contacts()}")
    tot = {k: sum(v) / len(v) for k, v in per.items()}
    med = {k: statistics.median(v) for k, v in per.items()}
    names = dict(bonded_first=("contacts first", "key order"), renumber=("renumbered", "file order"))[attr]
    for k, name in zip((True, False), names):
        print(f"  {name:15s} mean {tot[k]:.4f}  median chunk {med[k]:.4f} us/particle-step")
    print(f"  ratio ({names[0]} / {names[1]}): mean {tot[True] / tot[False]:.3f}, "
          f"median chunk {med[True] / med[False]:.3f}")


if __name__ == "__main__":
    main()
