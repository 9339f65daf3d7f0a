"""Neighbour search: linked cells with a Verlet skin, polydisperse radii, periodic boundaries per axis.

A pair (i < j) is listed when its gap is below ``reach + skin``, where ``reach`` covers the JKR break
distance (the bond lives while delta > delta_break < 0, i.e. up to a gap of -delta_break), so a bonded
pair is always in the list and survives every rebuild. The list is rebuilt when some particle has moved
more than skin/2 since the last build. Cells are at least ``2 r_max + reach + skin`` wide; a periodic axis
needs at least 3 cells (else every pair along it is checked through the minimum image).

The build is deterministic and race-free in parallel: pass 1 counts each particle's partners (prange over
particles, each writes only its own count), pass 2 fills each particle's own slice of the list, so the
order never depends on thread timing. History (springs, bonded flag) is carried to the new list by merging
the sorted pair keys ``i * N + j``.
"""
import math

import numpy as np
from numba import njit, prange


PB = 64     # pairs per block of the many-body pair loops (fixed blocks: sums independent of thread count)


@njit(cache=True)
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


@njit(cache=True)
def _scan(i, x, r, cid, start, parts, lo, L, ncell, periodic, reach, out, n0, write):
    """Partners j > i of particle i within r_i + r_j + reach; writes them at out[n0:] if write."""
    c = cid[i]
    cz = c % ncell[2]
    cy = (c // ncell[2]) % ncell[1]
    cx = c // (ncell[1] * ncell[2])
    n = 0
    # candidate cell indices per axis: c-1, c, c+1 (wrapped when periodic, dropped at a wall); an axis
    # with fewer than 3 cells is scanned whole, each cell once
    cand = np.full((3, 3), -1, np.int64)
    own = (cx, cy, cz)
    for k in range(3):
        if ncell[k] < 3:
            for t in range(ncell[k]):
                cand[k, t] = t
        else:
            for t in range(3):
                qk = own[k] + t - 1
                if qk < 0 or qk >= ncell[k]:
                    if not periodic[k]:
                        continue
                    qk %= ncell[k]
                cand[k, t] = qk
    for a in range(3):
        for b in range(3):
            for e in range(3):
                q = (cand[0, a], cand[1, b], cand[2, e])
                if q[0] < 0 or q[1] < 0 or q[2] < 0:
                    continue
                cc = (q[0] * ncell[1] + q[1]) * ncell[2] + q[2]
                for t in range(start[cc], start[cc + 1]):
                    j = parts[t]
                    if j <= i:
                        continue
                    d2 = 0.0
                    for k in range(3):
                        d = min_image(x[j, k] - x[i, k], L[k], periodic[k])
                        d2 += d * d
                    lim = r[i] + r[j] + reach
                    if d2 < lim * lim:
                        if write:
                            out[n0 + n, 0] = i
                            out[n0 + n, 1] = j
                        n += 1
    return n


@njit(cache=True, parallel=True)
def pair_list(x, r, alive, lo, L, periodic, reach, ncell):
    """All live pairs (i < j) with centre distance < r_i + r_j + reach, sorted by (i, j)."""
    start, parts, cid = build_cells(x, alive, lo, L, ncell)
    N = x.shape[0]
    cnt = np.zeros(N + 1, np.int64)
    dummy = np.empty((0, 2), np.int64)
    for i in prange(N):
        if alive[i]:
            cnt[i + 1] = _scan(i, x, r, cid, start, parts, lo, L, ncell, periodic, reach, dummy, 0, False)
    for i in range(N):
        cnt[i + 1] += cnt[i]
    out = np.empty((cnt[N], 2), np.int64)
    for i in prange(N):
        if alive[i]:
            _scan(i, x, r, cid, start, parts, lo, L, ncell, periodic, reach, out, cnt[i], True)
    # within each i the partners come cell by cell: sort each slice by j for a canonical order
    for i in prange(N):
        s, e = cnt[i], cnt[i + 1]
        if e - s > 1:
            js = np.sort(out[s:e, 1])
            out[s:e, 1] = js
    return out


def cell_counts(L, periodic, cell_min, n_particles=None):
    """Cells per axis: as many as fit with width >= cell_min (at least 1), but no more than about
    4 per particle in total (a sparse system in a large domain does not need more; cells just widen)."""
    L = np.asarray(L, float)
    n = np.maximum(1, np.floor(L / cell_min)).astype(np.int64)
    if n_particles is not None:
        cap = max(64, 4 * int(n_particles))
        while int(np.prod(n)) > cap:
            n = np.maximum(1, (n * 0.8).astype(np.int64))
    return n


@njit(cache=True)
def carry_history(old_pairs, old_hist, new_pairs, N, new_hist):
    """Copy each old pair's history to the same pair in the new (sorted) list; new pairs start at 0."""
    new_hist[:] = 0.0
    a = 0
    for b in range(new_pairs.shape[0]):
        kb = new_pairs[b, 0] * N + new_pairs[b, 1]
        while a < old_pairs.shape[0] and old_pairs[a, 0] * N + old_pairs[a, 1] < kb:
            a += 1
        if a < old_pairs.shape[0] and old_pairs[a, 0] * N + old_pairs[a, 1] == kb:
            new_hist[b, :] = old_hist[a, :]
    # lost bonded pairs (cannot happen while the reach covers the break distance) are reported by the caller


@njit(cache=True)
def particle_pairs(pairs, N):
    """CSR of the pairs touching each particle: (start (N+1), pair index, sign +1 for i / -1 for j)."""
    cnt = np.zeros(N + 1, np.int64)
    for p in range(pairs.shape[0]):
        cnt[pairs[p, 0] + 1] += 1
        cnt[pairs[p, 1] + 1] += 1
    for i in range(N):
        cnt[i + 1] += cnt[i]
    fill = cnt[:-1].copy()
    idx = np.empty(cnt[N], np.int64)
    sgn = np.empty(cnt[N], np.int8)
    for p in range(pairs.shape[0]):
        for s in range(2):
            k = pairs[p, s]
            idx[fill[k]] = p
            sgn[fill[k]] = 1 if s == 0 else -1
            fill[k] += 1
    return cnt, idx, sgn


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
