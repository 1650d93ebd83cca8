"""Broadphase: a uniform grid built every step by counting sort, and the contact candidates
searched from it every step.

Only spheres (radius > 0) enter the grid: points do not collide with each other. The cell is
``margin * 2 r_max``, so every pair closer than ``margin (r_a + r_b)`` lies in adjacent cells.
Cell coordinates are ``floor(x / cell)`` (never truncation, which would merge cells -1 and 0 for
negative coordinates and miss neighbours) relative to the lowest occupied cell.

The grid is dense over the particles' bounding box while that has at most ``cell_cap(M)`` cells
(M grid particles). A larger box (a far outlier, a sparse world) is not met by growing the cell,
which would put everything in a few cells: instead the longest axes are halved in cell count
until the product fits, and the cell coordinate on such an axis is taken modulo its count (a
hash per axis). Counts stay >= 3, so a cell's three neighbours on a wrapped axis are distinct
cells and no neighbour is aliased onto another; far particles that share a cell cost a distance
test, never a missed or doubled pair. Cell coordinates are clamped at :data:`CELL_LIMIT` cells
from the origin, so every finite position has a cell, however far out (two spheres 1e38 m apart
simply run).

Order. The particles are binned in entity-id order (the caller passes the live rows in that
order) and the counting sort is stable, so within a cell they stay in id order; the search walks
the cells in index order (x fastest, z slowest) with a half stencil. The candidate list is then a
function of the positions, the radii, the ids and the margin alone: not of where particles sit
in the store (rows move when holes are reused), nor of the scratch, nor of the threads. (It is
not a sorted (id, id) order: sorting 40,000 pairs would cost more than the whole search; cell
order also keeps consecutive contacts near each other in space.) A pair keeps the orientation of
the search: ``a`` is met first.

Sides. The sorted particles are cut into two sides at the first particle of the cell that holds
the middle one; the points (movable particles without a radius, which only meet planes) are cut
in halves of their list. The search runs in two parts, one per side's cells, and every pair is
grouped stably into [both ends on side 0 | both on side 1 | crossing]. The sides are spatial, so
few pairs cross (only those across the cut), whatever the id order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

CELL_CAP_FACTOR = 2
"""A dense grid may have up to this many cells per grid particle (plus CELL_CAP_MIN)."""
CELL_CAP_MIN = 64


def cell_cap(count: int) -> int:
    """Most cells a grid of ``count`` particles may have (bounds memory and the clearing pass)."""
    return CELL_CAP_FACTOR * count + CELL_CAP_MIN


@njit(cache=True, nogil=True)
def grid_bounds(x, radius, inverse_mass, order, rows, points, side, bounds):
    """Split the live rows ``order`` (int64 (L,), in entity-id order) into spheres and points.

    x: float64 (N, 3), m; radius: float64 (N,), m; inverse_mass: float64 (N,), 1/kg. Rows with
    radius > 0, in ``order``'s order, go to ``rows``; movable rows without a radius to
    ``points`` (int64 (N,) each), whose side (uint8 (N,), by row) is set: the first half of the
    list is side 0. bounds (7,) gets the spheres' box lo (3), hi (3) and r_max.
    Returns (M, P, finite): the spheres, the points, and whether the spheres' coordinates are all
    finite.
    """
    count = 0
    point_count = 0
    finite = True
    lo0 = lo1 = lo2 = np.inf
    hi0 = hi1 = hi2 = -np.inf
    r_max = 0.0
    # Unsigned indices: numba checks a signed index for wraparound on every access.
    for j in range(np.uint64(order.shape[0])):
        i = np.uint64(order[j])
        r = radius[i]
        if not r > 0.0:
            if inverse_mass[i] > 0.0:
                points[point_count] = i
                point_count += 1
            continue
        rows[count] = i
        count += 1
        p0, p1, p2 = x[i, 0], x[i, 1], x[i, 2]
        finite &= np.isfinite(p0) & np.isfinite(p1) & np.isfinite(p2)
        lo0, lo1, lo2 = min(lo0, p0), min(lo1, p1), min(lo2, p2)
        hi0, hi1, hi2 = max(hi0, p0), max(hi1, p1), max(hi2, p2)
        r_max = max(r_max, r)
    for q in range(point_count):
        side[points[q]] = 0 if q < point_count // 2 else 1
    bounds[0], bounds[1], bounds[2] = lo0, lo1, lo2
    bounds[3], bounds[4], bounds[5] = hi0, hi1, hi2
    bounds[6] = r_max
    return count, point_count, finite


CELL_LIMIT = 2.0**40
"""Cell coordinates x / cell beyond +-CELL_LIMIT (1.2e11 m out for cells of 0.11 m) are clamped to
it. Clamping keeps the order of coordinates and never widens a gap, so two particles within reach
of each other still land in the same or adjacent cells; the far ones share the outermost slab
(wrapped modulo the counts like any far cell) and cost a distance test, never a missed pair.
Below it x / cell is within 2^-12 of a cell of its true value, so a pair that touches (closer
than 1 / 1.1 of a cell) is never two cells apart."""


def grid_layout(
    bounds: np.ndarray, margin: float, count: int, k_lo: np.ndarray, dims: np.ndarray,
    wrap: np.ndarray,
) -> float:  # fmt: skip
    """Lay a grid over ``bounds`` (from :func:`grid_bounds`) of ``count`` particles.

    Writes the lowest cell (k_lo, int64 (3,)), the cell counts (dims, int64 (3,)) and which axes
    wrap (wrap, bool (3,)); returns the cell size, m. Plain floats, no temporary arrays: this
    runs every step. Cell coordinates are clamped to +-CELL_LIMIT (see :func:`cell_coordinate`),
    so any finite position has a cell.
    """
    cell = margin * 2.0 * float(bounds[6])
    natural = [0, 0, 0]
    for k in range(3):
        lo = math.floor(min(max(float(bounds[k]) / cell, -CELL_LIMIT), CELL_LIMIT))
        hi = math.floor(min(max(float(bounds[k + 3]) / cell, -CELL_LIMIT), CELL_LIMIT))
        k_lo[k] = lo
        natural[k] = hi - lo + 1
    counts = list(natural)
    cap = cell_cap(count)
    while counts[0] * counts[1] * counts[2] > cap:
        axis = max(range(3), key=lambda k: (counts[k], -k))  # longest first, x before y, z
        if counts[axis] <= 3:
            break
        counts[axis] = max(3, counts[axis] // 2)
    for k in range(3):
        dims[k] = counts[k]
        wrap[k] = counts[k] < natural[k]
    return cell


@njit(cache=True, nogil=True, inline="always")
def cell_coordinate(x, cell):
    """floor(x / cell) with x / cell clamped to +-CELL_LIMIT, as an int64 (see CELL_LIMIT)."""
    return np.int64(np.floor(min(max(x / cell, -CELL_LIMIT), CELL_LIMIT)))


ROWS = 5
"""Rows of the half stencil. Cells are visited in index order (x fastest, z slowest); a cell
meets its later particles and the cells after it once: its own x-row (row 0: its own later
particles and the next cell in x), then four rows of three cells each in x (k0 - 1 to k0 + 1):
the next y-row at the same z (row 1) and the three y-rows of the next z-layer (rows 2-4). Every
pair of neighbouring cells is met exactly once, from the earlier cell."""


@njit(inline="always")
def row_offsets(row):
    """(e1, e2): the y and z offsets (in cells) of half-stencil row ``row`` in [0, ROWS)."""
    if row == 0:
        return 0, 0
    if row == 1:
        return 1, 0
    return row - 3, 1


@njit(cache=True, nogil=True)
def bin_particles(
    x, radius, rows, count, cell, k_lo, dims, wrap, cell_of, cell_start, cursor,
    sorted_x, sorted_row, sorted_r, side,
):  # fmt: skip
    """Counting sort of the first ``count`` grid particles (rows ``rows[:count]``) into cells.

    cell_of (int64 (M,)) is working space. Fills cell_start (int64 (C + 1,), C = prod(dims))
    with the first sorted index of each cell, and the particles' rows (int64), positions
    (float64 (M, 3), m) and radii (float64, m) in cell order into sorted_*. The scatter is
    stable, so within a cell the particles keep the order of ``rows`` (entity ids). Sets each
    particle's side (uint8, by row: see the module docstring) and returns the first cell of side
    1 (the cell of the middle particle in the sort).
    """
    # Everything read in the loops is in locals: numba cannot tell that the stores into
    # cell_start or the sorted copies leave dims, k_lo and wrap alone, and reloads them after
    # each store. The histogram and the scatter are passes of their own for the same reason
    # (one fused pass is slower: docs/speed.md).
    d0, d1, d2 = dims[0], dims[1], dims[2]
    l0, l1, l2 = k_lo[0], k_lo[1], k_lo[2]
    w0, w1, w2 = wrap[0], wrap[1], wrap[2]
    cells = d0 * d1 * d2
    for g in range(count):
        i = rows[g]
        # floor, not int(): truncation would send -0.5 cells to cell 0 (see the module docstring).
        k0 = cell_coordinate(x[i, 0], cell) - l0
        k1 = cell_coordinate(x[i, 1], cell) - l1
        k2 = cell_coordinate(x[i, 2], cell) - l2
        if w0:
            k0 %= d0
        if w1:
            k1 %= d1
        if w2:
            k2 %= d2
        cell_of[g] = (k2 * d1 + k1) * d0 + k0
    for c in range(cells + 1):
        cell_start[c] = 0
    for g in range(count):
        cell_start[cell_of[g] + 1] += 1
    total = 0
    for c in range(cells):
        total += cell_start[c + 1]
        cell_start[c + 1] = total
        cursor[c] = cell_start[c]
    c_half = np.searchsorted(cell_start[: cells + 1], count // 2, side="right") - 1
    split = cell_start[c_half]
    # The stable scatter moves the rows only; the copies are then gathered in sorted order
    # (sequential stores instead of scattered ones).
    for g in range(count):
        c = cell_of[g]
        k = cursor[c]
        cursor[c] = k + 1
        sorted_row[k] = rows[g]
    for k in range(count):
        i = sorted_row[k]
        sorted_x[k, 0], sorted_x[k, 1], sorted_x[k, 2] = x[i, 0], x[i, 1], x[i, 2]
        sorted_r[k] = radius[i]
        side[i] = 0 if k < split else 1
    return c_half


@njit(cache=True, nogil=True)
def search_pairs(
    c_start, c_stop, dims, wrap, cell_start, sorted_x, sorted_row, sorted_r, margin, raw_a, raw_b
):  # fmt: skip
    """Pairs closer than margin (r_a + r_b) met from the cells [c_start, c_stop), unsorted.

    Half stencil: the particles of a cell look at the rest of their own cell and at the 13 cells
    ahead of it (rows (dy, dz) = (0, 0) from their cell on, (1, 0), and (-1..1, 1), each three
    cells along x), so every pair is met once, without a "b > a" test per candidate (a random
    branch, since rows and cells are unrelated). In the dense grid the three cells of a row are
    adjacent in the sort: one contiguous range, found once per cell, not per particle. Every
    test writes its pair to raw_a, raw_b (int64 (cap,), rows) and advances the count only on a
    hit: no unpredictable branch in the inner loop (docs/speed.md has what it saves).

    Returns (count, stored): all the hits, and whether they all fitted in ``cap``.
    """
    cap = raw_a.shape[0]
    d0, d1, d2 = dims[0], dims[1], dims[2]
    wrap0, wrap1, wrap2 = wrap[0], wrap[1], wrap[2]
    n = 0
    stored = True
    for c in range(c_start, c_stop):
        cs = cell_start[c]
        ce = cell_start[c + 1]
        if cs == ce:
            continue
        k0 = c % d0
        k1 = (c // d0) % d1
        k2 = c // (d0 * d1)
        for row in range(ROWS):
            e1, e2 = row_offsets(row)
            c1 = k1 + e1
            if wrap1:
                c1 %= d1
            elif c1 >= d1 or c1 < 0:
                continue
            c2 = k2 + e2
            if wrap2:
                c2 %= d2
            elif c2 >= d2:
                continue
            base = (c2 * d1 + c1) * d0
            parts = 1 if not wrap0 else (2 if row == 0 else 3)
            for part in range(parts):
                # The range [begin, end) of candidates; for row 0 it starts after the particle.
                from_self = row == 0 and part == 0
                if not wrap0:
                    end = cell_start[base + min(k0 + 1, d0 - 1) + 1]
                    begin = cell_start[base + max(k0 - 1, 0)]
                elif from_self:
                    begin, end = cs, ce
                else:
                    c0 = (k0 + 1) % d0 if row == 0 else (k0 + part - 1) % d0
                    begin, end = cell_start[base + c0], cell_start[base + c0 + 1]
                for k in range(cs, ce):
                    xa, ya, za = sorted_x[k, 0], sorted_x[k, 1], sorted_x[k, 2]
                    ra = sorted_r[k]
                    a = sorted_row[k]
                    first = k + 1 if from_self else begin
                    if n + (end - first) > cap:
                        stored = False
                    if stored:
                        for m in range(np.uint64(first), np.uint64(end)):
                            dx = sorted_x[m, 0] - xa
                            dy = sorted_x[m, 1] - ya
                            dz = sorted_x[m, 2] - za
                            reach = margin * (ra + sorted_r[m])
                            # n indexes unsigned: no wraparound check per store.
                            raw_a[np.uint64(n)] = a
                            raw_b[np.uint64(n)] = sorted_row[m]
                            n += dx * dx + dy * dy + dz * dz < reach * reach
                    else:
                        for m in range(np.uint64(first), np.uint64(end)):
                            dx = sorted_x[m, 0] - xa
                            dy = sorted_x[m, 1] - ya
                            dz = sorted_x[m, 2] - za
                            reach = margin * (ra + sorted_r[m])
                            n += dx * dx + dy * dy + dz * dz < reach * reach
    return n, stored


@njit(cache=True, nogil=True)
def group_pairs(t, count, raw_a, raw_b, inverse_mass, side, pa, pb, counts):
    """Part t's raw pairs [0, count) into pa[t], pb[t] (int64 (2, cap)), in search orientation,
    stably grouped: [both ends on side 0 | both on side 1 | crossing]; counts[t, 0..2] get the
    group sizes. Pairs of two immovable particles are dropped (nothing to solve).

    One pass over the pairs: those of group t (both ends on side t), nearly all of part t's
    (its a lie on side t, and on a grid without wrapped axes b's cell never comes before a's),
    go straight to pa[t], pb[t]; the others are moved to the front of raw_a, raw_b (already
    read) and put in place afterwards. Two passes before (a count, then a scatter): 128 -> 81 us
    for 43,000 pairs on one thread.
    """
    own = 0
    others = 0
    # Unsigned rows: numba checks a signed index for wraparound on every access. (Names of
    # their own: a name numba sees with two integer types becomes a float.)
    for e in range(np.uint64(count)):
        ua = np.uint64(raw_a[e])
        ub = np.uint64(raw_b[e])
        if inverse_mass[ua] == 0.0 and inverse_mass[ub] == 0.0:
            continue
        sa = side[ua]
        group = 2 if sa != side[ub] else sa
        if group == t:
            pa[t, own] = ua
            pb[t, own] = ub
            own += 1
        else:
            raw_a[others] = ua  # others <= e: that entry was read already
            raw_b[others] = ub
            others += 1
    sizes = np.zeros(3, dtype=np.int64)
    sizes[t] = own
    for k in range(others):
        sa = side[raw_a[k]]
        sizes[2 if sa != side[raw_b[k]] else sa] += 1
    before = sizes[0] if t == 1 else 0  # group 0 ahead of part 1's own group (wrapped grids)
    if before > 0:
        for k in range(own - 1, -1, -1):
            pa[t, before + k] = pa[t, k]
            pb[t, before + k] = pb[t, k]
    slot = 0
    for group in range(3):
        if group == t:
            slot += own
            continue
        for k in range(others):
            a = raw_a[k]
            b = raw_b[k]
            sa = side[a]
            if (2 if sa != side[b] else sa) == group:
                pa[t, slot] = a
                pb[t, slot] = b
                slot += 1
    counts[t, 0] = sizes[0]
    counts[t, 1] = sizes[1]
    counts[t, 2] = sizes[2]


@njit(cache=True, nogil=True)
def search_planes(
    k_start, k_stop, sorted_row, sorted_x, sorted_r, p_start, p_stop, points, x, radius,
    inverse_mass, normal, offset, margin, h, cp, ci,
):  # fmt: skip
    """Plane candidates of side h: the spheres sorted_row[k_start:k_stop] and the points
    points[p_start:p_stop], by plane, then in that order, into cp[h] (plane), ci[h] (row)
    (int64 (2, cap)). A movable particle is a candidate while its gap (m) is at most
    (margin - 1) 2 r (a point: while it touches or penetrates). Returns the count (entries
    beyond ``cap`` are not stored).

    The spheres are read from the sorted copies (sorted_x float64 (M, 3), sorted_r (M,): the
    same numbers as x and radius, in memory order) and the inverse mass only for the few within
    reach: 5 planes x 10,000 spheres 142 -> 88 us on one thread (read through the rows before).
    """
    cap = cp.shape[1]
    count = 0
    reach = margin - 1.0
    for p in range(normal.shape[0]):
        n0, n1, n2 = normal[p, 0], normal[p, 1], normal[p, 2]
        off = offset[p]
        # Unsigned indices: numba checks a signed index for wraparound on every access.
        for k in range(np.uint64(k_start), np.uint64(k_stop)):
            r = sorted_r[k]
            gap = ((n0 * sorted_x[k, 0] + n1 * sorted_x[k, 1]) + n2 * sorted_x[k, 2]) - off - r
            if gap <= reach * 2.0 * r:
                i = np.uint64(sorted_row[k])
                if inverse_mass[i] == 0.0:
                    continue
                if count < cap:
                    cp[h, count] = p
                    ci[h, count] = i
                count += 1
        for q in range(np.uint64(p_start), np.uint64(p_stop)):
            i = np.uint64(points[q])  # movable (grid_bounds keeps only those)
            r = radius[i]
            gap = ((n0 * x[i, 0] + n1 * x[i, 1]) + n2 * x[i, 2]) - off - r
            if gap <= reach * 2.0 * r:
                if count < cap:
                    cp[h, count] = p
                    ci[h, count] = i
                count += 1
    return count


@njit(cache=True, nogil=True)
def _copies(r_start, r_stop, x, v, x_int, v_int, corrected):
    """The start-of-solve copies and the cleared flags of rows [r_start, r_stop)."""
    for i in range(np.uint64(r_start), np.uint64(r_stop)):
        for k in range(3):
            x_int[i, k] = x[i, k]
            v_int[i, k] = v[i, k]
        corrected[i] = 0


@njit(cache=True, nogil=True)
def _planes_side(h, x, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x,
                 sorted_row, sorted_r, point_count, points, margin, normal, offset, cp, ci,
                 counts):  # fmt: skip
    """Side h's plane candidates (:func:`search_planes`); their count into counts[h, 3]."""
    split = cell_start[c_half] if grid_count > 0 else 0
    k_start, k_stop = (0, split) if h == 0 else (split, grid_count)
    p_start, p_stop = (0, point_count // 2) if h == 0 else (point_count // 2, point_count)
    counts[h, 3] = search_planes(
        k_start, k_stop, sorted_row, sorted_x, sorted_r, p_start, p_stop, points, x, radius,
        inverse_mass, normal, offset, margin, h, cp, ci,
    )  # fmt: skip


@njit(cache=True, nogil=True)
def _prepare_part(
    t, x, v, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x, sorted_row,
    sorted_r, point_count, points, margin, normal, offset, x_int, v_int, corrected, cp, ci,
    counts,
):  # fmt: skip
    n = x.shape[0]
    half = n // 2
    r_start, r_stop = (0, half) if t == 0 else (half, n)
    _copies(r_start, r_stop, x, v, x_int, v_int, corrected)
    _planes_side(t, x, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x,
                 sorted_row, sorted_r, point_count, points, margin, normal, offset, cp, ci,
                 counts)  # fmt: skip


@njit(cache=True, nogil=True, parallel=True)
def prepare_parallel(
    x, v, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x, sorted_row, sorted_r,
    point_count, points, margin, normal, offset, x_int, v_int, corrected, cp, ci, counts,
):  # fmt: skip
    """The plane candidates and the start-of-solve copies, in two parts on a thread each: the
    copies x_int, v_int of half the rows of x, v (float64 (N, 3)) with their cleared
    ``corrected`` flags (uint8 (N,)), and side t's plane candidates into cp[t], ci[t] (int64
    (2, cap)) and their count into counts[t, 3] (more than ``cap``: grow and call again; the
    call can be repeated, it only reads x and v).
    """
    for t in prange(2):
        _prepare_part(
            t, x, v, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x, sorted_row,
            sorted_r, point_count, points, margin, normal, offset, x_int, v_int, corrected, cp,
            ci, counts,
        )  # fmt: skip


@njit(cache=True, nogil=True)
def prepare_serial(
    x, v, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x, sorted_row, sorted_r,
    point_count, points, margin, normal, offset, x_int, v_int, corrected, cp, ci, counts,
):  # fmt: skip
    """:func:`prepare_parallel` on one thread, part 0 then part 1: the same results."""
    for t in range(2):
        _prepare_part(
            t, x, v, radius, inverse_mass, grid_count, c_half, cell_start, sorted_x, sorted_row,
            sorted_r, point_count, points, margin, normal, offset, x_int, v_int, corrected, cp,
            ci, counts,
        )  # fmt: skip


@njit(cache=True, nogil=True)
def _candidates_part(
    t, inverse_mass, grid_count, c_half, dims, wrap, cell_start, sorted_x, sorted_row, sorted_r,
    side, margin, raw_a, raw_b, pa, pb, counts,
):  # fmt: skip
    counts[t, 0] = 0
    counts[t, 1] = 0
    counts[t, 2] = 0
    counts[t, 4] = 0
    cells = dims[0] * dims[1] * dims[2]
    if grid_count > 0:
        c_start, c_stop = (0, c_half) if t == 0 else (c_half, cells)
        found, stored = search_pairs(
            c_start, c_stop, dims, wrap, cell_start, sorted_x, sorted_row, sorted_r, margin,
            raw_a[t], raw_b[t],
        )  # fmt: skip
        if stored:
            counts[t, 4] = found
            group_pairs(t, found, raw_a[t], raw_b[t], inverse_mass, side, pa, pb, counts)
        else:
            # The search stops storing when a range might not fit, before the last hits are
            # known: ask for more than the buffer whatever the final count.
            counts[t, 4] = max(found, raw_a.shape[1]) + 1


@njit(cache=True, nogil=True, parallel=True)
def candidates_parallel(
    inverse_mass, grid_count, c_half, dims, wrap, cell_start, sorted_x, sorted_row, sorted_r,
    side, margin, raw_a, raw_b, pa, pb, counts,
):  # fmt: skip
    """The pair candidates in two parts on a thread each (after :func:`prepare_parallel`).

    Part t searches the pairs met from side t's cells. raw_a, raw_b: int64 (2, cap) working
    space. counts: int64 (2, 5) gets per part the pairs of groups 0, 1, 2 (see
    :func:`group_pairs`) and, in column 4, all the pairs found (more than ``cap``: nothing was
    grouped, grow and search again).
    """
    for t in prange(2):
        _candidates_part(
            t, inverse_mass, grid_count, c_half, dims, wrap, cell_start, sorted_x, sorted_row,
            sorted_r, side, margin, raw_a, raw_b, pa, pb, counts,
        )  # fmt: skip


@njit(cache=True, nogil=True)
def candidates_serial(
    inverse_mass, grid_count, c_half, dims, wrap, cell_start, sorted_x, sorted_row, sorted_r,
    side, margin, raw_a, raw_b, pa, pb, counts,
):  # fmt: skip
    """:func:`candidates_parallel` on one thread, part 0 then part 1: the same results."""
    for t in range(2):
        _candidates_part(
            t, inverse_mass, grid_count, c_half, dims, wrap, cell_start, sorted_x, sorted_row,
            sorted_r, side, margin, raw_a, raw_b, pa, pb, counts,
        )  # fmt: skip


def brute_force_pairs(x: np.ndarray, radius: np.ndarray, inverse_mass: np.ndarray, margin: float):
    """Reference: every pair a < b of particles with radius > 0 and |x_a - x_b| < margin (r_a +
    r_b), not both immovable, sorted by (a, b); int64 (K, 2). O(N^2), for tests."""
    rows = np.flatnonzero(radius > 0.0)
    out = []
    for m, a in enumerate(rows):
        d = x[rows[m + 1 :]] - x[a]
        reach = margin * (radius[a] + radius[rows[m + 1 :]])
        close = np.sum(d * d, axis=1) < reach * reach
        for b in rows[m + 1 :][close]:
            if inverse_mass[a] == 0.0 and inverse_mass[b] == 0.0:
                continue
            out.append((a, b))
    return np.array(out, dtype=np.int64).reshape(-1, 2)
