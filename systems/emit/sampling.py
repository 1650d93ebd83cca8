"""Random directions and speeds for emitters, from a counter-based generator.

A generator is keyed by (seed, emitter entity) and counted by (step, stream), so the draws of a
step depend on nothing but the scene and the step: a run is reproducible bit for bit, and a
restart from any recorded frame draws what the unbroken run drew.
"""

from __future__ import annotations

import functools

import numpy as np

EMISSION, PAYLOAD = 0, 1
"""Streams: the new sparks of a step, and the children of the sparks that expired in it."""


def generator(seed: int, emitter: int, frame: int, stream: int) -> np.random.Generator:
    """Philox keyed by (seed, emitter); its counter's low word counts the draws, the next two
    hold the step and the stream, so no two (step, stream) pairs share a draw."""
    key = np.array([seed, emitter], dtype=np.int64).view(np.uint64)
    counter = np.array([0, frame, stream, 0], dtype=np.uint64)
    return np.random.Generator(np.random.Philox(key=key, counter=counter))


def cone_directions(
    rng: np.random.Generator, count: int, axis: np.ndarray, spread: float
) -> np.ndarray:
    """``count`` unit vectors, float64 (count, 3), uniform over the spherical cap of half-angle
    ``spread`` (rad) around the unit vector ``axis``: cos(theta) uniform in [cos spread, 1]."""
    cos_t = 1.0 - rng.random(count) * (1.0 - np.cos(spread))
    phi = 2.0 * np.pi * rng.random(count)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    e1, e2 = _basis(axis)
    local_x, local_y = sin_t * np.cos(phi), sin_t * np.sin(phi)
    return local_x[:, None] * e1 + local_y[:, None] * e2 + cos_t[:, None] * axis


def sphere_directions(rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` unit vectors uniform on the sphere, float64 (count, 3)."""
    return cone_directions(rng, count, np.array([0.0, 0.0, 1.0]), np.pi)


def speeds(rng: np.random.Generator, count: int, low: float, high: float) -> np.ndarray:
    """``count`` speeds uniform in [low, high] m/s (all ``low`` when they are equal)."""
    return low + (high - low) * rng.random(count)


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that make a right-handed orthonormal basis with ``axis``."""
    x, y, z = axis.tolist()
    return _basis_of(x, y, z)


@functools.lru_cache(maxsize=256)
def _basis_of(x: float, y: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    # Cached: an emitter's direction rarely changes, and np.cross costs more than the draws.
    axis = np.array([x, y, z])
    helper = np.array([0.0, 0.0, 1.0]) if abs(z) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    e1.flags.writeable = e2.flags.writeable = False
    return e1, e2
