"""The solver's Scratch carries nothing a result depends on: one Scratch reused across steps
gives the bits of a new Scratch every step, also when a radius changes or the grid's layout
does."""

from __future__ import annotations

import numpy as np

from motes.systems.constraints import solver
from motes.systems.constraints.solver import Scratch

DT = 1 / 240


def same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    for step, (x, y) in enumerate(zip(a, b, strict=True)):
        assert np.array_equal(x, y), f"step {step} differs"


def solve_steps(x, v, radius, inverse_mass, scratch_for, steps=12):
    """Free flight plus the solver on plain arrays, a Scratch per step from ``scratch_for``."""
    order = np.arange(x.shape[0], dtype=np.int64)
    planes = solver.Planes(np.array([[0.0, 0.0, 1.0]]), np.zeros(1), np.zeros(1), np.full(1, 0.5))
    out = []
    for k in range(steps):
        x0, v0 = x.copy(), v.copy()
        v = v + DT * np.array([0.0, 0.0, -9.807])
        x = x + DT * v
        r = radius(k)
        solver.solve(
            x0, v0, x, v, inverse_mass, r, order, planes, solver.no_bonds(), (0.2, 0.3, 0.0, 1),
            DT, scratch_for(k),
        )  # fmt: skip
        out.append(np.concatenate([x, v]))
    return out


def test_a_reused_scratch_gives_a_new_scratchs_bits_through_a_radius_edit_and_an_escape():
    # Same rows between calls, but a radius changes (step 5) and a particle leaves the pile's
    # box upwards (the layout changes): one Scratch gives the bits of a new Scratch each step.
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.3, 0.3, (400, 2)), rng.uniform(0.05, 0.6, 400)])
    v = rng.normal(0.0, 0.3, x.shape)
    v[7] = (0.0, 0.0, 40.0)
    inverse_mass = np.ones(400)
    inverse_mass[:5] = 0.0  # immovable spheres among them

    def radius(k):
        r = np.full(400, 0.04)
        if k >= 5:
            r[11] = 0.05
        return r

    kept = Scratch()
    reused = solve_steps(x, v, radius, inverse_mass, lambda k: kept)
    fresh = solve_steps(x, v, radius, inverse_mass, lambda k: Scratch())
    same(reused, fresh)
