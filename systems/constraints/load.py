"""Load every solver kernel (both ways of running the sides) on a small scene: two spheres on a
plane, a rod and a cable joined at a particle (a component), and a rod alone to a point."""

from __future__ import annotations

import numpy as np

from motes.systems.constraints.solver import Bonds, Planes, Scratch, solve


def load_kernels() -> None:
    """Compile (or load from numba's cache) every kernel of :func:`solve` now."""
    x = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.149], [0.1, 0.0, 0.149], [0.0, 1.0, 1.0]])
    v = np.zeros((4, 3))
    planes = Planes(np.array([[0.0, 0.0, 1.0]]), np.zeros(1), np.full(1, 0.5), np.full(1, 0.5))
    bonds = Bonds(
        np.array([0, 1, 3]), np.array([1, 2, -1]), np.array([[0.0, 0.0, 0.0]] * 2 + [[0, 1, 2]]),
        np.array([0.1, 0.1, 1.1]), np.array([False, True, False]), np.array([0.0, 0.5, 0.0]),
    )  # fmt: skip
    order = np.arange(4, dtype=np.int64)
    radius = np.array([0.05, 0.05, 0.0, 0.0])
    for threads in (False, True):
        solve(
            x.copy(), v.copy(), x.copy(), v.copy(), np.ones(4), radius, order, planes, bonds,
            (0.5, 0.5, 0.0, 1), 1e-3, Scratch(), threads,
        )  # fmt: skip
