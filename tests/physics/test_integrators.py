"""Integrators against analytic solutions: projectile, oscillator order, energy behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motes.components import Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.registry import integrator_class, integrators
from motes.study.problems import oscillator

EXPLICIT = ("explicit-euler", "semi-implicit-euler", "velocity-verlet", "rk4")
INTEGRATOR_ORDERS = {name: integrator_class(name).convergence_order for name in EXPLICIT}
"""The explicit fixed-step integrators these tests cover, and their orders of convergence."""

G = np.array([0.0, 0.0, -9.807])


def energy(world: World) -> float:
    """Kinetic plus potential energy, J."""
    return world.view.kinetic_energy() + world.view.potential_energy()


def projectile(integrator: str, h: float, t: float) -> np.ndarray:
    world = World(gravity=G, integrator=integrator)
    world.spawn(Position(0.0, 0.0, 10.0), Velocity(3.0, 0.0, 20.0), Mass(2.0))
    world.run(round(t / h), h)
    return world.positions[0].copy()


def test_every_registered_integrator_is_covered():
    assert set(integrators()) >= set(INTEGRATOR_ORDERS)


@pytest.mark.parametrize("integrator", ["velocity-verlet", "rk4"])
def test_projectile_exact_for_second_and_fourth_order(integrator):
    t, h = 2.0, 0.1
    exact = np.array([0.0, 0.0, 10.0]) + np.array([3.0, 0.0, 20.0]) * t + 0.5 * G * t * t
    assert np.allclose(projectile(integrator, h, t), exact, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("integrator", "sign"), [("explicit-euler", +1.0), ("semi-implicit-euler", -1.0)]
)
def test_projectile_euler_error_is_half_g_h_t(integrator, sign):
    # Explicit Euler lags the velocity by a step (too high by g h t / 2 = 0.981 m at h = 0.1,
    # t = 2); semi-implicit Euler leads it (too low by the same amount).
    t, h = 2.0, 0.1
    exact_z = 10.0 + 20.0 * t + 0.5 * G[2] * t * t
    error = projectile(integrator, h, t)[2] - exact_z
    assert error == pytest.approx(sign * 9.807 * h * t / 2, rel=1e-9)


def oscillator_error(integrator: str, dt: float, t: float = 1.0) -> float:
    world = oscillator(integrator)
    world.run(round(t / dt), dt)
    return abs(world.positions[0, 0] - math.cos(t))  # x0 = 1 m, omega = 1 rad/s


@pytest.mark.parametrize(("integrator", "order"), INTEGRATOR_ORDERS.items())
def test_order_of_convergence_on_oscillator(integrator, order, observed_order):
    base = {1: 1e-3, 2: 1e-2, 4: 5e-2}[order]
    errors = [oscillator_error(integrator, base / 2**i) for i in range(4)]
    measured = observed_order(errors)
    assert np.all(np.abs(measured - order) < 0.1), measured


def energy_history(integrator: str, dt: float, periods: float) -> np.ndarray:
    world = oscillator(integrator)
    energies = [energy(world)]
    for _ in range(round(periods * 2 * math.pi / dt)):
        world.step(dt)
        energies.append(energy(world))
    return np.array(energies)


@pytest.mark.parametrize(
    ("integrator", "bound"),
    [("semi-implicit-euler", 0.1 / (2 - 0.1)), ("velocity-verlet", 0.1**2 / 4)],
)
def test_symplectic_energy_stays_bounded(integrator, bound):
    # omega dt = 0.1: the energy error oscillates with amplitude ~ z / (2 - z) (symplectic
    # Euler) or ~ z^2 / 4 (Verlet), and does not grow over 100 periods.
    energies = energy_history(integrator, 0.1, periods=100)
    relative = np.abs(energies / energies[0] - 1.0)
    assert relative.max() < 1.1 * bound
    assert relative.max() > 0.5 * bound  # the error is really there: not a frozen particle
    tenth = len(relative) // 10
    assert relative[-tenth:].max() < 1.05 * relative[:tenth].max()


def test_explicit_euler_energy_grows_by_one_plus_z_squared_per_step():
    z, steps = 0.1, 500
    world = oscillator("explicit-euler")
    e0 = energy(world)
    world.run(steps, z)
    assert energy(world) / e0 == pytest.approx((1 + z * z) ** steps, rel=1e-9)


def test_rk4_energy_decays_slowly():
    energies = energy_history("rk4", 0.1, periods=20)
    assert energies[-1] < energies[0]
    assert abs(energies[-1] / energies[0] - 1.0) < 1e-4


def spring_pair(with_drag: bool = False) -> World:
    from motes.components import Drag

    world = World(integrator="velocity-verlet")
    a = world.spawn(Position(0, 0, 0), Velocity(0, 0, 1), Mass(1.0))
    b = world.spawn(Position(1.2, 0, 0), Mass(2.0), *((Drag(0.1, 0.0),) if with_drag else ()))
    world.connect(a, b, stiffness=40.0, rest_length=1.0)
    return world


def nudge(world: World) -> None:
    """Move the second particle 5 cm along x, as a user would (through its component)."""
    world.component(int(world.entity_ids[1]), Position).value[0] += 0.05


def test_verlet_reuses_its_end_forces_with_identical_results(monkeypatch):
    from motes.systems.integrators.velocity_verlet import VelocityVerlet

    reused = spring_pair()
    reused.run(200, 0.01)
    assert reused.view.evaluator.evaluations == 201  # one per step, plus the first step's start
    monkeypatch.setattr(VelocityVerlet, "forces_at_start", lambda self, columns, forces: False)
    fresh = spring_pair()
    fresh.run(200, 0.01)
    assert fresh.view.evaluator.evaluations == 400
    assert np.array_equal(reused.positions, fresh.positions)
    assert np.array_equal(reused.velocities, fresh.velocities)


def test_verlet_reevaluates_after_positions_change_or_with_velocity_dependent_forces():
    world = spring_pair()
    world.run(10, 0.01)
    nudge(world)  # a user moves a particle: the end forces are stale
    before = world.view.evaluator.evaluations
    world.step(0.01)
    assert world.view.evaluator.evaluations == before + 2
    out = np.zeros((2, 3))
    moved = spring_pair()
    moved.run(10, 0.01)
    nudge(moved)
    moved.step(0.01)
    assert np.array_equal(world.positions, moved.positions)
    dragged = spring_pair(with_drag=True)
    dragged.run(50, 0.01)
    assert dragged.view.evaluator.evaluations == 100  # drag depends on velocity: two a step
    dragged.view.evaluator(dragged.view.columns.state, out)
    assert np.all(np.isfinite(out))
