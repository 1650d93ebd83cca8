"""Conservation laws: Newton's third law for internal forces, determinism of whole runs."""

from __future__ import annotations

import numpy as np
import pytest

from components import Gravitating, Mass, Position, Velocity
from ecs import World
from tests.helpers import INTEGRATOR_ORDERS


def free_network(integrator: str, seed: int = 1) -> World:
    """Random masses on a random spring network plus pairwise gravity, no external force."""
    rng = np.random.default_rng(seed)
    world = World(gravity=(0, 0, 0), integrator=integrator, gravitational_constant=0.05)
    ids = [
        world.spawn(
            Position(rng.normal(size=3)), Velocity(rng.normal(size=3)), Mass(rng.uniform(0.5, 2)),
            Gravitating(),
        )
        for _ in range(8)
    ]  # fmt: skip
    for _ in range(12):
        a, b = rng.choice(len(ids), size=2, replace=False)
        world.connect(ids[a], ids[b], stiffness=rng.uniform(1, 20), rest_length=rng.uniform(0, 1))
    return world


def momentum(world: World) -> np.ndarray:
    return (world.columns.mass[:, None] * world.velocities).sum(axis=0)


@pytest.mark.parametrize("integrator", INTEGRATOR_ORDERS)
def test_internal_forces_conserve_momentum(integrator):
    world = free_network(integrator)
    p0 = momentum(world)
    scale = np.abs(world.columns.mass[:, None] * world.velocities).sum()
    world.run(500, 0.002)
    assert np.abs(momentum(world) - p0).max() < 1e-13 * scale * 500


@pytest.mark.parametrize("integrator", INTEGRATOR_ORDERS)
def test_centre_of_mass_moves_on_a_straight_line(integrator):
    world = free_network(integrator)
    mass = world.columns.mass
    total = mass.sum()
    com0 = (mass[:, None] * world.positions).sum(axis=0) / total
    v_com = momentum(world) / total
    dt, steps = 0.002, 500
    world.run(steps, dt)
    com = (mass[:, None] * world.positions).sum(axis=0) / total
    assert np.abs(com - (com0 + v_com * dt * steps)).max() < 1e-11


def test_same_world_twice_is_bit_identical():
    runs = []
    for _ in range(2):
        world = free_network("rk4")
        world.run(300, 0.002)
        runs.append(world.positions.copy())
    assert np.array_equal(runs[0], runs[1])
