"""Physics unchanged bit for bit across a code change: dump the final state of COAG2K (S steps, default 2000),
of the contact-rich DENSE20K (K steps, default 4000; its particles listed by id, so the dump does not
depend on the renumbering) and of the embedded demo scene (shortened to D steps, default 40000, with its
sources, flow and fibre) to an npz, once with each version of the code, then compare the dumps with
np.array_equal. The dump uses the benchmarks/coag.py of the checkout that ``agglo`` is imported from.

    python benchmarks/bitwise.py dump OUT.npz [S D K]
    python benchmarks/bitwise.py cmp A.npz B.npz        # exit 1 on any difference

History arrays are also compared after the one column permutation between the hand-indexed layout and the
one assembled from the laws' declarations (checkpoint version 2 -> 3), so a dump of either can be compared.
"""
import os
import sys
import tempfile
import tomllib

import numpy as np


def dump(out, S=2000, D=40000, K=4000):
    import numba
    numba.set_num_threads(1)
    import importlib.resources
    import agglo
    from agglo.scene import Scene
    from agglo.run import Runner
    HERE = os.path.join(os.path.dirname(os.path.abspath(agglo.__file__)), "..", "benchmarks")
    sys.path.insert(0, HERE)
    from coag import built_after
    res = {}
    s = built_after("coag2k", S)
    E = s.energy()
    res.update(coag_x=s.x, coag_v=s.v, coag_w=s.w, coag_totals=s.totals, coag_work=s.work,
               coag_ph=s.ph, coag_pairs=s.pairs,
               coag_energy=np.array([E["kinetic"], E["elastic"], E["closure_error_J"]] + list(E["dissipated"].values())))
    s = built_after("dense20k", K)
    o = s.live_by_id()
    res.update(dense_x=s.x[o], dense_v=s.v[o], dense_w=s.w[o], dense_F=s.F[o], dense_T=s.T[o],
               dense_totals=s.totals, dense_work=s.work, dense_contacts=np.array(s.contacts()))
    path = importlib.resources.files("agglo") / "scenes" / "fibre_deposition.toml"
    data = tomllib.loads(path.read_text())
    data["stop"] = dict(steps=D)
    data["output"] = dict(every=D // 4, checkpoint_every=D // 2, vtk=False, png=False)
    with tempfile.TemporaryDirectory() as tmp:
        r = Runner(Scene(data, str(path)), os.path.join(tmp, "o"), progress=False)
        r.run()
    s = r.sysm
    E = s.energy()
    res.update(demo_x=s.x, demo_v=s.v, demo_w=s.w, demo_totals=s.totals, demo_work=s.work, demo_wh=s.wh,
               demo_alive=s.alive,
               demo_energy=np.array([E["kinetic"], E["elastic"], E["closure_error_J"]] + list(E["dissipated"].values())))
    np.savez(out, **res)
    print(out, "coag contacts", int((s.ph[:, 0] > 0).sum()) if len(s.ph) else 0, "demo live", int(s.alive.sum()),
          "demo steps", s.step, "demo KE", E["kinetic"], "closure", E["closure_error"])


def cmp(a, b):
    A, B = np.load(a), np.load(b)
    ok = True
    for k in sorted(set(A) | set(B)):
        same = k in A and k in B and A[k].shape == B[k].shape and np.array_equal(A[k], B[k])
        note = ""
        if not same and k.endswith(("_ph", "_wh")) and A[k].shape == B[k].shape:
            # history columns: old layout BOND A XT(3) XR(3) PHI UOFF; new BOND A UOFF XT(3) XR(3) PHI
            same = np.array_equal(A[k], B[k][..., [0, 1, 3, 4, 5, 6, 7, 8, 9, 2]])
            note = " (after the history-column permutation of the new layout)"
        ok &= same
        print(f"{k:14s} {'equal' if same else 'DIFFERENT'} {A[k].shape if k in A else '-'}{note}")
    print("ALL EQUAL" if ok else "MISMATCH")
    return ok


if __name__ == "__main__":
    if sys.argv[1] == "dump":
        dump(sys.argv[2], *map(int, sys.argv[3:]))
    else:
        sys.exit(0 if cmp(sys.argv[2], sys.argv[3]) else 1)
