"""Particles renumbered in cell order at neighbour-list rebuilds, with the id map kept.

Why: the pair pass reads both particles of every listed pair and the particle pass gathers each
particle's pair forces; when neighbours in space are neighbours in memory those reads hit the cache.
Scenes are made (and sources inject) in random spatial order, and particles diffuse, so the engine sorts
the slots ``[0, count)`` by the linked cell of each particle (the cells of the neighbour list, numbered z
fastest; dead slots go last, in their old order) just before every list build while ``System.renumber``
is set (``System(..., renumber=True)``): every scene's system (agglo.scene.Scene.build), whose outputs list
particles by id; a System made in a script keeps it off unless asked, so that its slots stay the indices
``add`` returned. DENSE20K over 20000 steps: 0.964x the time of a run in the scene file's order on 1 thread,
0.836x on 2 (``python benchmarks/pair_order.py --switch renumber [--threads 2]``).

What is kept: ``System.ids[k]`` is the id of the particle in slot k: the index it was added with
(``System.add`` returns ids, which equal slots until the first renumbering). Every per-particle array
(:func:`particle_arrays`, the one place that lists them) is permuted; the listed pairs are renamed, and a
pair whose two particles change order (the list holds i < j) is turned round: its normal ``pn`` and every
vector quantity that belongs to "particle i" changes sign (the sliding spring H_XT, the tangential force
and rolling moment slots of ``pg``), its torque arms swap, and what is the same from either side stays
(the rolling spring H_XR, since v_L = R n x (w_i - w_j) is even in the swap; the twist angle H_PHI and
twisting moment, which carry n with them; scalars); its force rows give the force on the new i and swap
its torques. Each pair stays in its row (the next list build carries the history by key). Outputs are
written in id order (``System.live_by_id``), checkpoints hold ``ids``, so a resumed run renumbers exactly as
the uninterrupted one.

The physics does not depend on the numbering; the round-off does (the per-particle gathers add the same
pair forces in another order), so a renumbered run equals the plain one to the reordering of sums,
not bit for bit (tests/test_reorder.py states the tolerance). A run is still deterministic, and the same
for any thread count.
"""
import numpy as np

from .contact import layout as L
from .partition import particle_pairs

# per-particle arrays of agglo.engine.System (first axis = slot); the one list the permutation reads
PARTICLE_FIELDS = ("x", "v", "w", "F", "T", "fb", "r", "invm", "invI", "mat", "alive", "wh", "wpp", "wg", "wn",
                   "wrel", "wslip", "xref", "ids")
# slots that change sign when a pair's i and j change roles
H_FLIP = tuple(range(L.H_XT, L.H_XT + 3))
G_FLIP = tuple(range(L.G_FTS, L.G_FTS + 3)) + tuple(range(L.G_FTD, L.G_FTD + 3)) + \
    tuple(range(L.G_FTF, L.G_FTF + 3)) + tuple(range(L.G_MRS, L.G_MRS + 3)) + tuple(range(L.G_MRD, L.G_MRD + 3))


def particle_arrays(s):
    """The per-particle arrays of system ``s`` by name (the permutation is applied to exactly these)."""
    return {k: getattr(s, k) for k in PARTICLE_FIELDS}


def cell_order(x, alive, lo, Lb, ncell):
    """Slots in cell order: a stable sort of the live particles by linked-cell index (z fastest, the
    numbering of agglo.partition.build_cells); dead slots after them, in their old order."""
    c = np.floor((x - lo) / Lb * ncell).astype(np.int64)
    c = np.minimum(np.maximum(c, 0), np.asarray(ncell) - 1)
    key = (c[:, 0] * ncell[1] + c[:, 1]) * ncell[2] + c[:, 2]
    key[~alive] = np.iinfo(np.int64).max
    return np.argsort(key, kind="stable")


def renumber(s, ncell):
    """Put slots [0, s.count) of system ``s`` in cell order (``ncell`` cells per axis), in place, before a
    list build: permutes every per-particle array, renames and re-sorts the listed pairs with their
    history. Returns the permutation (new slot -> old slot) of the first count slots."""
    n = s.count
    perm = cell_order(s.x[:n], s.alive[:n], s.lo, s.Lb, ncell)
    if not np.array_equal(perm, np.arange(n)):
        permute(s, perm)
    return perm


def permute(s, perm):
    """Move the particle of slot perm[k] to slot k (k < len(perm) = s.count), in place, with its pairs: each
    listed pair is renamed and, if its ends change order, turned round, in its own row (the list need not be
    sorted: the next build carries the history by key, agglo.partition.match_pairs); its per-particle
    index (CSR) is rebuilt."""
    n = len(perm)
    for a in particle_arrays(s).values():
        a[:n] = a[:n][perm]
    new_slot = np.arange(s.N)
    new_slot[perm] = np.arange(n)
    if len(s.pairs):
        s.fold_pair_tallies()
        C = s.pair_list
        pairs = new_slot[C.ij]
        turn = pairs[:, 0] > pairs[:, 1]
        pairs[turn] = pairs[turn][:, ::-1]
        C.ij[:] = pairs
        t = np.nonzero(turn)[0]
        C.n[t] *= -1.0
        C.h[np.ix_(t, H_FLIP)] *= -1.0
        C.g[np.ix_(t, G_FLIP)] *= -1.0
        C.g[np.ix_(t, [L.G_ARM, L.G_ARM + 1])] = C.g[np.ix_(t, [L.G_ARM + 1, L.G_ARM])]
        C.f[t] *= -1.0                              # the force on (the new) i; the torques change places
        C.ti[t], C.tj[t] = C.tj[t], C.ti[t]
        start, idx, sgn, own = particle_pairs(C.ij, s.N)
        s.pair_list = C._replace(start=start, idx=idx, sgn=sgn, own=own)
