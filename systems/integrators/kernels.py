"""Fused per-particle update loops shared by the integrators (C-contiguous float64 (N, 3) arrays,
in place).

The loops that write the final state also check it: they return (row, 0) for the first position,
(row, 1) for the first velocity that is non-finite or beyond ``limit`` (float32's largest value,
so the recording can hold it), or (-1, -1). That saves the blow-up guard a pass over the state.

The loops run over the 3N flat components with the inverse mass repeated per component
(``inverse_mass_xyz``, (N, 3), 1/kg, :attr:`motes.ecs.columns.Columns.inverse_mass_xyz`) and
fold the check into one and-reduction; only when it fails is the state scanned again for the
first bad row. That way LLVM vectorizes them, which a row loop with a branchy first-bad-row
check prevents (docs/speed.md). Each component sees the same operations in the same order as
in the row loop, so the results are bit-identical to it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from motes.components.fields import FLOAT32_MAX

STATE_LIMIT = FLOAT32_MAX
"""The largest magnitude of a position or velocity a run goes on with (what a recording holds)."""


@njit(cache=True, nogil=True)
def first_bad(position, velocity, limit, start, stop):
    """The first row in [start, stop) with a value that is non-finite (NaN too) or beyond
    ``limit``: (row, 0) if its position is bad, else (row, 1) for its velocity; (-1, -1) for none.

    The one definition of "first bad": the integrators' checks and the blow-up guard use it.
    """
    for i in range(start, stop):
        for k in range(3):
            if not abs(position[i, k]) <= limit:
                return i, 0
        for k in range(3):
            if not abs(velocity[i, k]) <= limit:
                return i, 1
    return -1, -1


@njit(cache=True, nogil=True)
def kick_drift_rows(
    position, velocity, inverse_mass_xyz, force, kick_dt, drift_dt, limit, start, stop
):
    """Rows [start, stop): v += (f / m) kick_dt, then p += v drift_dt with the new v; checked.

    With kick_dt = drift_dt = dt, one semi-implicit Euler step; with kick_dt = dt / 2, the first
    half of a velocity Verlet step.
    """
    size = 3 * position.shape[0]  # not -1: a wrong-sized array raises rather than is overrun
    p, v = position.reshape(size), velocity.reshape(size)
    w, f = inverse_mass_xyz.reshape(size), force.reshape(size)
    ok = True
    for m in range(np.uint64(3 * start), np.uint64(3 * stop)):  # unsigned: no wraparound check
        new_v = v[m] + w[m] * kick_dt * f[m]
        v[m] = new_v
        new_p = p[m] + new_v * drift_dt
        p[m] = new_p
        ok &= (abs(new_p) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, start, stop)


@njit(cache=True, nogil=True)
def kick_checked_rows(velocity, inverse_mass_xyz, force, dt, position, limit, start, stop):
    """Rows [start, stop): v += (f / m) dt, then check the state (positions unchanged)."""
    size = 3 * position.shape[0]  # not -1: a wrong-sized array raises rather than is overrun
    p, v = position.reshape(size), velocity.reshape(size)
    w, f = inverse_mass_xyz.reshape(size), force.reshape(size)
    ok = True
    for m in range(np.uint64(3 * start), np.uint64(3 * stop)):
        new_v = v[m] + w[m] * dt * f[m]
        v[m] = new_v
        ok &= (abs(p[m]) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, start, stop)


@njit(cache=True, nogil=True)
def drift_kick_rows(position, velocity, inverse_mass_xyz, force, dt, limit, start, stop):
    """Rows [start, stop): p += v dt with the old v, then v += (f / m) dt (explicit Euler)."""
    size = 3 * position.shape[0]  # not -1: a wrong-sized array raises rather than is overrun
    p, v = position.reshape(size), velocity.reshape(size)
    w, f = inverse_mass_xyz.reshape(size), force.reshape(size)
    ok = True
    for m in range(np.uint64(3 * start), np.uint64(3 * stop)):
        new_p = p[m] + v[m] * dt
        p[m] = new_p
        new_v = v[m] + w[m] * dt * f[m]
        v[m] = new_v
        ok &= (abs(new_p) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, start, stop)


@njit(cache=True, nogil=True)
def apply_increment(position, velocity, dp, dv, limit):
    """y0 += (dp, dv), each float64 (N, 3): Runge-Kutta's last stage; checked."""
    size = 3 * position.shape[0]
    p, v, dp, dv = (
        position.reshape(size),
        velocity.reshape(size),
        dp.reshape(size),
        dv.reshape(size),
    )
    ok = True
    for m in range(p.shape[0]):
        new_p = p[m] + dp[m]
        new_v = v[m] + dv[m]
        p[m] = new_p
        v[m] = new_v
        ok &= (abs(new_p) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(position, velocity, limit, 0, position.shape[0])


# Each update comes serial and in row halves (see motes.ecs.parallel); rows are independent, so both
# give the same bits, and the halves report the first half's bad row if it has one.


@njit(cache=True, nogil=True)
def kick_drift(position, velocity, inverse_mass_xyz, force, kick_dt, drift_dt, limit):
    """:func:`kick_drift_rows` over all rows."""
    n = position.shape[0]
    return kick_drift_rows(
        position, velocity, inverse_mass_xyz, force, kick_dt, drift_dt, limit, 0, n
    )


@njit(cache=True, nogil=True, parallel=True)
def kick_drift_parallel(position, velocity, inverse_mass_xyz, force, kick_dt, drift_dt, limit):
    """:func:`kick_drift` with each half of the rows on a thread of its own."""
    n, w = position.shape[0], inverse_mass_xyz
    same_sizes(position, velocity, w, force)  # raising inside the threads would not propagate
    found = np.full((2, 2), -1, dtype=np.int64)
    for half in prange(2):
        start, stop = half * n // 2, (half + 1) * n // 2
        row, kind = kick_drift_rows(
            position, velocity, w, force, kick_dt, drift_dt, limit, start, stop
        )
        found[half, 0], found[half, 1] = row, kind
    return first_found(found)


@njit(cache=True, nogil=True)
def kick_checked(velocity, inverse_mass_xyz, force, dt, position, limit):
    """:func:`kick_checked_rows` over all rows."""
    n = position.shape[0]
    return kick_checked_rows(velocity, inverse_mass_xyz, force, dt, position, limit, 0, n)


@njit(cache=True, nogil=True, parallel=True)
def kick_checked_parallel(velocity, inverse_mass_xyz, force, dt, position, limit):
    """:func:`kick_checked` with each half of the rows on a thread of its own."""
    n, w = position.shape[0], inverse_mass_xyz
    same_sizes(position, velocity, w, force)  # raising inside the threads would not propagate
    found = np.full((2, 2), -1, dtype=np.int64)
    for half in prange(2):
        start, stop = half * n // 2, (half + 1) * n // 2
        row, kind = kick_checked_rows(velocity, w, force, dt, position, limit, start, stop)
        found[half, 0], found[half, 1] = row, kind
    return first_found(found)


@njit(cache=True, nogil=True)
def drift_kick(position, velocity, inverse_mass_xyz, force, dt, limit):
    """:func:`drift_kick_rows` over all rows."""
    n = position.shape[0]
    return drift_kick_rows(position, velocity, inverse_mass_xyz, force, dt, limit, 0, n)


@njit(cache=True, nogil=True, parallel=True)
def drift_kick_parallel(position, velocity, inverse_mass_xyz, force, dt, limit):
    """:func:`drift_kick` with each half of the rows on a thread of its own."""
    n, w = position.shape[0], inverse_mass_xyz
    same_sizes(position, velocity, w, force)  # raising inside the threads would not propagate
    found = np.full((2, 2), -1, dtype=np.int64)
    for half in prange(2):
        start, stop = half * n // 2, (half + 1) * n // 2
        row, kind = drift_kick_rows(position, velocity, w, force, dt, limit, start, stop)
        found[half, 0], found[half, 1] = row, kind
    return first_found(found)


@njit(cache=True, nogil=True)
def same_sizes(position, velocity, inverse_mass_xyz, force):
    """Raise ValueError unless all four arrays hold 3 N values, N = position's rows."""
    size = 3 * position.shape[0]
    if velocity.size != size or inverse_mass_xyz.size != size or force.size != size:
        raise ValueError("array sizes differ: every array must be (N, 3)")


@njit(cache=True, nogil=True)
def first_found(found):
    """The first half's (row, kind) if it found a bad value, else the second's; found (2, 2)."""
    first = 0 if found[0, 0] >= 0 else 1
    return found[first, 0], found[first, 1]


def load_each(*kernels) -> None:
    """Call each update kernel once on empty (0, 3) arrays, loading it from numba's cache now."""
    empty = np.zeros((0, 3))
    for kernel in kernels:
        if kernel is kick_checked or kernel is kick_checked_parallel:
            kernel(empty, empty, empty, 0.0, empty, STATE_LIMIT)
        elif kernel is kick_drift or kernel is kick_drift_parallel:
            kernel(empty, empty, empty, empty, 0.0, 0.0, STATE_LIMIT)
        else:
            kernel(empty, empty, empty, empty, 0.0, STATE_LIMIT)
