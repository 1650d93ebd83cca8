"""A rod or cable alone (SHAKE/RATTLE in closed form): a pendulum's length, period and energy;
cables going slack and taut. Chains and ropes: test_constraints_chains.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motes.components import Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.schedule import Stage
from motes.study.problems import pendulum_period, rod_pendulum

G = 9.807
DT = 1 / 600
L = 1.0


def swing(world: World, periods: float, amplitude: float = 0.3) -> np.ndarray:
    steps = round(periods * pendulum_period(L, amplitude, G) / DT)
    out = []
    for _ in range(steps):
        world.step(DT)
        out.append(world.positions[-1].copy())
    return np.array(out)


def crossings(xs: np.ndarray) -> np.ndarray:
    """Times of the downward zero crossings of x, linearly interpolated."""
    x = xs[:, 0]
    k = np.flatnonzero((x[:-1] > 0) & (x[1:] <= 0))
    return (k + 1 + x[k] / (x[k] - x[k + 1])) * DT


@pytest.mark.parametrize("integrator", ["semi-implicit-euler", "velocity-verlet"])
@pytest.mark.parametrize("fixed_end", ["point", "particle"])
def test_rod_pendulum_length_period_energy(integrator, fixed_end):
    amplitude = 0.3
    world = rod_pendulum(integrator, amplitude, to_particle=fixed_end == "particle")
    path = swing(world, 10.0) - (0.0 if fixed_end == "point" else world.positions[0])
    # Length: the SHAKE root is exact; rounding only (the promise is 1e-9 relative).
    assert np.max(np.abs(np.linalg.norm(path, axis=1) - L)) <= 1e-9 * L
    # Period: against the exact (elliptic) period, 1e-3 relative.
    t = crossings(path)
    period = (t[-1] - t[0]) / (len(t) - 1)
    assert period == pytest.approx(pendulum_period(L, amplitude, G), rel=1e-3)
    # Energy after 10 periods, from the amplitude of the last swing (at a turning point the
    # energy is all potential, so the O(dt) oscillation of semi-implicit Euler's energy does
    # not enter): at least 0.999 of the start. With the current-length direction instead of
    # SHAKE's (PBD, Cyclone) about a quarter is lost (docs/physics.md).
    last = path[-round(pendulum_period(L, amplitude, G) / DT) :]
    reached = math.asin(min(1.0, np.max(np.abs(last[:, 0])) / L))
    assert (1 - math.cos(reached)) / (1 - math.cos(amplitude)) >= 0.999


@pytest.mark.parametrize(
    ("integrator", "bound"),
    [("semi-implicit-euler", lambda z: z / (2 - z)), ("velocity-verlet", lambda z: z * z / 4)],
)
@pytest.mark.parametrize("dt", [1 / 60, 1 / 600])
def test_an_undamped_rod_pendulum_keeps_its_energy_within_the_integrators_bound(
    integrator, bound, dt
):
    # The integrator's own bound on the oscillator x'' = -omega^2 x (docs: z = omega dt; the
    # largest relative energy error of semi-implicit Euler is z / (2 - z), of Verlet z^2 / 4).
    # SHAKE and RATTLE are exact for the rod, so the pendulum (omega = sqrt(g / l)) stays
    # within it over 20 s and does not drift. The margin of 5 % is the pendulum's nonlinearity
    # at 0.3 rad (about theta0^2 / 4 = 2.3 % above the linear bound; measured 2.2 % for
    # Verlet, -0.7 % for semi-implicit Euler). A solver that dissipated (PBD's current-length
    # direction) or pumped energy in would drift and leave the bound.
    amplitude = 0.3
    world = rod_pendulum(integrator, amplitude)
    start = world.view.kinetic_energy() + world.view.potential_energy()
    energy = []
    for _ in range(round(20.0 / dt)):
        world.step(dt)
        energy.append(world.view.kinetic_energy() + world.view.potential_energy() - start)
    error = np.array(energy) / (1.0 * G * L * (1 - math.cos(amplitude)))  # of the swing's
    assert np.max(np.abs(error)) <= 1.05 * bound(math.sqrt(G / L) * dt)
    window = round(2.0 / dt)
    assert abs(error[-window:].mean() - error[:window].mean()) <= 0.05 * np.max(np.abs(error))


def test_single_rod_one_sweep_is_exact_after_a_step():
    # A fast spin: the direction turns by alpha = 0.05 rad in the step, where linear SHAKE
    # would leave C alpha^2 / 2 = 6e-4 m; the quadratic root leaves rounding.
    world = World(gravity=(0.0, 0.0, 0.0))
    a = world.spawn(Position(0.5, 0.0, 0.0), Velocity(0.0, 15.0, 0.0), Mass(1.0))
    b = world.spawn(Position(-0.5, 0.0, 0.0), Velocity(0.0, -15.0, 0.0), Mass(1.0))
    world.rod(a, b)
    world.step(DT)
    x, v = world.positions, world.velocities
    assert abs(np.linalg.norm(x[0] - x[1]) - L) <= 1e-9 * L
    u = (x[0] - x[1]) / np.linalg.norm(x[0] - x[1])
    assert abs((v[0] - v[1]) @ u) <= 1e-12  # RATTLE: no relative velocity along the rod
    assert np.abs(v.sum(axis=0)).max() <= 1e-12  # momentum


def test_slack_cable_changes_nothing_and_taut_cable_never_exceeds_its_length():
    tied, free = World(), World()
    for world in (tied, free):
        bob = world.spawn(Position(0.3, 0.0, -0.5), Velocity(0.5, 0.0, 1.0), Mass(1.0))
    tied.cable(bob, point=(0.0, 0.0, 0.0), length=L)
    system = tied.schedule.stage(Stage.CONSTRAIN)[0]
    slack_steps, taut_steps = 0, 0
    for _ in range(3000):
        tied.step(DT)
        free.step(DT)
        # Taut, the cable's SHAKE root leaves the length exact to rounding.
        assert np.linalg.norm(tied.positions[0]) <= L * (1 + 1e-12)
        if taut_steps == 0 and system.last.taut_links == 0:
            # Slack until it first goes taut: the very same bits as without the cable.
            assert np.array_equal(tied.positions, free.positions)
            assert np.array_equal(tied.velocities, free.velocities)
            slack_steps += 1
        else:
            taut_steps += 1
    assert slack_steps > 100 and taut_steps > 100  # both phases were exercised


def test_cable_restitution_when_it_goes_taut():
    # Radially outward at u, no gravity: the stretch speed u becomes -e u when taut.
    e, u = 0.5, 2.0
    world = World(gravity=(0.0, 0.0, 0.0))
    bob = world.spawn(Position(0.9, 0.0, 0.0), Velocity(u, 0.0, 0.0), Mass(1.0))
    world.cable(bob, point=(0.0, 0.0, 0.0), length=L, restitution=e)
    world.run(60, DT)
    assert world.velocities[0, 0] == pytest.approx(-e * u, rel=1e-12)
    assert np.linalg.norm(world.positions[0]) <= L


def test_rod_to_a_despawned_particle_goes_with_it():
    world = World()
    a, b = world.spawn_particles([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    rod = world.rod(int(a), int(b))
    world.despawn(int(b))
    world.step(DT)
    from motes.components import Rod

    assert world.query(Rod) == []
    from motes.ecs.errors import UnknownEntityError

    with pytest.raises(UnknownEntityError):
        world.component(rod, Rod)
    assert world.velocities[0, 2] == pytest.approx(-G * DT)  # falls freely now
