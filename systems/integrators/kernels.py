"""Fused per-particle update loops shared by the integrators (float64 (N, 3) arrays, in place).

The loops that write the final state also check it: they return (row, 0) for the first position,
(row, 1) for the first velocity that is non-finite or beyond ``limit`` (float32's largest value,
so the recording can hold it), or (-1, -1). That saves the blow-up guard a pass over the state.

The loops run over the 3N flat components with the inverse mass repeated per component
(``inverse_mass_xyz``, (N, 3), 1/kg, :attr:`ecs.storage.Columns.inverse_mass_xyz`) and fold the
check into one and-reduction; only when it fails is the state scanned again for the first bad
row. That way LLVM vectorizes them: a row loop with a branchy first-bad-row check ran 3x slower
(10,000 particles: 44 -> 13 us an update). Each component sees the same operations in the same
order as in the row loop, so the results are bit-identical to it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

STATE_LIMIT = float(np.finfo(np.float32).max)


@njit(cache=True, nogil=True)
def first_bad(position, velocity, limit, start, stop):
    """(row, 0) for the first position, (row, 1) for the first velocity in rows [start, stop)
    that is non-finite or beyond ``limit``, scanning row by row, x to z; (-1, -1) for none."""
    for i in range(start, stop):
        for k in range(3):
            if not abs(position[i, k]) <= limit:
                return i, 0
            if not abs(velocity[i, k]) <= limit:
                return i, 1
    return -1, -1


@njit(cache=True, nogil=True)
def kick(velocity, inverse_mass_xyz, force, dt):
    """v += (f / m) dt."""
    v, w, f = velocity.reshape(-1), inverse_mass_xyz.reshape(-1), force.reshape(-1)
    for m in range(v.shape[0]):
        v[m] += w[m] * dt * f[m]


@njit(cache=True, nogil=True)
def drift(position, velocity, dt):
    """p += v dt."""
    p, v = position.reshape(-1), velocity.reshape(-1)
    for m in range(p.shape[0]):
        p[m] += v[m] * dt


@njit(cache=True, nogil=True)
def kick_checked(velocity, inverse_mass_xyz, force, dt, position, limit):
    """v += (f / m) dt, then check the state (see the module docstring)."""
    p, v = position.reshape(-1), velocity.reshape(-1)
    w, f = inverse_mass_xyz.reshape(-1), force.reshape(-1)
    ok = True
    for m in range(v.shape[0]):
        new_v = v[m] + w[m] * dt * f[m]
        v[m] = new_v
        ok &= (abs(p[m]) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, 0, position.shape[0])


@njit(cache=True, nogil=True)
def kick_drift(position, velocity, inverse_mass_xyz, force, dt, limit):
    """v += (f / m) dt, then p += v dt with the new v: one semi-implicit Euler step; checked."""
    n = position.shape[0]
    return kick_drift_rows(position, velocity, inverse_mass_xyz, force, dt, limit, 0, n)


@njit(cache=True, nogil=True, parallel=True)
def kick_drift_halves(position, velocity, inverse_mass_xyz, force, dt, limit):
    """:func:`kick_drift` with each half of the rows on a thread of its own (see ecs.halves).

    Rows are independent, so the result is bit-identical to the serial loop's; the first bad
    row is the first half's if it has one.
    """
    n = position.shape[0]
    found = np.full((2, 2), -1, dtype=np.int64)
    for half in prange(2):
        start, stop = half * n // 2, (half + 1) * n // 2
        w = inverse_mass_xyz
        row, kind = kick_drift_rows(position, velocity, w, force, dt, limit, start, stop)
        found[half, 0] = row
        found[half, 1] = kind
    first = 0 if found[0, 0] >= 0 else 1
    return found[first, 0], found[first, 1]


@njit(cache=True, nogil=True)
def kick_drift_rows(position, velocity, inverse_mass_xyz, force, dt, limit, start, stop):
    """One semi-implicit Euler step of rows [start, stop); (row, kind) of the first bad value."""
    p, v = position.reshape(-1), velocity.reshape(-1)
    w, f = inverse_mass_xyz.reshape(-1), force.reshape(-1)
    ok = True
    for m in range(np.uint64(3 * start), np.uint64(3 * stop)):  # unsigned: no wraparound check
        new_v = v[m] + w[m] * dt * f[m]
        v[m] = new_v
        new_p = p[m] + new_v * dt
        p[m] = new_p
        ok &= (abs(new_p) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, start, stop)


@njit(cache=True, nogil=True)
def drift_kick(position, velocity, inverse_mass_xyz, force, dt, limit):
    """p += v dt with the old v, then v += (f / m) dt: one explicit Euler step; checked."""
    p, v = position.reshape(-1), velocity.reshape(-1)
    w, f = inverse_mass_xyz.reshape(-1), force.reshape(-1)
    ok = True
    for m in range(p.shape[0]):
        new_p = p[m] + v[m] * dt
        p[m] = new_p
        new_v = v[m] + w[m] * dt * f[m]
        v[m] = new_v
        ok &= (abs(new_p) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, 0, position.shape[0])
