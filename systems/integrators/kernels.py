"""Fused per-particle update loops shared by the integrators (float64 (N, 3) arrays, in place).

The loops that write the final state also check it: they return (row, 0) for the first position,
(row, 1) for the first velocity that is non-finite or beyond ``limit`` (float32's largest value,
so the recording can hold it), or (-1, -1). That saves the blow-up guard a pass over the state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

STATE_LIMIT = float(np.finfo(np.float32).max)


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
    bad_row, bad_kind = -1, -1
    for i in range(position.shape[0]):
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
