"""A candidate list kept between steps (a Verlet list with a skin) that gives the grid search's
list bit for bit, so reusing it changes no result: not the order, not the set.

The order. :func:`motes.systems.constraints.grid.search_pairs` (a grid without wrapped axes)
meets every pair once, from the end ``a`` whose (cell index, rank) is the smaller (rank: the
position among the grid particles in id order), and emits the pairs in the order of the key

    ((((cell of a) 5 + row) M + rank of a) 3 + dx) M + rank of b

(M grid particles; ``row`` 0..4 the stencil row of b's cell, (dy, dz) = (0, 0), (1, 0),
(-1..1, 1); dx + 1 in 0..2 its offset along x). The key depends only on each end's cell and
rank: a pair whose ends kept their cells keeps its key, and its place among the others.

The list. At a build (a step that searches the grid anyway) the search also keeps, with their
keys, the pairs closer than margin (r_a + r_b) + skin: the kept list, in key order. A later step
with the same grid layout marks a particle *changed* if it is in another cell than at the build
or has moved more than ``LIMIT`` skin from where it was. Then its candidates are:

* the kept pairs of two unchanged ends that are closer than margin (r_a + r_b) now (such ends
  moved less than the skin together, so every such pair was kept; and their cells, hence the
  pair's key and orientation, are those of the build), and
* the pairs with a changed end, searched afresh around each changed particle (27 cells) and
  sorted by key,

merged by key. That is the set the search would find and in its order, with the same distance
test on the same numbers: the same bits. Whether a step builds or reuses is a matter of speed
only (:mod:`motes.systems.constraints.solver` rebuilds when many particles changed), so the
results depend on the state alone and a restart from a recorded state needs no list.

Arrays: positions x float64 (N, 3) m, radius (N,) m, rows int64; keys int64. A key needs
(cells 5 M 3 M) < 2^62 (:func:`key_fits`; beyond it, no reuse).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.systems.constraints.stencil import ROWS, row_offsets

SKIN = 0.1
"""The skin, as a fraction of the largest sphere's diameter (m). Larger keeps more pairs per
build and rebuilds less often; 0.1 (5 mm for r = 0.05 m) keeps about 15 % more pairs than the
margin alone in a settling pile."""
LIMIT = 0.45
"""A particle counts as changed when it has moved more than LIMIT skin since the build: below
one half (two ends together less than the skin), with room for rounding."""


def key_fits(cells: int, count: int) -> bool:
    """Whether the pair keys of a grid of ``cells`` cells and ``count`` particles fit in int64."""
    return cells * 15 * count * count < 2**62


@njit(cache=True, nogil=True)
def ranks(rows, count, rank_of_row, sorted_row, sorted_rank):
    """rank_of_row[rows[g]] = g for the first ``count`` grid rows; sorted_rank[k] = the rank of
    sorted particle k (int64 each)."""
    for g in range(count):
        rank_of_row[rows[g]] = g
    for k in range(count):
        sorted_rank[k] = rank_of_row[sorted_row[k]]


@njit(cache=True, nogil=True)
def search_keep(
    c_start, c_stop, dims, cell_start, sorted_x, sorted_row, sorted_r, sorted_rank, margin,
    skin, raw_a, raw_b, keep_a, keep_b, keep_key,
):  # fmt: skip
    """:func:`~motes.systems.constraints.grid.search_pairs` on a grid without wrapped axes,
    which also keeps the pairs closer than margin (r_a + r_b) + skin, in key order, with their
    keys, in keep_a, keep_b (rows), keep_key (int64 (cap,)).

    The hits in raw_a, raw_b are those of ``search_pairs`` (the same loop, the same test).
    Returns (hits, stored, kept, kept stored).
    """
    cap = raw_a.shape[0]
    keep_cap = keep_a.shape[0]
    d0, d1, d2 = dims[0], dims[1], dims[2]
    m_count = np.int64(cell_start[d0 * d1 * d2])  # M: the key's radix for ranks
    n = 0
    kept = 0
    stored = True
    keep_stored = True
    k0 = c_start % d0
    k1 = (c_start // d0) % d1
    k2 = c_start // (d0 * d1)
    for c in range(c_start, c_stop):
        cs = cell_start[c]
        ce = cell_start[c + 1]
        if cs != ce:
            for row in range(ROWS):
                e1, e2 = row_offsets(row)
                c1 = k1 + e1
                if c1 >= d1 or c1 < 0:
                    continue
                c2 = k2 + e2
                if c2 >= d2:
                    continue
                base = (c2 * d1 + c1) * d0
                end = cell_start[base + min(k0 + 1, d0 - 1) + 1]
                begin = cell_start[base + max(k0 - 1, 0)]
                # dx + 1 of sorted index m: 0 before b0, 1 in [b0, b1), 2 from b1 on.
                # Unsigned like m (a comparison of signed with unsigned goes through floats).
                b0 = np.uint64(cell_start[base + k0])
                b1 = np.uint64(cell_start[base + k0 + 1] if k0 + 1 < d0 else end)
                for k in range(cs, ce):
                    xa, ya, za = sorted_x[k, 0], sorted_x[k, 1], sorted_x[k, 2]
                    ra = sorted_r[k]
                    a = sorted_row[k]
                    first = k + 1 if row == 0 else begin
                    if n + (end - first) > cap:
                        stored = False
                    if kept + (end - first) > keep_cap:
                        keep_stored = False
                    unit = ((c * ROWS + row) * m_count + sorted_rank[k]) * 3
                    for m in range(np.uint64(first), np.uint64(end)):
                        dx = sorted_x[m, 0] - xa
                        dy = sorted_x[m, 1] - ya
                        dz = sorted_x[m, 2] - za
                        reach = margin * (ra + sorted_r[m])
                        d2_ = dx * dx + dy * dy + dz * dz
                        big = reach + skin
                        b = sorted_row[m]
                        # The counts index unsigned: no wraparound check per store.
                        if stored:
                            raw_a[np.uint64(n)] = a
                            raw_b[np.uint64(n)] = b
                        n += d2_ < reach * reach
                        if keep_stored:
                            keep_a[np.uint64(kept)] = a
                            keep_b[np.uint64(kept)] = b
                            step = np.int64(m >= b0) + np.int64(m >= b1)
                            keep_key[np.uint64(kept)] = (unit + step) * m_count + sorted_rank[m]
                        kept += d2_ < big * big
        k0 += 1
        if k0 == d0:
            k0 = 0
            k1 += 1
            if k1 == d1:
                k1 = 0
                k2 += 1
    return n, stored, kept, keep_stored


@njit(cache=True, nogil=True)
def mark_changed(x, radius, rows, count, cell_of, keep_rows, keep_r, keep_cell, keep_x, limit,
                 changed, changed_list):  # fmt: skip
    """Mark the grid particles that changed since the build (changed uint8 (N,) by row, all
    rows cleared first; their ranks in changed_list int64 (M,)). cell_of: int64 (M,) by rank,
    the cells of this step; keep_*: by rank, the rows, radii, cells and positions of the build.
    Returns the number changed, or -1 if the grid rows or their radii are not those of the
    build (then the kept list says nothing)."""
    changed[:] = 0
    limit2 = limit * limit
    n = 0
    # Unsigned indices: numba checks a signed index for wraparound on every access.
    for g in range(np.uint64(count)):
        row = rows[g]
        i = np.uint64(row)  # (compared signed: unsigned with signed compares as floats)
        if row != keep_rows[g] or radius[i] != keep_r[g]:
            return -1
        dx = x[i, 0] - keep_x[g, 0]
        dy = x[i, 1] - keep_x[g, 1]
        dz = x[i, 2] - keep_x[g, 2]
        if cell_of[g] != keep_cell[g] or dx * dx + dy * dy + dz * dz > limit2:
            changed[i] = 1
            changed_list[n] = g
            n += 1
    return n


@njit(cache=True, nogil=True)
def search_changed(n_changed, changed_list, rows, cell_of, dims, cell_start, sorted_x,
                   sorted_row, sorted_r, rank_of_row, x, radius, changed, margin, new_a, new_b,
                   new_key):  # fmt: skip
    """The pairs closer than margin (r_a + r_b) with a changed end, oriented and keyed as the
    grid search would (see the module docstring), sorted by key into new_a, new_b, new_key
    (int64 (cap,)). A pair of two changed ends is taken from the one of lower rank.
    Returns the count (more than ``cap``: nothing usable was stored; grow and call again).

    The distance test comes first, on the sorted copies (memory order within a cell; the
    square and the sum of the radii do not depend on the orientation), and only the few hits
    look up ranks and flags through the rows.
    """
    cap = new_a.shape[0]
    d0, d1, d2 = dims[0], dims[1], dims[2]
    m_count = np.int64(cell_start[d0 * d1 * d2])
    n = 0
    for j in range(n_changed):
        g = changed_list[j]
        p = rows[g]
        c = cell_of[g]
        p0 = c % d0
        p1 = (c // d0) % d1
        p2 = c // (d0 * d1)
        xp, yp, zp = x[p, 0], x[p, 1], x[p, 2]
        rp = radius[p]
        for q2 in range(max(p2 - 1, 0), min(p2 + 2, d2)):
            for q1 in range(max(p1 - 1, 0), min(p1 + 2, d1)):
                row_base = (q2 * d1 + q1) * d0
                q0_lo = max(p0 - 1, 0)
                q0_hi = min(p0 + 2, d0)
                # The three cells of a row are one range of the sort.
                # Unsigned indices (m and what it is compared with): numba checks a signed
                # index for wraparound on every access.
                q0 = q0_lo
                q0_next = np.uint64(cell_start[row_base + q0 + 1])
                m_lo = np.uint64(cell_start[row_base + q0_lo])
                m_hi = np.uint64(cell_start[row_base + q0_hi])
                for m in range(m_lo, m_hi):
                    while m >= q0_next:
                        q0 += 1
                        q0_next = np.uint64(cell_start[row_base + q0 + 1])
                    dx = sorted_x[m, 0] - xp
                    dy = sorted_x[m, 1] - yp
                    dz = sorted_x[m, 2] - zp
                    reach = margin * (rp + sorted_r[m])
                    if not dx * dx + dy * dy + dz * dz < reach * reach:
                        continue
                    q = sorted_row[m]
                    if q == p:
                        continue
                    gq = rank_of_row[np.uint64(q)]
                    if changed[np.uint64(q)] and gq < g:
                        continue  # met from q, the lower rank
                    cq = row_base + q0
                    if cq > c or (cq == c and gq > g):
                        a, b, ca, ga, gb = p, q, c, g, gq
                        e0, e1, e2 = q0 - p0, q1 - p1, q2 - p2
                    else:
                        a, b, ca, ga, gb = q, p, cq, gq, g
                        e0, e1, e2 = p0 - q0, p1 - q1, p2 - q2
                    row = (0 if e1 == 0 else 1) if e2 == 0 else 3 + e1
                    if n < cap:
                        new_a[n] = a
                        new_b[n] = b
                        new_key[n] = ((((ca * ROWS + row) * m_count + ga) * 3 + e0 + 1)
                                      * m_count + gb)  # fmt: skip
                    n += 1
    if n <= cap:
        order = np.argsort(new_key[:n])
        ka = new_a[:n][order]
        kb = new_b[:n][order]
        kk = new_key[:n][order]
        new_a[:n] = ka
        new_b[:n] = kb
        new_key[:n] = kk
    return n


@njit(cache=True, nogil=True)
def merge_part(lo, hi, keep_a, keep_b, keep_key, keep_counts, new_a, new_b, new_key, fresh, x,
               radius, changed, margin, raw_a, raw_b):  # fmt: skip
    """The candidates with keys in [lo, hi) (a search part's cells) into raw_a, raw_b, in key
    order: the kept pairs of two unchanged ends that are closer than margin (r_a + r_b),
    merged with the pairs [0, fresh) of :func:`search_changed`. The kept pairs are the build's
    two parts, [0, keep_counts[0]) and [H, H + keep_counts[1]) (H: half the arrays' length),
    the first all before the second in key order. Returns (count, stored) as
    :func:`~motes.systems.constraints.grid.search_pairs` does."""
    cap = raw_a.shape[0]
    half = keep_a.shape[0] // 2
    j = np.searchsorted(new_key[:fresh], lo)
    j_stop = np.searchsorted(new_key[:fresh], hi)
    ranges = np.empty((2, 2), dtype=np.int64)
    total = j_stop - j
    for part in range(2):
        start = part * half
        stop = start + keep_counts[part]
        ranges[part, 0] = start + np.searchsorted(keep_key[start:stop], lo)
        ranges[part, 1] = start + np.searchsorted(keep_key[start:stop], hi)
        total += ranges[part, 1] - ranges[part, 0]
    stored = total <= cap  # at most this many: every kept pair and every new one
    next_key = new_key[j] if j < j_stop else hi
    n = 0
    for part in range(2):
        # Unsigned indices here and below: numba checks a signed index for wraparound on every
        # access, which costs more than the rest of the loop's bookkeeping.
        for k in range(np.uint64(ranges[part, 0]), np.uint64(ranges[part, 1])):
            key = keep_key[k]
            while next_key < key:
                if stored:
                    raw_a[n] = new_a[j]
                    raw_b[n] = new_b[j]
                n += 1
                j += 1
                next_key = new_key[j] if j < j_stop else hi
            a = np.uint64(keep_a[k])
            b = np.uint64(keep_b[k])
            if changed[a] or changed[b]:
                continue
            # As the grid search computes it: b minus a, a's radius first.
            dx = x[b, 0] - x[a, 0]
            dy = x[b, 1] - x[a, 1]
            dz = x[b, 2] - x[a, 2]
            reach = margin * (radius[a] + radius[b])
            if stored:
                raw_a[n] = a
                raw_b[n] = b
            n += dx * dx + dy * dy + dz * dz < reach * reach
    while j < j_stop:
        if stored:
            raw_a[n] = new_a[j]
            raw_b[n] = new_b[j]
        n += 1
        j += 1
    return n, stored


@njit(cache=True, nogil=True)
def remember(x, radius, rows, count, cell_of, keep_rows, keep_r, keep_cell, keep_x):
    """What a build was made from, by rank: the grid rows, their radii, cells and positions."""
    for g in range(count):
        i = rows[g]
        keep_rows[g] = i
        keep_r[g] = radius[i]
        keep_cell[g] = cell_of[g]
        keep_x[g, 0] = x[i, 0]
        keep_x[g, 1] = x[i, 1]
        keep_x[g, 2] = x[i, 2]
