"""Neighbour search against brute force on random polydisperse sets, periodic images included; history
carried across a rebuild."""
import numpy as np
import pytest

from agglo.partition import (PARTNERS, brute_force_pairs, carry_rows, cell_counts, match_pairs, pair_list,
                             particle_pairs)


@pytest.mark.parametrize("periodic", [(True, True, True), (False, False, False), (True, False, True)])
@pytest.mark.parametrize("seed", [0, 1])
def test_pairs_match_brute_force(periodic, seed):
    rng = np.random.default_rng(seed)
    N = 700
    L = np.array([60e-6, 45e-6, 50e-6])
    lo = np.array([-3e-6, 0.0, 1e-6])
    x = lo + rng.uniform(0, 1, (N, 3)) * L
    r = np.exp(rng.normal(np.log(1e-6), 0.5, N))
    alive = rng.uniform(size=N) > 0.05
    reach = 0.4e-6
    per = np.array(periodic)
    nc = cell_counts(L, per, 2 * r.max() + reach)
    got = pair_list(x, r, alive, lo, L, per, reach, nc)
    exp = brute_force_pairs(x, r, alive, L, per, reach)
    assert len(exp) > 50
    assert got.tolist() == sorted(map(list, exp.tolist()))
    # deterministic: the same list again
    assert np.array_equal(pair_list(x, r, alive, lo, L, per, reach, nc), got)


def test_few_cells_on_a_periodic_axis():
    rng = np.random.default_rng(3)
    N, L, lo = 80, np.array([8e-6, 40e-6, 40e-6]), np.zeros(3)
    x = rng.uniform(0, 1, (N, 3)) * L
    r = np.full(N, 1e-6)
    per = np.array([True, True, True])
    nc = cell_counts(L, per, 3e-6)
    assert nc[0] == 2
    got = pair_list(x, r, np.ones(N, bool), lo, L, per, 0.5e-6, nc)
    exp = brute_force_pairs(x, r, np.ones(N, bool), L, per, 0.5e-6)
    assert got.tolist() == sorted(map(list, exp.tolist()))


def test_history_survives_rebuild():
    old = np.array([[0, 3], [1, 2], [2, 5], [4, 7]])
    hist = np.arange(8.0).reshape(4, 2)
    new = np.array([[0, 3], [1, 4], [2, 5], [3, 6], [4, 7]])
    src = match_pairs(old, np.arange(4), new, 8)
    assert src.tolist() == [0, -1, 2, -1, 3]
    out = np.full((5, 2), np.nan)
    carry_rows(src, hist, out)
    assert out.tolist() == [[0, 1], [0, 0], [4, 5], [0, 0], [6, 7]]
    # an old list in any order (old_order gives its key order); rows of the new list in any order
    shuffle = np.array([2, 0, 3, 1])
    src = match_pairs(old[shuffle], np.argsort(shuffle), new, 8)
    assert src.tolist() == [1, -1, 0, -1, 2]
    perm = np.array([1, 3, 4, 2, 0])
    out = np.full((5, 2), np.nan)
    carry_rows(src[perm], hist[shuffle], out)
    assert out.tolist() == [[0, 0], [0, 0], [6, 7], [4, 5], [0, 1]]
    start, idx, sgn, own = particle_pairs(new, 8)
    assert list(idx[start[4]:start[5]]) == [1, 4] and list(sgn[start[4]:start[5]]) == [-1, 1]
    assert all((own[start[i]:start[i + 1]] == i).all() for i in range(8))


def test_particles_with_more_partners_than_the_first_scan_keeps():
    """A cluster in which particles have up to 3 PARTNERS partners j > i: those are scanned a second time,
    and the list is still the brute-force one, in (i, j) order."""
    rng = np.random.default_rng(5)
    n = 3 * PARTNERS + 6
    x = np.concatenate([rng.uniform(0, 4e-6, (n, 3)), rng.uniform(0, 40e-6, (200, 3))])
    r = np.full(len(x), 0.2e-6)
    L, lo, per = np.full(3, 40e-6), np.zeros(3), np.array([True, False, True])
    reach = 6e-6
    alive = np.ones(len(x), bool)
    nc = cell_counts(L, per, 2 * r.max() + reach)
    got = pair_list(x, r, alive, lo, L, per, reach, nc)
    exp = brute_force_pairs(x, r, alive, L, per, reach)
    counts = np.bincount(exp[:, 0], minlength=len(x))
    assert counts.max() > PARTNERS and (counts > PARTNERS).sum() > 5
    assert got.tolist() == sorted(map(list, exp.tolist()))
