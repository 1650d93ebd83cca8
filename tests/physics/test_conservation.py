"""Conservation laws: Newton's third law for internal forces, determinism of whole runs."""

from __future__ import annotations

import numpy as np
import pytest

from motes.components import Gravitating, Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.registry import integrator_class

EXPLICIT = ("explicit-euler", "semi-implicit-euler", "velocity-verlet", "rk4")
INTEGRATOR_ORDERS = {name: integrator_class(name).convergence_order for name in EXPLICIT}
"""The explicit fixed-step integrators these tests cover, and their orders of convergence."""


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
    return (world.view.columns.mass[:, None] * world.velocities).sum(axis=0)


@pytest.mark.parametrize("integrator", INTEGRATOR_ORDERS)
def test_internal_forces_conserve_momentum(integrator):
    world = free_network(integrator)
    p0 = momentum(world)
    scale = np.abs(world.view.columns.mass[:, None] * world.velocities).sum()
    world.run(500, 0.002)
    assert np.abs(momentum(world) - p0).max() < 1e-13 * scale * 500


@pytest.mark.parametrize("integrator", INTEGRATOR_ORDERS)
def test_centre_of_mass_moves_on_a_straight_line(integrator):
    world = free_network(integrator)
    mass = world.view.columns.mass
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


@pytest.mark.slow
def test_parallel_spring_sum_is_bit_identical_to_the_serial_one_for_any_thread_count(big_cloth):
    """The two-pass sum (every spring's term, then each row gathers its own in id order) gives
    each particle the serial loop's additions in the serial loop's order: the same bits on one
    thread, on two, and serially."""
    import numba

    from motes.systems.forces import springs

    threads = numba.get_num_threads()
    runs = []
    try:
        for count in (1, threads):
            numba.set_num_threads(count)
            world = big_cloth()
            world.schedule  # noqa: B018  (builds the model)
            if world.view.evaluator.governor is not None:
                world.view.evaluator.governor.pin(True)  # the two-pass path
            world.run(100, 1 / 600)
            runs.append(world.positions.copy())
        serial = big_cloth()
        serial.schedule  # noqa: B018
        if serial.view.evaluator.governor is not None:
            serial.view.evaluator.governor.pin(False)  # the serial loop
        serial.run(100, 1 / 600)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(runs[0], runs[1])
    assert np.array_equal(serial.positions, runs[0])
    assert springs.PARALLEL_MIN_SPRINGS <= 9660


def test_parallel_update_is_bit_identical_for_any_thread_count():
    import numba

    from motes.ecs.parallel import PARALLEL_MIN_PARTICLES

    rng = np.random.default_rng(3)
    count = PARALLEL_MIN_PARTICLES + 1000
    start, speed = rng.normal(size=(count, 3)), rng.normal(size=(count, 3))
    threads, runs = numba.get_num_threads(), []
    try:
        for used in (1, threads):
            numba.set_num_threads(used)
            world = World()
            for p, v in zip(start, speed, strict=True):
                world.spawn(Position(p), Velocity(v), Mass(1.0))
            world.run(20, 1 / 600)
            runs.append(world.positions.copy())
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(runs[0], runs[1])
    t = 20 / 600  # and it is the right answer: semi-implicit Euler under constant gravity
    expected_z = start[:, 2] + speed[:, 2] * t - 9.807 * (1 / 600) ** 2 * 20 * 21 / 2
    assert np.abs(runs[0][:, 2] - expected_z).max() < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize(
    "integrator", ["explicit-euler", "velocity-verlet", "rk4", "forest-ruth", "pefrl", "dopri5"]
)
def test_every_integrator_in_row_halves_matches_its_serial_path_bit_for_bit(integrator, big_cloth):
    """The halves (motes.ecs.parallel) change where rows are computed, never what: one thread, two
    threads and the serial loops give the same bits."""
    import numba

    from motes.ecs.parallel import threads_pay

    threads, runs = numba.get_num_threads(), []
    dt = 1 / 1200 if integrator == "explicit-euler" else 1 / 600  # explicit Euler grows energy
    try:
        for used in (1, threads):
            numba.set_num_threads(used)
            world = big_cloth(integrator=integrator)
            world.run(1, dt)
            assert world.view.evaluator.splits_rows == threads_pay()  # the split path, if it pays
            world.run(59, dt)
            runs.append(world.positions.copy())
    finally:
        numba.set_num_threads(threads)
    serial = big_cloth(integrator=integrator)
    serial.run(1, dt)
    if serial.view.evaluator.governor is not None:  # one thread; the spring sum keeps its order
        serial.view.evaluator.governor.pin(False)
    serial.run(59, dt)
    assert np.array_equal(runs[0], runs[1])
    assert np.array_equal(runs[0], serial.positions)
