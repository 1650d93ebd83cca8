"""The numpy struct-of-arrays baseline: the same physics as motes, written directly on arrays.

One float64 (N, 3) array per quantity, no entities. Per step: clear the forces, add the spring
forces (gathered per spring, scattered back with one ``np.bincount`` over both ends), pairwise
gravity (a blocked, vectorised O(N^2) sum), the weights m g, then a semi-implicit Euler step
v += (f / m) dt, p += v dt. Units: m, m/s, kg, N, s.
"""

from __future__ import annotations

import numpy as np
from scenes import Scene

BLOCK_ROWS = 256
"""Rows of the pairwise-gravity interaction matrix computed at once (bounds scratch memory)."""


class NumpyRunner:
    """A :class:`~scenes.Scene` on plain numpy arrays (struct of arrays)."""

    name = "numpy"

    def __init__(self, scene: Scene, block_rows: int = BLOCK_ROWS) -> None:
        self.scene = scene
        n = scene.count
        self.position = scene.position.copy()
        self.velocity = scene.velocity.copy()
        self.force = np.zeros((n, 3))
        self.inverse_mass = scene.inverse_mass
        self.weight = scene.weight
        self.has_weight = bool(np.any(self.weight != 0.0))
        # Springs: both ends' flattened (row * 3 + axis) indices, for one bincount per step.
        self.end_a = scene.spring_a
        self.end_b = scene.spring_b
        self.stiffness = scene.stiffness
        self.rest_length = scene.rest_length
        ends = np.concatenate([self.end_a, self.end_b])
        self.flat_ends = (ends[:, None] * 3 + np.arange(3)[None, :]).ravel()
        # Pairwise gravity: G m_i per row, scratch blocks of (block_rows, N).
        self.gravitating = scene.gravitating and n > 1
        if self.gravitating:
            self.mass = scene.mass.copy()
            self.g_mass = scene.gravitational_constant * self.mass
            self.softening2 = scene.softening**2
            self.block_rows = min(block_rows, n)
            shape = (self.block_rows, n)
            self._scratch = [np.empty(shape) for _ in range(5)]

    def reset(self) -> None:
        """Back to the scene's initial state (positions m, velocities m/s)."""
        np.copyto(self.position, self.scene.position)
        np.copyto(self.velocity, self.scene.velocity)

    def forces(self) -> np.ndarray:
        """The total force at the current state, float64 (N, 3), N (written into ``self.force``)."""
        force = self.force
        force.fill(0.0)
        if self.gravitating:
            self._add_pairwise_gravity(force)
        if self.end_a.size:
            self._add_springs(force)
        if self.has_weight:
            force += self.weight
        return force

    def _add_springs(self, force: np.ndarray) -> None:
        p = self.position
        d = p[self.end_a] - p[self.end_b]
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        tension = -self.stiffness * (length - self.rest_length)
        scale = np.divide(tension, length, out=np.zeros_like(length), where=length > 0.0)
        on_a = d * scale[:, None]
        weights = np.concatenate([on_a, -on_a]).ravel()
        force += np.bincount(self.flat_ends, weights, minlength=force.size).reshape(force.shape)

    def _add_pairwise_gravity(self, force: np.ndarray) -> None:
        p = self.position
        x, y, z = (np.ascontiguousarray(p[:, k]) for k in range(3))
        m = self.mass
        n = p.shape[0]
        for start in range(0, n, self.block_rows):
            stop = min(start + self.block_rows, n)
            rows = stop - start
            dx, dy, dz, r2, s = (a[:rows] for a in self._scratch)
            np.subtract(x[start:stop, None], x[None, :], out=dx)
            np.subtract(y[start:stop, None], y[None, :], out=dy)
            np.subtract(z[start:stop, None], z[None, :], out=dz)
            np.multiply(dx, dx, out=r2)
            r2 += dy * dy
            r2 += dz * dz
            r2 += self.softening2
            # s = G m_i m_j / (r2 sqrt r2); a coincident pair without softening (r2 = 0) keeps
            # s = sqrt(0) * 0 = 0: it exerts nothing, as in motes.
            np.sqrt(r2, out=s)
            s *= r2
            np.divide(self.g_mass[start:stop, None] * m[None, :], s, out=s, where=r2 > 0.0)
            force[start:stop, 0] -= np.einsum("ij,ij->i", s, dx)
            force[start:stop, 1] -= np.einsum("ij,ij->i", s, dy)
            force[start:stop, 2] -= np.einsum("ij,ij->i", s, dz)

    def step(self, dt: float) -> None:
        """One semi-implicit Euler step of ``dt`` seconds: v += (f / m) dt, then p += v dt."""
        force = self.forces()
        self.velocity += (self.inverse_mass * dt)[:, None] * force
        self.position += self.velocity * dt

    def run(self, steps: int, dt: float) -> None:
        """Take ``steps`` steps of ``dt`` seconds."""
        for _ in range(steps):
            self.step(dt)

    def positions(self) -> np.ndarray:
        """A copy of the positions, float64 (N, 3), m."""
        return self.position.copy()

    def close(self) -> None:
        """Nothing to release."""


def build(scene: Scene) -> NumpyRunner:
    """The numpy baseline for ``scene``."""
    return NumpyRunner(scene)
