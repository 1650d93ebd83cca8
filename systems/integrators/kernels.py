"""Fused per-particle update loops shared by the integrators (float64 (N, 3) arrays, in place)."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def kick(velocity, inverse_mass, force, dt):
    """v += (f / m) dt."""
    for i in range(velocity.shape[0]):
        w = inverse_mass[i] * dt
        for k in range(3):
            velocity[i, k] += w * force[i, k]


@njit(cache=True)
def drift(position, velocity, dt):
    """p += v dt."""
    for i in range(position.shape[0]):
        for k in range(3):
            position[i, k] += velocity[i, k] * dt


@njit(cache=True)
def kick_drift(position, velocity, inverse_mass, force, dt):
    """v += (f / m) dt, then p += v dt (with the new v): one semi-implicit Euler step."""
    for i in range(position.shape[0]):
        w = inverse_mass[i] * dt
        for k in range(3):
            v = velocity[i, k] + w * force[i, k]
            velocity[i, k] = v
            position[i, k] += v * dt


@njit(cache=True)
def drift_kick(position, velocity, inverse_mass, force, dt):
    """p += v dt (with the old v), then v += (f / m) dt: one explicit Euler step."""
    for i in range(position.shape[0]):
        w = inverse_mass[i] * dt
        for k in range(3):
            position[i, k] += velocity[i, k] * dt
            velocity[i, k] += w * force[i, k]
