"""Load every solver kernel (both ways of running the sides) on a two-particle scene."""

from __future__ import annotations

import numpy as np

from motes.systems.constraints.solver import Links, Planes, Scratch, solve


def load_kernels() -> None:
    """Compile (or load from numba's cache) every kernel of :func:`solve` now."""
    x = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.149]])
    v = np.zeros((2, 3))
    planes = Planes(np.array([[0.0, 0.0, 1.0]]), np.zeros(1), np.full(1, 0.5), np.full(1, 0.5))
    links = Links(
        np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64), np.zeros((1, 3)), np.full(1, 0.1),
        np.ones(1, dtype=np.bool_), np.zeros(1),
    )  # fmt: skip
    order = np.arange(2, dtype=np.int64)
    for threads in (False, True):
        solve(
            x.copy(), v.copy(), x.copy(), v.copy(), np.ones(2), np.full(2, 0.05), order, planes,
            links, (0.5, 0.5, 0.0, 1), 1e-3, Scratch(), threads,
        )  # fmt: skip
