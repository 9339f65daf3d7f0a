"""Renumbering in cell order (agglo/reorder.py) and the per-stretch thread choice (agglo/threads.py).

The physics must not depend on the numbering: a renumbered state, compared particle by particle through
its id map, is the same state (bit for bit right after the permutation; after further steps equal to the
reordering of the per-particle force sums), and its bonds keep their springs the right way round. The
thread choice must not change the result at all (stretch boundaries do not depend on timing)."""
import copy

import numpy as np
import pytest

import agglo
from agglo.contact import layout as L
from agglo.engine import System
from agglo.reorder import PARTICLE_FIELDS, permute
from agglo.threads import CHUNK, ThreadChooser

REF = agglo.Material()


def bonded_box(seed=7, n=8):
    """n^3 REF spheres on a jittered periodic lattice 20 nm apart, random velocities (sd 0.2 m/s) and spins:
    after a few hundred steps many bonds, with sliding, rolling and twisting springs loaded."""
    r, gap = 2.5e-6, 20e-9
    h = 2 * r + gap
    g = (np.arange(n) + 0.5) * h
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    rng = np.random.default_rng(seed)
    x = x + rng.uniform(-4e-9, 4e-9, x.shape)
    v = rng.normal(0, 0.2, x.shape)
    w = rng.normal(0, 2e4, x.shape)
    s = System(len(x), [REF], [0, 0, 0], [n * h] * 3, [True] * 3, dt=1e-9, break_at="pulloff_force")
    s.add(x, v, np.full(len(x), r), REF.rho, w=w)
    return s


def clone(s):
    """A copy of system s with its own arrays (the compiled kernel shared)."""
    c = copy.copy(s)
    for k, v in vars(s).items():
        if isinstance(v, np.ndarray):
            setattr(c, k, v.copy())
        elif hasattr(v, "_fields"):        # a named container of arrays (agglo.state)
            setattr(c, k, v._replace(**{f: a.copy() for f, a in v._asdict().items() if isinstance(a, np.ndarray)}))
    c.threads = ThreadChooser()
    return c


def by_id(s, k):
    """Array k in id order (rows of the first s.count slots)."""
    a = getattr(s, k)[:s.count]
    out = np.empty_like(a)
    out[s.ids[:s.count]] = a
    return out


def bond_set(s):
    b = s.ph[:, L.H_BOND] > 0
    ij = np.sort(s.ids[s.pairs[b]], axis=1)
    return set(map(tuple, ij.tolist()))


@pytest.fixture(scope="module")
def loaded():
    s = bonded_box()
    s.run(400)
    return s


def test_permutation_is_the_same_state(loaded):
    """A random permutation moves every particle row and turns the pairs whose order flips: read through
    the id map, every particle array is bit-identical, every bond is still there with its spring energies,
    and the turned bonds carry their sliding spring with the opposite sign and their rolling spring and
    twist angle unchanged."""
    a = loaded
    b = clone(a)
    assert a.contacts() > 50
    perm = np.random.default_rng(1).permutation(b.count)
    old_pairs, old_h, old_g, old_n = a.pairs.copy(), a.ph.copy(), a.pg.copy(), a.pn.copy()
    permute(b, perm)
    for k in PARTICLE_FIELDS:
        assert np.array_equal(by_id(b, k), by_id(a, k)), k
    assert bond_set(a) == bond_set(b)
    # pair by pair: find each old bonded pair in the new list
    key = {(int(i), int(j)): q for q, (i, j) in enumerate(b.ids[b.pairs])}
    turned = 0
    for q in np.nonzero(old_h[:, L.H_BOND] > 0)[0]:
        i, j = (int(t) for t in a.ids[old_pairs[q]])
        if (i, j) in key:
            qn, sign = key[(i, j)], 1.0
        else:
            qn, sign = key[(j, i)], -1.0
            turned += 1
        hn, gn = b.ph[qn], b.pg[qn]
        assert np.array_equal(hn[L.H_XT:L.H_XT + 3], sign * old_h[q, L.H_XT:L.H_XT + 3])
        assert np.array_equal(hn[L.H_XR:L.H_XR + 3], old_h[q, L.H_XR:L.H_XR + 3])
        assert hn[L.H_PHI] == old_h[q, L.H_PHI] and hn[L.H_A] == old_h[q, L.H_A]
        assert np.array_equal(b.pn[qn], sign * old_n[q])
        assert np.array_equal(gn[[L.G_UN, L.G_UT, L.G_UR, L.G_UQ]], old_g[q, [L.G_UN, L.G_UT, L.G_UR, L.G_UQ]])
        arms = old_g[q, [L.G_ARM, L.G_ARM + 1]]
        assert np.array_equal(gn[[L.G_ARM, L.G_ARM + 1]], arms if sign > 0 else arms[::-1])
    assert turned > 20
    assert np.abs(old_h[old_h[:, L.H_BOND] > 0, L.H_XT]).max() > 0     # the springs are loaded


def test_permuted_run_continues_the_same(loaded):
    """Both copies run 600 steps more (list rebuilds included): the same bonds, positions within 1e-12 of the
    box edge and velocities within 1e-9 of their spread (measured: round-off level, about 1e-14 and 1e-11),
    and the same energy tallies to 1e-9 relative. A spring carried with the wrong sign would move the bonded
    spheres apart by many orders of magnitude more."""
    a = clone(loaded)
    b = clone(loaded)
    permute(b, np.random.default_rng(2).permutation(b.count))
    b.rebuild()
    a.run(600)
    b.run(600)
    assert a.rebuilds > loaded.rebuilds
    assert bond_set(a) == bond_set(b)
    edge = float(a.Lb[0])
    dx = by_id(b, "x") - by_id(a, "x")
    dx -= edge * np.round(dx / edge)
    assert np.abs(dx).max() < 1e-12 * edge
    for k in ("v", "w"):
        ref = by_id(a, k)
        assert np.abs(by_id(b, k) - ref).max() < 1e-9 * ref.std(), k
    ea, eb = a.energy(), b.energy()
    for k in ("kinetic", "elastic", "stiffness_work"):
        assert eb[k] == pytest.approx(ea[k], rel=1e-9, abs=1e-9 * ea["initial"]), k
    for k in ea["dissipated"]:
        assert eb["dissipated"][k] == pytest.approx(ea["dissipated"][k], rel=1e-9, abs=1e-9 * ea["initial"]), k


def test_renumbering_run_equals_plain_run_by_id():
    """System.renumber puts the slots in cell order at every list build: the ids become a real
    permutation (the lattice is in a different order than the cells), and the run equals the plain one
    read through the ids, to the reordering of sums (tolerances as above)."""
    a, b = bonded_box(seed=11), bonded_box(seed=11)
    b.renumber = True
    b.rebuild()
    assert not np.array_equal(b.ids[:b.count], np.arange(b.count))
    a.run(800)
    b.run(800)
    assert sorted(b.ids[:b.count]) == list(range(b.count))
    assert bond_set(a) == bond_set(b) and a.contacts() > 50
    edge = float(a.Lb[0])
    dx = by_id(b, "x") - by_id(a, "x")
    dx -= edge * np.round(dx / edge)
    assert np.abs(dx).max() < 1e-12 * edge
    ref = by_id(a, "v")
    assert np.abs(by_id(b, "v") - ref).max() < 1e-9 * ref.std()
    assert b.energy()["closure_error"] == pytest.approx(a.energy()["closure_error"], rel=1e-6, abs=1e-9)


def test_contact_order_spreads_runs_of_contacts_evenly():
    """agglo.engine.contact_order: a permutation; the bonded pairs come in at most one run per block, each of
    their even share (within one), so each half of the list (each of two threads) holds half of them; each
    part (bonded, apart) keeps key order."""
    from agglo.engine import contact_order
    from agglo.partition import PB
    rng = np.random.default_rng(2)
    for n, frac in ((0, 0.2), (1, 1.0), (300, 0.0), (5000, 0.2), (5000, 0.9), (777, 0.5), (20000, 0.02)):
        bond = rng.random(n) < frac
        perm = contact_order(bond)
        assert sorted(perm.tolist()) == list(range(n))
        b = bond[perm]
        assert np.all(np.diff(perm[b]) > 0) and np.all(np.diff(perm[~b]) > 0)
        nb, share = max(1, (n + PB - 1) // PB), bond.sum() / max(1, (n + PB - 1) // PB)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], b.astype(int), [0]])))
        runs = edges[1::2] - edges[::2]
        assert len(runs) <= nb
        if 0 < bond.sum() and (~bond).sum() >= nb:
            assert np.all(np.abs(runs - share) <= 1)
        assert abs(int(b[:n // 2].sum()) - bond.sum() / 2) <= share + 1


def test_run_with_contacts_first_equals_key_order_by_pair():
    """System.bonded_first (contacts first at each build, the default) against plain key order: the same
    bonds and, particle by particle, the same state to the reordering of the force sums."""
    a, b = bonded_box(seed=5), bonded_box(seed=5)
    a.bonded_first = False
    a.run(800)
    b.run(800)
    assert a.rebuilds > 1 and a.contacts() > 50
    assert bond_set(a) == bond_set(b)
    edge = float(a.Lb[0])
    dx = b.x - a.x
    dx -= edge * np.round(dx / edge)
    assert np.abs(dx).max() < 1e-12 * edge
    assert np.abs(b.v - a.v).max() < 1e-9 * a.v.std()
    assert b.energy()["closure_error"] == pytest.approx(a.energy()["closure_error"], rel=1e-6, abs=1e-9)
    key = lambda s: s.pairs[:, 0] * s.N + s.pairs[:, 1]
    assert np.all(np.diff(key(a)) > 0) and not np.all(np.diff(key(b)) > 0)      # the orders really differ


class Alternating(ThreadChooser):
    """Switches between all threads and one every stretch, whatever the timing."""

    def end(self, steps, seconds):
        super().end(steps, seconds)
        self.current = 1 if self.current != 1 else self.most


def test_thread_choice_changes_nothing():
    """Stretch boundaries sit at multiples of CHUNK steps whatever the timing: a run that changes its
    thread count every stretch is bit-identical to a run on one thread."""
    import numba
    n = numba.config.NUMBA_NUM_THREADS
    if n < 2:
        pytest.skip(f"SKIPPED LOUDLY: numba has {n} thread; this test needs >= 2")
    import agglo.engine
    before, below = numba.get_num_threads(), agglo.engine.SERIAL_BELOW
    agglo.engine.SERIAL_BELOW = 0
    try:
        numba.set_num_threads(1)
        a = bonded_box()
        a.run(3 * CHUNK + 37)
        numba.set_num_threads(n)
        b = bonded_box()
        b.threads = Alternating()
        b.run(3 * CHUNK + 37)
    finally:
        numba.set_num_threads(before)
        agglo.engine.SERIAL_BELOW = below
    assert a.contacts() > 0
    for k in ("x", "v", "w", "F", "T", "ph", "pg", "work", "totals"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_thread_chooser_policy():
    """Fed made-up stretch times: it tries one thread after the first stretch, keeps the faster count,
    switches at once when the current count becomes slower than the other's last time, and tries the
    other again after an interval that doubles while the choice holds, times how much costlier the try was."""
    import numba
    before = numba.get_num_threads()
    c = ThreadChooser()
    used = []

    def stretch(cost):
        c.begin(0, CHUNK, 2, 1000)
        t = c.thread_count()
        used.append(t)
        c.end(CHUNK, cost[t] * CHUNK * 1000)

    try:
        quiet = {1: 1.0, 2: 0.6}           # two threads pay
        for _ in range(6):
            stretch(quiet)
        assert used[:2] == [2, 1] and set(used[2:]) == {2}
        busy = {1: 1.0, 2: 8.0}            # a core became busy: two threads collapse
        stretch(busy)
        assert c.current == 1
        used.clear()
        for _ in range(200):
            stretch(busy)
        tries = [k for k, t in enumerate(used) if t == 2]
        # tried after 4 stretches, then 2 x 4 x 8 (8x as costly) later: a few per cent of the time
        assert np.diff(tries).tolist() == [64] and tries[0] < 5
        for _ in range(600):               # the core is free again: found at the next try
            stretch(quiet)
        assert c.current == 2
    finally:
        numba.set_num_threads(before)


def test_renumbered_run_resumes_bit_for_bit_and_writes_in_id_order(tmp_path):
    """The coagulation example, renumbered (a scene's system renumbers by default): a run stopped at its
    checkpoint of step 2000 and resumed to 3000 ends bit for bit where the uninterrupted run ends (the
    checkpoint holds the id map), the slots were really renumbered, and every frame of the time series
    lists its particles in id order."""
    from agglo.output import read_h5
    from agglo.run import STATE_ARRAYS, Runner
    from agglo.scene import Scene
    from test_checkpoint import coag_scene

    def run(scene, out, resume=False):
        r = Runner(Scene.load(scene), str(out), resume=resume, progress=False)
        assert r.sysm.renumber
        r.run()
        return r

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    full = run(coag_scene(str(tmp_path / "a"), 3000), tmp_path / "full")
    run(coag_scene(str(tmp_path / "b"), 2000), tmp_path / "cut")
    cut = run(coag_scene(str(tmp_path / "b"), 3000), tmp_path / "cut", resume=True)
    s, t = full.sysm, cut.sysm
    assert not np.array_equal(s.ids[:s.count], np.arange(s.count))
    assert s.step == t.step == 3000 and s.contacts() > 0
    for k in STATE_ARRAYS:
        assert np.array_equal(getattr(s, k), getattr(t, k)), k
    frames = read_h5(str(tmp_path / "full" / "timeseries.h5"))
    assert len(frames) >= 3
    for fr in frames.values():
        assert np.all(np.diff(fr["id"]) > 0)


def test_slot_of_and_live_by_id_invert_the_id_map():
    """System.slot_of(ids) finds each particle's slot after renumbering and live_by_id lists the live slots
    in id order: both checked against the particles' own radii (each particle added with a distinct one)."""
    a = bonded_box(seed=5, n=4)
    a.r[:a.count] = 2.5e-6 * (1 + 1e-3 * np.arange(a.count))      # a label per id (no contact yet matters)
    a.renumber = True
    a.rebuild()
    assert not np.array_equal(a.ids[:a.count], np.arange(a.count))
    lab = 2.5e-6 * (1 + 1e-3 * np.arange(a.count))
    assert np.array_equal(a.r[a.slot_of(np.arange(a.count))], lab)
    a.alive[a.slot_of([3])] = False
    assert np.array_equal(a.r[a.live_by_id()], np.delete(lab, 3))
