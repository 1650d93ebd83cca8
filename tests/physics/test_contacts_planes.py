"""Contacts with planes: bounce apex e^2 h, no energy gain at e = 1, rest, friction, inclines.

Every world here is a motes World stepped by its integrator and the ``constrain`` stage; the
tolerances say what a wrong implementation would miss them by.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from motes.components import ContactSettings, Mass, Position, Radius, Velocity
from motes.ecs import World

G = 9.807
R = 0.1  # m
DT = 1 / 600  # s


def ball(
    z: float,
    velocity=(0.0, 0.0, 0.0),
    *,
    restitution=0.0,
    friction=0.0,
    integrator="semi-implicit-euler",
    gravity=(0.0, 0.0, -G),
    radius=R,
    normal=(0.0, 0.0, 1.0),
    offset=0.0,
    position=None,
    contacts=None,
) -> World:
    """One sphere of 1 kg above (or on) one plane."""
    world = World(gravity=gravity, integrator=integrator, contacts=contacts)
    world.plane(normal, offset, restitution=restitution, friction=friction)
    where = (0.0, 0.0, z) if position is None else position
    world.spawn(Position(where), Velocity(velocity), Mass(1.0), Radius(radius))
    return world


def heights(world: World, seconds: float, dt: float = DT) -> np.ndarray:
    """z of the sphere's bottom above the ground at every step, m."""
    out = []
    for _ in range(round(seconds / dt)):
        world.step(dt)
        out.append(world.positions[0, 2] - R)
    return np.array(out)


def apexes(z: np.ndarray) -> list[float]:
    inner = (z[1:-1] >= z[:-2]) & (z[1:-1] > z[2:])
    return list(z[1:-1][inner])


@pytest.mark.parametrize("integrator", ["semi-implicit-euler", "velocity-verlet"])
def test_bounce_apex_is_e_squared_h_to_first_order(integrator):
    # e = 0.8 tells the candidates apart: e^2 h = 0.64 h, against e h = 0.8 h (restitution
    # taken as an energy ratio), e^4 h = 0.41 h (applied twice) and h (none).
    e, h = 0.8, 1.0
    impact = math.sqrt(2 * G * h)
    errors = []
    for dt in (1 / 600, 1 / 1200):
        world = ball(R + h, restitution=e, integrator=integrator)
        first = apexes(heights(world, 1.6, dt))[0]
        # The impact is resolved within one step of travel and the apex is sampled at a step:
        # each misplaces the height by at most one step's travel at impact speed.
        assert abs(first - e**2 * h) <= 2 * impact * dt
        errors.append(first - e**2 * h)
    # First order: halving dt halves the error (0.35-0.65 allows the O(dt^2) remainder).
    assert 0.35 <= errors[1] / errors[0] <= 0.65


@pytest.mark.parametrize(
    "integrator", ["semi-implicit-euler", "velocity-verlet", "rk4", "implicit-euler"]
)
def test_elastic_bounce_never_gains_energy(integrator):
    # The rebound speed is the smaller of the approach speeds after integration and at the
    # start of the step, which never exceeds that of the flight before: every apex is at most
    # the one before. Taking the after-integration speed alone gains up to g |v| dt a bounce
    # under Verlet and RK4 (about 7 mm here), far above the rounding allowance.
    h = 1.0
    peaks = apexes(heights(ball(R + h, restitution=1.0, integrator=integrator), 8.0))
    assert len(peaks) >= 8
    rounding = 1e-12
    assert peaks[0] <= h + rounding
    assert all(b <= a + rounding for a, b in itertools.pairwise(peaks))
    # ... and loses only to first order: the impact resolved up to one step's travel v dt
    # early, semi-implicit Euler's climb lagging v dt / 2 and the apex sampled at a step
    # (another v dt) bound the loss of a bounce by 2.5 v dt; 3 v dt allows for rounding.
    for a, b in zip([h, *peaks], peaks, strict=False):
        assert a - b <= 3 * math.sqrt(2 * G * a) * DT


def test_explicit_euler_keeps_its_own_energy_growth():
    # Explicit Euler gains ~v dt / 2 per ascent in free flight; the solver neither causes nor
    # removes it: the apexes rise (the solver's min rule alone would make them fall).
    peaks = apexes(heights(ball(R + 1.0, restitution=1.0, integrator="explicit-euler"), 6.0))
    assert peaks[0] > 1.0 and peaks[-1] > peaks[0]


def test_slow_impact_below_threshold_does_not_bounce():
    # Approach speed 0.02 m/s < 2 g dt = 0.0327 m/s: the normal velocity goes to 0, exactly.
    contacts = ContactSettings(restitution_threshold=2 * G * DT)
    world = ball(
        R + 0.001, (0.3, 0.0, -0.02), restitution=1.0, gravity=(0, 0, 0), contacts=contacts
    )
    world.run(200, DT)
    assert world.velocities[0, 2] == 0.0
    assert world.velocities[0, 0] == 0.3  # frictionless: the tangential velocity keeps its bits
    assert world.positions[0, 2] == pytest.approx(R, abs=1e-15)


def test_fast_impact_above_threshold_rebounds_with_e_times_approach():
    # No gravity: both approach speeds are the same, u; the rebound is e u to rounding.
    u, e = 2.0, 0.5
    world = ball(R + 0.005, (0.0, 0.0, -u), restitution=e, gravity=(0, 0, 0))
    world.run(20, DT)
    assert world.velocities[0, 2] == pytest.approx(e * u, rel=1e-12)


@pytest.mark.parametrize("offset", [0.0, -3.7])
def test_resting_particle_neither_sinks_nor_moves(offset):
    # Gravity pulls it g dt^2 into the plane each step; the projection puts it back and the
    # velocity pass zeroes the normal velocity. 10,000 steps: no drift beyond 1e-9 m.
    start = np.array([0.3, -0.2, offset + R])
    world = ball(0.0, friction=0.5, offset=offset, position=start)
    world.run(10_000, DT)
    assert np.max(np.abs(world.positions[0] - start)) <= 1e-9
    assert np.max(np.abs(world.velocities)) <= 1e-9 / DT  # what moves 1e-9 m in a step


def test_tilted_resting_particle_stays():
    # A plane that is not axis-aligned, given with a normal of length 2 (normalised on load,
    # offset along the unit normal); mu 0.5 holds it: tan(theta) = |n_xy| / n_z = 0.36.
    normal = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    start = normal * (1.5 + R)
    world = ball(0.0, friction=0.5, normal=2 * normal, offset=1.5, position=start)
    world.run(10_000, DT)
    assert np.max(np.abs(world.positions[0] - start)) <= 1e-9


def test_sliding_stops_at_v0_squared_over_2_mu_g():
    # Position-level friction removes mu g dt^2 of slip a step (mu times the normal correction
    # g dt^2): the velocity falls by mu g dt a step, so it stops after v0 / (mu g) within a
    # step, having slid v0^2 / (2 mu g) less half a step's travel v0 dt / 2 (first order).
    mu, v0 = 0.5, 2.0
    world = ball(R, (v0, 0.0, 0.0), friction=mu)
    steps = 0
    while world.velocities[0, 0] > 1e-9:  # rounding leaves ~1e-14 m/s once stopped
        world.step(DT)
        steps += 1
        assert steps < 1000
    distance = world.positions[0, 0]
    assert distance == pytest.approx(v0**2 / (2 * mu * G), abs=v0 * DT)
    assert abs(steps * DT - v0 / (mu * G)) <= 2 * DT
    # Friction counted twice (the correction's normal impulse in the velocity pass too) would
    # stop it at half the distance; velocity-only friction without it would not stop it.
    world.run(600, DT)
    assert world.positions[0, 0] == pytest.approx(distance, abs=1e-12)


def incline(theta: float, mu: float) -> tuple[World, np.ndarray]:
    normal = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    start = normal * R
    return ball(0.0, friction=mu, normal=normal, position=start), start


def test_static_friction_holds_below_the_friction_angle():
    # tan(20 deg) = 0.36 < mu = 0.5. Friction only in the velocity pass creeps down by about
    # g sin(theta) dt^2 = 9.3e-6 m a step (0.09 m over 10,000 steps); here the slip is undone
    # at the position level: no creep beyond rounding.
    world, start = incline(math.radians(20), 0.5)
    world.run(10_000, DT)
    assert np.max(np.abs(world.positions[0] - start)) <= 1e-9


def test_slides_above_the_friction_angle_at_g_sin_minus_mu_cos():
    # tan(30 deg) = 0.577 > mu = 0.5: a = g (sin - mu cos) exactly per step (semi-implicit
    # Euler integrates a constant acceleration exactly in velocity). The tolerance is the
    # feedback's rounding: positions of ~30 m carry ~4e-15 m, divided by dt each step.
    theta, mu = math.radians(30), 0.5
    world, _ = incline(theta, mu)
    steps = 6000
    world.run(steps, DT)
    along = np.array([-math.cos(theta), 0.0, -math.sin(theta)])  # down the slope
    expected = G * (math.sin(theta) - mu * math.cos(theta)) * steps * DT
    assert world.velocities[0] @ along == pytest.approx(expected, rel=1e-7)
    normal = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    assert abs(world.velocities[0] @ normal) <= 1e-9


def test_a_point_rests_on_a_plane_too():
    # A particle without a radius is a point: it collides with planes at n . x = offset.
    world = World()
    world.plane((0.0, 0.0, 1.0), 0.25)
    world.spawn(Position(0.0, 0.0, 1.0), Mass(1.0))
    world.run(2000, DT)
    assert world.positions[0, 2] == pytest.approx(0.25, abs=1e-12)
    assert abs(world.velocities[0, 2]) <= 1e-12
