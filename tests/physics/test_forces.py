"""Force models against their laws, edge cases and analytic equilibria."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motes.components import Anchor, Buoyancy, Damping, Drag, Gravitating, Mass, Position, Velocity
from motes.ecs import World
from motes.systems.forces.buoyancy import accumulate_buoyancy

NO_GRAVITY = (0.0, 0.0, 0.0)


def forces_now(world: World) -> np.ndarray:
    out = np.zeros_like(world.positions)
    world.view.evaluator(world.view.columns.state, out)
    return out


def two_on_a_spring(distance: float, rest: float, k: float = 10.0, bungee: bool = False):
    world = World(gravity=NO_GRAVITY)
    a = world.spawn_particle((0.0, 0.0, 0.0))
    b = world.spawn_particle((distance, 0.0, 0.0))
    world.connect(a, b, stiffness=k, rest_length=rest, bungee=bungee)
    return world


def test_stretched_spring_pulls_with_hooke_magnitude():
    f = forces_now(two_on_a_spring(1.5, 1.0, k=10.0))
    assert f[0].tolist() == [5.0, 0.0, 0.0]  # a is pulled towards b (+x)
    assert f[1].tolist() == [-5.0, 0.0, 0.0]


def test_compressed_spring_pushes_apart():
    # The seed's abs(L - l) would make this pull; Hooke's law pushes.
    f = forces_now(two_on_a_spring(0.5, 1.0, k=10.0))
    assert f[0].tolist() == [-5.0, 0.0, 0.0]
    assert f[1].tolist() == [5.0, 0.0, 0.0]


def test_bungee_pulls_when_stretched_and_is_slack_when_compressed():
    assert forces_now(two_on_a_spring(1.5, 1.0, bungee=True))[0, 0] == 5.0
    assert np.all(forces_now(two_on_a_spring(0.5, 1.0, bungee=True)) == 0.0)


def test_zero_length_spring_gives_no_nan():
    world = two_on_a_spring(0.0, 1.0)
    f = forces_now(world)
    assert np.all(np.isfinite(f))
    world.run(10, 0.01)
    assert np.all(np.isfinite(world.positions))


def test_particle_on_its_anchor_gives_no_nan():
    world = World()
    world.spawn(Position(0, 0, 1), Mass(1.0), Anchor((0, 0, 1), stiffness=5.0, rest_length=0.5))
    assert np.all(np.isfinite(forces_now(world)))
    world.run(100, 0.01)
    assert np.all(np.isfinite(world.positions))


def test_hanging_mass_settles_at_mg_over_k():
    m, k, rest = 2.0, 50.0, 0.5
    world = World()
    world.spawn(
        Position(0, 0, -rest),
        Mass(m),
        Damping(0.01),
        Anchor((0, 0, 0), stiffness=k, rest_length=rest),
    )
    world.run(4000, 0.005)
    extension = -world.positions[0, 2] - rest
    assert extension == pytest.approx(m * 9.807 / k, rel=1e-9)


def test_hanging_mass_period_is_two_pi_sqrt_m_over_k():
    m, k = 2.0, 50.0
    world = World(integrator="rk4")
    world.spawn(Position(0, 0, -1.0), Mass(m), Anchor((0, 0, 0), stiffness=k, rest_length=0.5))
    dt, z = 1e-3, []
    for _ in range(5000):
        world.step(dt)
        z.append(world.positions[0, 2])
    z = np.array(z)
    # Times where the velocity changes sign (turning points) are half a period apart.
    v = np.diff(z)
    turns = np.flatnonzero(np.sign(v[1:]) != np.sign(v[:-1]))
    period = 2 * np.mean(np.diff(turns)) * dt
    assert period == pytest.approx(2 * math.pi * math.sqrt(m / k), rel=2e-3)


def test_infinite_mass_stays_put_under_every_force():
    world = World()
    fixed = world.spawn(
        Position(1, 2, 3),
        Mass(math.inf),
        Anchor((0, 0, 0), 100.0, 0.0),
        Buoyancy(1.0, 0.5, 10.0, 1000.0),
        Drag(1.0, 1.0),
        Damping(0.5),
    )
    other = world.spawn_particle((1, 2, 4), mass=1.0)
    world.connect(fixed, other, stiffness=1e3, rest_length=0.5)
    world.run(200, 0.001)
    assert world.positions[0].tolist() == [1.0, 2.0, 3.0]
    assert np.all(np.isfinite(world.positions))


def test_uniform_gravity_is_m_g_and_skips_immovable():
    world = World(gravity=(1.0, -2.0, -15.0))
    world.spawn_particle((0, 0, 0), mass=3.0)
    world.spawn_particle((0, 0, 0), mass=math.inf)
    f = forces_now(world)
    assert f[0].tolist() == [3.0, -6.0, -45.0]
    assert f[1].tolist() == [0.0, 0.0, 0.0]


# --- buoyancy -------------------------------------------------------------------------------------


def test_buoyancy_kernel_is_continuous_at_surface_and_full_depth():
    """The kernel's force is rho V g q with q continuous at z = h + s (0), h - s (1), h (1/2)."""
    h, s, eps, full = np.array([1.0]), np.array([0.5]), 1e-12, np.array([10.0])
    for z, q in ((1.5, 0.0), (0.5, 1.0), (1.0, 0.5)):
        for dz in (-eps, 0.0, eps):
            force = np.zeros((1, 3))
            position = np.array([[0.0, 0.0, z + dz]])
            accumulate_buoyancy(position, (np.array([0]), h, s, full, np.ones(1)), 1.0, force)
            assert force[0, 2] == pytest.approx(full[0] * q, abs=1e-10)
            assert force[0, :2].tolist() == [0.0, 0.0]


def test_buoyancy_points_up_and_includes_g():
    world = World(gravity=(0, 0, -9.807))
    world.spawn(Position(0, 0, -5), Mass(1.0), Buoyancy(0.002, 0.1, 0.0, 1000.0))
    f = forces_now(world)
    assert f[0, 2] == pytest.approx(1000.0 * 0.002 * 9.807 - 9.807)


def test_buoy_floats_at_archimedes_depth():
    m, volume, s, h, rho = 0.3, 1e-3, 0.05, 0.0, 1000.0
    world = World()
    world.spawn(Position(0, 0, 0.2), Mass(m), Damping(0.001), Buoyancy(volume, s, h, rho))
    world.run(6000, 0.002)
    q = m / (rho * volume)
    assert world.positions[0, 2] == pytest.approx(h + s - 2 * s * q, abs=1e-9)


def test_buoy_heaves_at_predicted_frequency():
    m, volume, s, rho, g = 0.3, 1e-3, 0.05, 1000.0, 9.807
    z_eq = s - 2 * s * m / (rho * volume)
    world = World(integrator="rk4")
    world.spawn(Position(0, 0, z_eq + 0.005), Mass(m), Buoyancy(volume, s, 0.0, rho))
    dt, z = 1e-4, []
    for _ in range(20000):
        world.step(dt)
        z.append(world.positions[0, 2])
    v = np.diff(np.array(z))
    turns = np.flatnonzero(np.sign(v[1:]) != np.sign(v[:-1]))
    omega = 2 * math.pi / (2 * np.mean(np.diff(turns)) * dt)
    assert omega == pytest.approx(math.sqrt(rho * volume * g / (2 * s * m)), rel=2e-3)


# --- pairwise gravity -------------------------------------------------------------------------


def kepler_pair(integrator: str, eccentric_speed: float = 1.0, softening: float = 0.0):
    G, m1, m2, a = 1.0, 1.0, 0.5, 1.0
    world = World(
        gravity=NO_GRAVITY, integrator=integrator, gravitational_constant=G, softening=softening
    )
    v_rel = eccentric_speed * math.sqrt(G * (m1 + m2) / a)
    # Centre of mass at rest at the origin.
    world.spawn(
        Position(-a * m2 / (m1 + m2), 0, 0), Velocity(0, -v_rel * m2 / (m1 + m2), 0), Mass(m1),
        Gravitating(),
    )  # fmt: skip
    world.spawn(
        Position(a * m1 / (m1 + m2), 0, 0), Velocity(0, v_rel * m1 / (m1 + m2), 0), Mass(m2),
        Gravitating(),
    )  # fmt: skip
    period = 2 * math.pi * math.sqrt(a**3 / (G * (m1 + m2)))
    return world, period


@pytest.mark.parametrize(("integrator", "tolerance"), [("rk4", 1e-7), ("velocity-verlet", 2e-3)])
def test_circular_kepler_orbit_closes(integrator, tolerance):
    world, period = kepler_pair(integrator)
    start = world.positions.copy()
    steps = 2000
    world.run(steps, period / steps)
    assert np.abs(world.positions - start).max() < tolerance


def test_kepler_energy_and_angular_momentum_hold_for_symplectic():
    world, period = kepler_pair("velocity-verlet", eccentric_speed=0.8)
    mass = world.view.columns.mass

    def angular_momentum():
        return (mass[:, None] * np.cross(world.positions, world.velocities)).sum(axis=0)

    e0, l0 = world.view.kinetic_energy() + world.view.potential_energy(), angular_momentum()
    world.run(10 * 1000, period / 1000)
    e1, l1 = world.view.kinetic_energy() + world.view.potential_energy(), angular_momentum()
    assert abs(e1 / e0 - 1) < 1e-3
    assert np.abs(l1 - l0).max() < 1e-12 * np.abs(l0).max() * 1e3


def test_coincident_gravitating_bodies_give_no_nan_with_or_without_softening():
    for softening in (0.0, 0.1):
        world = World(gravity=NO_GRAVITY, gravitational_constant=1.0, softening=softening)
        world.spawn(Position(0, 0, 0), Mass(1.0), Gravitating())
        world.spawn(Position(0, 0, 0), Mass(1.0), Gravitating())
        assert np.all(forces_now(world) == 0.0)


def test_pairwise_gravity_acts_only_among_marked_particles():
    world = World(gravity=NO_GRAVITY, gravitational_constant=1.0)
    world.spawn(Position(0, 0, 0), Mass(1.0), Gravitating())
    world.spawn(Position(1, 0, 0), Mass(1.0), Gravitating())
    world.spawn(Position(0, 1, 0), Mass(1.0))
    f = forces_now(world)
    assert f[0].tolist() == [1.0, 0.0, 0.0]
    assert f[2].tolist() == [0.0, 0.0, 0.0]


def test_immovable_gravitating_body_is_rejected():
    """When spawned (the component's rule, as a scene's) and when made immovable later (the
    pairwise model's check at the next step)."""
    world = World(gravity=NO_GRAVITY)
    with pytest.raises(ValueError, match=r"an immovable \(inf mass\) particle cannot gravitate"):
        world.spawn(Position(0, 0, 0), Mass(math.inf), Gravitating())
    body = world.spawn(Position(0, 0, 0), Mass(1.0), Gravitating())
    world.component(body, Mass).kg = math.inf
    with pytest.raises(ValueError, match="cannot be gravitating"):
        world.step(0.01)


# --- drag and damping -----------------------------------------------------------------------------


def test_quadratic_drag_reaches_terminal_velocity_tanh_profile():
    m, c, g = 1.0, 0.25, 9.807
    world = World(integrator="rk4")
    world.spawn(Position(0, 0, 0), Mass(m), Drag(k1=0.0, k2=c))
    v_t = math.sqrt(m * g / c)
    world.run(2000, 1e-3)
    assert -world.velocities[0, 2] == pytest.approx(v_t * math.tanh(g * 2.0 / v_t), rel=1e-9)


def test_drag_at_rest_is_zero_not_nan():
    world = World(gravity=NO_GRAVITY)
    world.spawn(Position(0, 0, 0), Mass(1.0), Drag(1.0, 1.0))
    assert np.all(forces_now(world) == 0.0)


def test_damping_keeps_fraction_per_second():
    world = World(gravity=NO_GRAVITY)
    world.spawn(Position(0, 0, 0), Velocity(2.0, 0, 0), Mass(1.0), Damping(0.5))
    world.run(100, 0.01)
    assert world.velocities[0, 0] == pytest.approx(2.0 * 0.5, rel=1e-12)


def pairs_reference(position, mass, G, softening2):
    """Pairwise gravity in plain Python floats, pairs in the kernel's order: (a, b > a), with a's
    own sum added after its pairs, so a correct kernel agrees bit for bit."""
    n = len(mass)
    p = [[float(c) for c in row] for row in position]
    f = [[0.0, 0.0, 0.0] for _ in range(n)]
    for a in range(n):
        gm = G * mass[a]
        s = [0.0, 0.0, 0.0]
        for b in range(a + 1, n):
            d = [p[a][k] - p[b][k] for k in range(3)]
            r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + softening2
            scale = gm * mass[b] / (r2 * math.sqrt(r2)) if r2 > 0.0 else 0.0
            for k in range(3):
                s[k] -= scale * d[k]
                f[b][k] += scale * d[k]
        for k in range(3):
            f[a][k] += s[k]
    return np.array(f).reshape(n, 3)


@pytest.mark.parametrize("count", [0, 1, 2, 3, 17, 64])
@pytest.mark.parametrize("softening", [0.0, 0.05])
def test_pairwise_kernel_matches_a_plain_loop_bit_for_bit(count, softening):
    from motes.systems.forces.pairwise_gravity import accumulate_pairs

    rng = np.random.default_rng(count)
    position = rng.normal(size=(count, 3))
    if count >= 3:
        position[2] = position[0]  # coincident bodies
    mass = rng.uniform(0.5, 2.0, count)
    force = np.zeros((count, 3))
    scratch = np.full((9, count), 7.0)  # leftovers must not leak into the result
    accumulate_pairs(position, np.arange(count), mass, 0.8, softening**2, force, scratch)
    want = pairs_reference(position, mass, 0.8, softening**2)
    assert np.array_equal(force, want)
