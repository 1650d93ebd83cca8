"""The solver's passes over every constraint kind, in the canonical order, on one or two threads.

Order within a sweep: the crossing pairs (serially), then each side's own pairs and then its plane
contacts (walls last), on a thread of its own or in turn on one. (The rods and cables come before,
solved exactly by :mod:`~motes.systems.constraints.bond_solve` and
:mod:`~motes.systems.constraints.bonds`.) The sides touch disjoint particles (see
:mod:`motes.systems.constraints.grid`), so every particle sees the same corrections in the same
order either way and the results are the same bits.

Arrays as in :mod:`~motes.systems.constraints.pairs` and :mod:`~motes.systems.constraints.planes`;
``sides`` int64 (4,) holds (grid count M, first sorted index of side 1, point count P, first
point of side 1): side h's particles are sorted_row[side's range] and points[side's range].

numba's disk cache keys a compiled function on its own file only: after editing a kind's module,
touch this one (or clear ``__pycache__``) so that these callers compile again.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from motes.systems.constraints.pairs import sweep_pairs, velocity_pairs
from motes.systems.constraints.planes import sweep_planes, velocity_planes


@njit(cache=True, nogil=True)
def _side_range(h, sides):
    """(sphere start, sphere stop, point start, point stop) of side h."""
    if h == 0:
        return 0, sides[1], 0, sides[3]
    return sides[1], sides[0], sides[3], sides[2]


@njit(cache=True, nogil=True)
def feedback(h, sides, sorted_row, points, x, v, x_int, corrected, dt):
    """v += (x - x_int) / dt for side h's corrected particles; the others keep their bits.

    x_int: positions as the integrator left them, float64 (N, 3), m; dt in s. With
    semi-implicit Euler this makes v = (x - x0) / dt, the velocity that moves the particle to
    where the constraints put it, and m dx / dt is the correction's impulse.
    """
    k_start, k_stop, p_start, p_stop = _side_range(h, sides)
    # Unsigned rows: numba checks a signed index for wraparound on every access.
    for k in range(np.uint64(k_start), np.uint64(k_stop)):
        i = np.uint64(sorted_row[k])
        if corrected[i]:
            for c in range(3):
                v[i, c] += (x[i, c] - x_int[i, c]) / dt
    for q in range(np.uint64(p_start), np.uint64(p_stop)):
        i = np.uint64(points[q])
        if corrected[i]:
            for c in range(3):
                v[i, c] += (x[i, c] - x_int[i, c]) / dt


@njit(cache=True, nogil=True)
def _sweep_side(h, counts, pa, pb, cp, ci, sides, sorted_row, points, x, x0, v, x_int,
                inverse_mass, radius, friction, normal, offset, plane_friction, pair_active,
                plane_active, corrected, first, last, dt):  # fmt: skip
    sweep_pairs(h, counts, pa, pb, x, x0, inverse_mass, radius, friction, pair_active,
                corrected, first)  # fmt: skip
    sweep_planes(h, counts[h, 3], cp, ci, x, x0, radius, normal, offset, plane_friction,
                 plane_active, corrected, first)  # fmt: skip
    if last:
        # Nothing touches this side's particles again before the velocity pass: feed back now.
        feedback(h, sides, sorted_row, points, x, v, x_int, corrected, dt)


@njit(cache=True, nogil=True, parallel=True)
def sweep_parallel(counts, pa, pb, cp, ci, sides, sorted_row, points, x, x0, v, x_int,
                 inverse_mass, radius, friction, normal, offset, plane_friction, pair_active,
                 plane_active, corrected, first, last, dt):  # fmt: skip
    """One position sweep of the contacts: crossing pairs, then the sides on two threads.

    counts: int64 (2, 5) from the candidate search. With ``last`` the velocity feedback follows
    each side's sweep. ``friction`` is the pairs' mu; planes carry theirs.
    """
    sweep_pairs(2, counts, pa, pb, x, x0, inverse_mass, radius, friction, pair_active,
                corrected, first)  # fmt: skip
    for h in prange(2):
        _sweep_side(h, counts, pa, pb, cp, ci, sides, sorted_row, points, x, x0, v, x_int,
                    inverse_mass, radius, friction, normal, offset, plane_friction, pair_active,
                    plane_active, corrected, first, last, dt)  # fmt: skip


@njit(cache=True, nogil=True)
def sweep_serial(counts, pa, pb, cp, ci, sides, sorted_row, points, x, x0, v, x_int,
                 inverse_mass, radius, friction, normal, offset, plane_friction, pair_active,
                 plane_active, corrected, first, last, dt):  # fmt: skip
    """:func:`sweep_parallel` on one thread, side 0 then side 1: the same bits."""
    sweep_pairs(2, counts, pa, pb, x, x0, inverse_mass, radius, friction, pair_active,
                corrected, first)  # fmt: skip
    for h in range(2):
        _sweep_side(h, counts, pa, pb, cp, ci, sides, sorted_row, points, x, x0, v, x_int,
                    inverse_mass, radius, friction, normal, offset, plane_friction, pair_active,
                    plane_active, corrected, first, last, dt)  # fmt: skip


@njit(cache=True, nogil=True)
def _velocity_side(h, counts, pa, pb, cp, ci, x, x0, v, v0, v_int, inverse_mass, radius,
                   restitution, friction, threshold, normal, offset, plane_restitution,
                   plane_friction, pair_active, plane_active, pair_jn, pair_jt, plane_jn,
                   plane_jt, first, stats):  # fmt: skip
    d_pairs, n_pairs = velocity_pairs(h, counts, pa, pb, x, x0, v, v0, v_int,
                                      inverse_mass, radius, restitution, friction, threshold,
                                      pair_active, pair_jn, pair_jt, first)  # fmt: skip
    d_planes, n_planes = velocity_planes(h, counts[h, 3], cp, ci, x, v, v0, v_int, radius,
                                         normal, offset, plane_restitution, plane_friction,
                                         threshold, plane_active, plane_jn, plane_jt,
                                         first)  # fmt: skip
    stats[h, 0] = d_pairs
    stats[h, 1] = d_planes
    stats[h, 2] = n_pairs
    stats[h, 3] = n_planes


@njit(cache=True, nogil=True, parallel=True)
def velocity_parallel(counts, pa, pb, cp, ci, x, x0, v, v0, v_int, inverse_mass, radius,
                      restitution, friction, threshold, normal, offset, plane_restitution,
                      plane_friction, pair_active, plane_active, pair_jn, pair_jt, plane_jn,
                      plane_jt, first, stats):  # fmt: skip
    """One velocity pass of the contacts: crossing pairs, then the sides on two threads.

    stats: float64 (3, 4) gets per side (row 2: the crossing pairs) the deepest penetration (m)
    of pairs and of planes, and the number of active pair and plane contacts.
    """
    stats[2, 0], stats[2, 2] = velocity_pairs(2, counts, pa, pb, x, x0, v, v0, v_int,
                                              inverse_mass, radius, restitution, friction,
                                              threshold, pair_active, pair_jn, pair_jt,
                                              first)  # fmt: skip
    for h in prange(2):
        _velocity_side(h, counts, pa, pb, cp, ci, x, x0, v, v0, v_int, inverse_mass, radius,
                       restitution, friction, threshold, normal, offset, plane_restitution,
                       plane_friction, pair_active, plane_active, pair_jn, pair_jt, plane_jn,
                       plane_jt, first, stats)  # fmt: skip


@njit(cache=True, nogil=True)
def velocity_serial(counts, pa, pb, cp, ci, x, x0, v, v0, v_int, inverse_mass, radius,
                    restitution, friction, threshold, normal, offset, plane_restitution,
                    plane_friction, pair_active, plane_active, pair_jn, pair_jt, plane_jn,
                    plane_jt, first, stats):  # fmt: skip
    """:func:`velocity_parallel` on one thread, side 0 then side 1: the same bits."""
    stats[2, 0], stats[2, 2] = velocity_pairs(2, counts, pa, pb, x, x0, v, v0, v_int,
                                              inverse_mass, radius, restitution, friction,
                                              threshold, pair_active, pair_jn, pair_jt,
                                              first)  # fmt: skip
    for h in range(2):
        _velocity_side(h, counts, pa, pb, cp, ci, x, x0, v, v0, v_int, inverse_mass, radius,
                       restitution, friction, threshold, normal, offset, plane_restitution,
                       plane_friction, pair_active, plane_active, pair_jn, pair_jt, plane_jn,
                       plane_jt, first, stats)  # fmt: skip
