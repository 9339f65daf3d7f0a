"""Neighbour search: linked cells with a Verlet skin, polydisperse radii, periodic boundaries per axis.

A pair (i < j) is listed when its gap is below ``reach + skin``, where ``reach`` covers the JKR break
distance (the bond lives while delta > delta_break < 0, i.e. up to a gap of -delta_break), so a bonded
pair is always in the list and survives every rebuild. The list is rebuilt when some particle has moved
more than skin/2 since the last build. Cells are at least ``2 r_max + reach + skin`` wide; a periodic axis
needs at least 3 cells (else every pair along it is checked through the minimum image).

The build is deterministic and race-free in parallel: one scan (prange over particles) counts each
particle's partners and keeps the first :data:`PARTNERS` of them in the particle's own row of a scratch
array; after the prefix sum each particle fills its own slice of the list (from the scratch row, or by a
second scan when it had more partners), so the order never depends on thread timing. History (springs,
bonded flag) is carried to the new list by matching the pair keys ``i * N + j`` (:func:`match_pairs`,
:func:`carry_rows`).
"""
import math

import numpy as np

from .jit import hot, njit, prange


PB = 256     # pairs per block of the many-body pair loops (fixed blocks: sums independent of thread count)
PARTNERS = 8  # partners j > i a particle's first scan keeps (DENSE20K: 1.1 on average); more: scanned again


@hot
def min_image(d, L, periodic):
    """Minimum image of a separation d along an axis of length L, for |d| <= L (both points in the box, or a
    displacement shorter than the box): a compare and an add, no division or floor. Scalars only: a helper
    taking arrays pays reference counting on every call in a hot loop."""
    if periodic:
        if d > 0.5 * L:
            d -= L
        elif d < -0.5 * L:
            d += L
    return d


@njit(cache=True)
def build_cells(x, alive, lo, L, ncell):
    """Counting sort of live particles into cells: (cell_start (C+1), cell_particles)."""
    N = x.shape[0]
    C = ncell[0] * ncell[1] * ncell[2]
    cid = np.full(N, -1, np.int64)
    count = np.zeros(C + 1, np.int64)
    for i in range(N):
        if not alive[i]:
            continue
        c = 0
        for k in range(3):
            q = int(math.floor((x[i, k] - lo[k]) / L[k] * ncell[k]))
            q = min(max(q, 0), ncell[k] - 1)
            c = c * ncell[k] + q
        cid[i] = c
        count[c + 1] += 1
    for c in range(C):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    parts = np.empty(count[C], np.int64)
    for i in range(N):
        if cid[i] >= 0:
            parts[fill[cid[i]]] = i
            fill[cid[i]] += 1
    return count, parts, cid


@hot
def _neighbour_cell(own, t, n, periodic):
    """Cell index along one axis for candidate t (0, 1, 2 = own - 1, own, own + 1), wrapped when periodic,
    -1 past a wall; an axis with fewer than 3 cells is scanned whole, each cell once (t < n)."""
    if n < 3:
        return t if t < n else -1
    q = own + t - 1
    if q < 0:
        return q + n if periodic else -1
    if q >= n:
        return q - n if periodic else -1
    return q


@njit(cache=True, inline="always")
def _scan_range(i, t0, t1, xi0, xi1, xi2, ri, x, r, parts, L, periodic, reach, out, n0, n, cap):
    """Partners j > i among parts[t0:t1]; the first ``cap`` of the particle's partners go to out[n0:];
    returns the running count n. Inlined (arrays in a call cost)."""
    for t in range(t0, t1):
        j = parts[t]
        if j <= i:
            continue
        d0 = min_image(x[j, 0] - xi0, L[0], periodic[0])
        d1 = min_image(x[j, 1] - xi1, L[1], periodic[1])
        d2 = min_image(x[j, 2] - xi2, L[2], periodic[2])
        lim = ri + r[j] + reach
        if d0 * d0 + d1 * d1 + d2 * d2 < lim * lim:
            if n < cap:
                out[n0 + n] = j
            n += 1
    return n


@njit(cache=True)
def _scan(i, x, r, cid, start, parts, L, ncell, periodic, reach, out, n0, cap):
    """Partners j > i of particle i within r_i + r_j + reach: their count, the first ``cap`` written at
    out[n0:].
    The 3 x 3 neighbour columns are scanned as contiguous runs of cells along z (cells are numbered z
    fastest): one particle range per column instead of one per cell. No allocation (the scans run in
    parallel)."""
    c = cid[i]
    nz = ncell[2]
    cz = c % nz
    cy = (c // nz) % ncell[1]
    cx = c // (ncell[1] * nz)
    n = 0
    xi0, xi1, xi2, ri = x[i, 0], x[i, 1], x[i, 2], r[i]
    for a in range(3):
        qa = _neighbour_cell(cx, a, ncell[0], periodic[0])
        if qa < 0:
            continue
        for b in range(3):
            qb = _neighbour_cell(cy, b, ncell[1], periodic[1])
            if qb < 0:
                continue
            base = (qa * ncell[1] + qb) * nz
            if nz < 3:
                lo_z, hi_z = 0, nz - 1
            else:
                lo_z, hi_z = cz - 1, cz + 1
                if lo_z < 0:
                    lo_z = 0
                    if periodic[2]:         # the wrapped cell at the far end
                        n = _scan_range(i, start[base + nz - 1], start[base + nz], xi0, xi1, xi2, ri, x, r, parts,
                                        L, periodic, reach, out, n0, n, cap)
                if hi_z >= nz:
                    hi_z = nz - 1
                    if periodic[2]:
                        n = _scan_range(i, start[base], start[base + 1], xi0, xi1, xi2, ri, x, r, parts, L,
                                        periodic, reach, out, n0, n, cap)
            n = _scan_range(i, start[base + lo_z], start[base + hi_z + 1], xi0, xi1, xi2, ri, x, r, parts, L,
                            periodic, reach, out, n0, n, cap)
    return n


@njit(cache=True, parallel=True)
def pair_list(x, r, alive, lo, L, periodic, reach, ncell):
    """All live pairs (i < j) with centre distance < r_i + r_j + reach, sorted by (i, j)."""
    start, parts, cid = build_cells(x, alive, lo, L, ncell)
    N = x.shape[0]
    K = PARTNERS
    cnt = np.zeros(N + 1, np.int64)
    first = np.empty(N * K, np.int32)           # each particle's first K partners, in its own row
    for i in prange(N):
        if alive[i]:
            cnt[i + 1] = _scan(i, x, r, cid, start, parts, L, ncell, periodic, reach, first, i * K, K)
    for i in range(N):
        cnt[i + 1] += cnt[i]
    js = np.empty(cnt[N], np.int64)
    out = np.empty((cnt[N], 2), np.int64)
    for i in prange(N):
        s, e = cnt[i], cnt[i + 1]
        if e - s > K:                           # more than the row held: the same scan again, in full
            _scan(i, x, r, cid, start, parts, L, ncell, periodic, reach, js, s, e - s)
        else:
            for u in range(e - s):
                js[s + u] = first[i * K + u]
        # the partners come cell by cell: sort the slice by j for a canonical order (insertion sort: a
        # particle has a handful of partners)
        for u in range(s + 1, e):
            j = js[u]
            t = u - 1
            while t >= s and js[t] > j:
                js[t + 1] = js[t]
                t -= 1
            js[t + 1] = j
        for u in range(s, e):
            out[u, 0] = i
            out[u, 1] = js[u]
    return out


@njit(cache=True)
def first_overlap(x, r, lo, L, periodic, ncell):
    """An overlapping pair (centre distance < r_i + r_j) (i, j), i the first particle that overlaps a later
    one and j the first such partner its cell scan meets, or (-1, -1): the scan of :func:`pair_list` stopping
    at the first hit, so that many coincident particles cost one scan, not a list of all their pairs."""
    alive = np.ones(x.shape[0], np.bool_)
    start, parts, cid = build_cells(x, alive, lo, L, ncell)
    out = np.empty(1, np.int64)
    for i in range(x.shape[0]):
        if _scan(i, x, r, cid, start, parts, L, ncell, periodic, 0.0, out, 0, 1) > 0:
            return i, out[0]
    return -1, -1


def cell_counts(L, periodic, cell_min, n_particles=None):
    """Cells per axis: as many as fit with width >= cell_min (at least 1), but no more than about
    4 per particle in total (a sparse system in a large domain does not need more; cells just widen), and
    never more than 2^24 in all (a huge domain or a tiny radius once overflowed the int64 product into a
    negative or wrong-sized cell array)."""
    L = np.asarray(L, float)
    # per axis at most 2^20 before the product is taken (a huge domain or a tiny cell would overflow int64)
    n = np.maximum(1, np.floor(np.minimum(L / cell_min, 2.0 ** 20))).astype(np.int64)
    cap = max(64, 4 * int(n_particles)) if n_particles is not None else 2 ** 24
    while float(np.prod(n.astype(float))) > cap:
        n = np.maximum(1, (n * 0.8).astype(np.int64))
    return n


@njit(cache=True, parallel=True)
def match_pairs(old_pairs, old_order, new_pairs, N):
    """For each pair of ``new_pairs`` (sorted by key i N + j) its row in the old list, or -1 for a pair that
    was not listed. ``old_order[a]`` is the row of the a-th smallest old key. The new pairs go in runs of PB
    (prange over runs: every entry is written by one iteration only); a run finds its first key by
    bisection in the old keys and merges from there."""
    na, nb = old_pairs.shape[0], new_pairs.shape[0]
    okey = np.empty(na, np.int64)
    for a in prange(na):
        o = old_order[a]
        okey[a] = old_pairs[o, 0] * N + old_pairs[o, 1]
    src = np.empty(nb, np.int64)
    for run in prange((nb + PB - 1) // PB):
        b0, b1 = run * PB, min(nb, (run + 1) * PB)
        kb = new_pairs[b0, 0] * N + new_pairs[b0, 1]
        lo, hi = 0, na
        while lo < hi:                  # the first old key >= the run's first key
            mid = (lo + hi) // 2
            if okey[mid] < kb:
                lo = mid + 1
            else:
                hi = mid
        for b in range(b0, b1):
            kb = new_pairs[b, 0] * N + new_pairs[b, 1]
            while lo < na and okey[lo] < kb:
                lo += 1
            src[b] = old_order[lo] if lo < na and okey[lo] == kb else -1
    return src


@njit(cache=True, parallel=True)
def carry_rows(src, old, new):
    """``new[q] = old[src[q]]``, zero where src[q] < 0 (a pair new to the list): one pair array (history,
    parameters, law output, normal) carried to the new list's rows. Lost bonded pairs (cannot happen
    while the reach covers the break distance) are reported by the caller."""
    for q in prange(src.shape[0]):
        s = src[q]
        if s >= 0:
            for k in range(old.shape[1]):
                new[q, k] = old[s, k]
        else:
            for k in range(old.shape[1]):
                new[q, k] = 0.0


@njit(cache=True)
def particle_pairs(pairs, N):
    """CSR of the pairs touching each particle: (start (N+1), pair index, sign +1 for i / -1 for j, the
    particle of each entry). Each particle's entries are in pair order; ``own`` lets a gather walk a block's
    entries in one flat loop (no inner loop of a few turns per particle: templates/many.py particle_pass)."""
    cnt = np.zeros(N + 1, np.int64)
    for p in range(pairs.shape[0]):
        cnt[pairs[p, 0] + 1] += 1
        cnt[pairs[p, 1] + 1] += 1
    for i in range(N):
        cnt[i + 1] += cnt[i]
    fill = cnt[:-1].copy()
    idx = np.empty(cnt[N], np.int64)
    sgn = np.empty(cnt[N], np.int8)
    own = np.empty(cnt[N], np.int32)
    for p in range(pairs.shape[0]):
        for s in range(2):
            k = pairs[p, s]
            idx[fill[k]] = p
            sgn[fill[k]] = 1 if s == 0 else -1
            own[fill[k]] = k
            fill[k] += 1
    return cnt, idx, sgn, own


def brute_force_pairs(x, r, alive, L, periodic, reach):
    """Reference O(N^2) search (numpy) for the tests."""
    out = []
    N = len(x)
    for i in range(N):
        if not alive[i]:
            continue
        d = x[i + 1:] - x[i]
        for k in range(3):
            if periodic[k]:
                d[:, k] -= L[k] * np.floor(d[:, k] / L[k] + 0.5)
        dist = np.sqrt((d ** 2).sum(1))
        for jj in np.nonzero((dist < r[i] + r[i + 1:] + reach) & alive[i + 1:])[0]:
            out.append((i, i + 1 + jj))
    return np.array(out, dtype=np.int64).reshape(-1, 2)
