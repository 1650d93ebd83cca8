"""Fused per-particle update loops shared by the integrators (float64 (N, 3) arrays, in place).

The loops that write the final state also check it: they return (row, 0) for the first position,
(row, 1) for the first velocity that is non-finite or beyond ``limit`` (float32's largest value,
so the recording can hold it), or (-1, -1). That saves the blow-up guard a pass over the state.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

STATE_LIMIT = float(np.finfo(np.float32).max)
PARALLEL_MIN_PARTICLES = 50_000
"""From this many particles the two-halves update pays within a whole step (measured: 100,000
free particles, 545 -> 495 us a step; at 10,000 the extra parallel region costs more)."""


@njit(cache=True, nogil=True)
def kick(velocity, inverse_mass, force, dt):
    """v += (f / m) dt."""
    for i in range(velocity.shape[0]):
        w = inverse_mass[i] * dt
        for k in range(3):
            velocity[i, k] += w * force[i, k]


@njit(cache=True, nogil=True)
def drift(position, velocity, dt):
    """p += v dt."""
    for i in range(position.shape[0]):
        for k in range(3):
            position[i, k] += velocity[i, k] * dt


@njit(cache=True, nogil=True)
def kick_checked(velocity, inverse_mass, force, dt, position, limit):
    """v += (f / m) dt, then check the state (see the module docstring)."""
    bad_row, bad_kind = -1, -1
    for i in range(velocity.shape[0]):
        w = inverse_mass[i] * dt
        for k in range(3):
            v = velocity[i, k] + w * force[i, k]
            velocity[i, k] = v
            if bad_row < 0:
                if not abs(position[i, k]) <= limit:
                    bad_row, bad_kind = i, 0
                elif not abs(v) <= limit:
                    bad_row, bad_kind = i, 1
    return bad_row, bad_kind


@njit(cache=True, nogil=True)
def kick_drift(position, velocity, inverse_mass, force, dt, limit):
    """v += (f / m) dt, then p += v dt with the new v: one semi-implicit Euler step; checked."""
    return kick_drift_rows(position, velocity, inverse_mass, force, dt, limit, 0, position.shape[0])


@njit(cache=True, nogil=True, parallel=True)
def kick_drift_halves(position, velocity, inverse_mass, force, dt, limit):
    """:func:`kick_drift` with each half of the rows on a thread of its own.

    Rows are independent, so the result is bit-identical to the serial loop's; the first bad
    row is the first half's if it has one.
    """
    n = position.shape[0]
    found = np.full((2, 2), -1, dtype=np.int64)
    for half in prange(2):
        row, kind = kick_drift_rows(
            position, velocity, inverse_mass, force, dt, limit, half * n // 2, (half + 1) * n // 2
        )
        found[half, 0] = row
        found[half, 1] = kind
    first = 0 if found[0, 0] >= 0 else 1
    return found[first, 0], found[first, 1]


@njit(cache=True, nogil=True)
def kick_drift_rows(position, velocity, inverse_mass, force, dt, limit, start, stop):
    """One semi-implicit Euler step of rows [start, stop); (row, kind) of the first bad value."""
    bad_row, bad_kind = -1, -1
    for i in range(start, stop):
        w = inverse_mass[i] * dt
        for k in range(3):
            v = velocity[i, k] + w * force[i, k]
            velocity[i, k] = v
            p = position[i, k] + v * dt
            position[i, k] = p
            if bad_row < 0:
                if not abs(p) <= limit:
                    bad_row, bad_kind = i, 0
                elif not abs(v) <= limit:
                    bad_row, bad_kind = i, 1
    return bad_row, bad_kind


@njit(cache=True, nogil=True)
def drift_kick(position, velocity, inverse_mass, force, dt, limit):
    """p += v dt with the old v, then v += (f / m) dt: one explicit Euler step; checked."""
    bad_row, bad_kind = -1, -1
    for i in range(position.shape[0]):
        w = inverse_mass[i] * dt
        for k in range(3):
            p = position[i, k] + velocity[i, k] * dt
            position[i, k] = p
            v = velocity[i, k] + w * force[i, k]
            velocity[i, k] = v
            if bad_row < 0:
                if not abs(p) <= limit:
                    bad_row, bad_kind = i, 0
                elif not abs(v) <= limit:
                    bad_row, bad_kind = i, 1
    return bad_row, bad_kind
