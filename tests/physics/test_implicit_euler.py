"""implicit-euler (Baraff-Witkin linearised backward Euler) and the force differentials it uses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motes.components import Anchor, Buoyancy, Drag, Mass, Position, Velocity
from motes.ecs import BlowUpError, World
from motes.ecs.registry import integrator_class
from motes.study.problems import oscillator

G = (0.0, 0.0, -9.807)


def model(world: World, name: str):
    """The active force model called ``name``."""
    return next(m for m in world.view.force_models() if m.name == name)


# --- the force differentials against central differences ---------------------------------------


def central_difference(world: World, name: str, e: np.ndarray, eps: float) -> np.ndarray:
    """(f(x + eps e) - f(x - eps e)) / (2 eps) for the model ``name``, (N, 3), N/m."""
    force_model, position = model(world, name), world.positions
    velocity = np.zeros_like(position)
    plus, minus = np.zeros_like(position), np.zeros_like(position)
    force_model.accumulate(position + eps * e, velocity, plus)
    force_model.accumulate(position - eps * e, velocity, minus)
    return (plus - minus) / (2.0 * eps)


def differential(world: World, name: str, e: np.ndarray) -> np.ndarray:
    out = np.zeros_like(world.positions)
    model(world, name).add_differential(world.positions, e, out)
    return out


def assert_matches_central_difference(world: World, name: str, rng, eps: float = 1e-6) -> None:
    for _ in range(5):
        e = rng.normal(size=world.positions.shape)
        exact = differential(world, name, e)
        approx = central_difference(world, name, e, eps)
        assert np.linalg.norm(exact) > 0.0
        assert np.linalg.norm(exact - approx) < 1e-6 * np.linalg.norm(exact)


def random_springs(rng, count: int, stretch: tuple[float, float], bungee_every: int = 3) -> World:
    """``count`` particles at random, springs between random pairs at a rest length of L / s."""
    world = World(gravity=(0.0, 0.0, 0.0))
    ids = [
        world.spawn_particle(rng.normal(size=3), mass=rng.uniform(0.5, 2.0)) for _ in range(count)
    ]
    for s in range(2 * count):
        a, b = rng.choice(count, size=2, replace=False)
        length = np.linalg.norm(
            world.component(ids[a], Position).value - world.component(ids[b], Position).value
        )
        rest = length / rng.uniform(*stretch)
        world.connect(ids[a], ids[b], rng.uniform(1.0, 100.0), rest, bungee=s % bungee_every == 0)
    return world


def test_spring_differential_matches_central_differences_when_stretched():
    rng = np.random.default_rng(1)
    assert_matches_central_difference(random_springs(rng, 12, (1.05, 3.0)), "springs", rng)


def test_anchor_differential_matches_central_differences_when_stretched():
    rng = np.random.default_rng(2)
    world = World(gravity=(0.0, 0.0, 0.0))
    for i in range(10):
        p = rng.normal(size=3)
        point = p + rng.normal(size=3)
        rest = np.linalg.norm(p - point) / rng.uniform(1.05, 3.0)
        anchor = Anchor(
            point, stiffness=rng.uniform(1.0, 100.0), rest_length=rest, bungee=i % 2 == 0
        )
        world.spawn_particle(p, (0.0, 0.0, 0.0), 1.0, anchor)
    assert_matches_central_difference(world, "anchors", rng)


def test_buoyancy_differential_matches_central_differences_in_the_partial_zone():
    rng = np.random.default_rng(3)
    world = World(gravity=G)
    for _ in range(8):
        s, surface = rng.uniform(0.1, 0.5), rng.uniform(-1.0, 1.0)
        z = surface + rng.uniform(-0.9, 0.9) * s  # strictly inside (h - s, h + s)
        buoy = Buoyancy(volume=rng.uniform(1e-3, 1e-2), max_depth=s, liquid_height=surface)
        world.spawn_particle((rng.normal(), rng.normal(), z), (0.0, 0.0, 0.0), 1.0, buoy)
    assert_matches_central_difference(world, "buoyancy", rng, eps=1e-7)
    e = rng.normal(size=world.positions.shape)
    assert np.all(differential(world, "buoyancy", e)[:, :2] == 0.0)  # only z depends on z


def test_buoyancy_differential_is_zero_out_of_the_partial_zone():
    world = World(gravity=G)
    for z in (-2.0, 2.0):  # fully under, dry
        buoy = Buoyancy(volume=1e-2, max_depth=0.5)
        world.spawn_particle((0.0, 0.0, z), (0.0, 0.0, 0.0), 1.0, buoy)
    assert np.all(differential(world, "buoyancy", np.ones((2, 3))) == 0.0)


def test_compressed_spring_keeps_axial_stiffness_and_drops_transverse():
    # Along u the central difference is the exact -k e; across it the exact derivative would be
    # -k (1 - l/L) e > 0 (indefinite), which the definiteness fix clamps to zero.
    world = World(gravity=(0.0, 0.0, 0.0))
    a = world.spawn_particle((0.0, 0.0, 0.0))
    b = world.spawn_particle((0.6, 0.0, 0.0))
    world.connect(a, b, stiffness=10.0, rest_length=1.0)
    axial = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    expected = central_difference(world, "springs", axial, 1e-6)
    assert np.allclose(differential(world, "springs", axial), expected, rtol=1e-8, atol=0)
    assert np.allclose(expected, [[-20.0, 0, 0], [20.0, 0, 0]], rtol=1e-8)
    transverse = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
    assert np.all(differential(world, "springs", transverse) == 0.0)


def test_slack_bungee_and_zero_length_spring_differentials():
    world = World(gravity=(0.0, 0.0, 0.0))
    ids = [world.spawn_particle((0.0, 0.0, 0.0)) for _ in range(4)]
    world.component(ids[1], Position).value[:] = (0.5, 0.0, 0.0)
    world.connect(ids[0], ids[1], stiffness=7.0, rest_length=1.0, bungee=True)  # slack: nothing
    world.connect(ids[2], ids[3], stiffness=3.0, rest_length=0.0)  # L = 0, l = 0: -k I
    e = np.arange(12.0).reshape(4, 3)
    out = differential(world, "springs", e)
    assert np.all(np.isfinite(out))
    assert np.all(out[:2] == 0.0)
    assert np.allclose(out[2], -3.0 * (e[2] - e[3])) and np.allclose(out[3], -out[2])


# --- the oscillator: order, damping ---------------------------------------------------------------


def test_registered_with_its_class_attributes():
    cls = integrator_class("implicit-euler")
    assert cls.convergence_order == 1 and cls.stable_omega_dt == math.inf and cls.summary


def test_order_one_on_oscillator_and_error_tends_to_zero(observed_order):
    errors = []
    for i in range(4):
        world = oscillator("implicit-euler")
        world.run(round(1.0 / (1e-3 / 2**i)), 1e-3 / 2**i)
        errors.append(abs(world.positions[0, 0] - math.cos(1.0)))  # x0 = 1 m, omega = 1 rad/s
    assert np.all(np.abs(observed_order(errors) - 1.0) < 0.1), errors
    assert errors[-1] < 1e-4 and errors[-1] < errors[0] / 7


@pytest.mark.parametrize("z", [0.3, 1.0, 3.0])
def test_energy_decays_by_one_over_one_plus_z_squared_each_step(z):
    # Backward Euler on x'' = -x: (x1, v1) = (x0 + z v0, v0 - z x0) / (1 + z^2), so the energy
    # x^2 + v^2 shrinks by exactly 1 / (1 + z^2) per step. At z = 1 the particle lands exactly on
    # its anchor at step 2, where only the zero-rest-length differential (-k I) keeps it implicit.
    world = oscillator("implicit-euler")
    energies = [(world.view.kinetic_energy() + world.view.potential_energy())]
    for _ in range(30):
        world.step(z)
        energies.append(world.view.kinetic_energy() + world.view.potential_energy())
    ratios = np.array(energies[1:]) / np.array(energies[:-1])
    assert np.allclose(ratios, 1.0 / (1.0 + z * z), rtol=1e-9, atol=0)


def test_hanging_mass_settles_at_m_g_over_k():
    k, m, rest = 50.0, 2.0, 0.5
    world = World(gravity=G, integrator="implicit-euler")
    bob = world.spawn_particle((0.3, 0.0, -0.4), mass=m)  # off-axis: swings as it settles
    world.add_component(bob, Anchor((0.0, 0.0, 0.0), stiffness=k, rest_length=rest))
    world.run(400, 0.2)  # omega dt = 1 on the bounce
    extension = np.linalg.norm(world.positions[0]) - rest
    assert extension == pytest.approx(m * 9.807 / k, abs=1e-9)
    assert np.allclose(world.positions[0, :2], 0.0, atol=1e-9)
    assert np.allclose(world.velocities[0], 0.0, atol=1e-9)


# --- stiff cloth: stable far beyond the explicit limit -------------------------------------------


def cloth(integrator: str, n: int = 10, k: float = 1e4, m: float = 0.01, a: float = 0.1) -> World:
    """An n x n sheet, horizontal at z = 0, spacing ``a`` m, structural and shear springs of
    stiffness ``k`` N/m, particles of ``m`` kg, the two corners of row 0 immovable; gravity."""
    world = World(gravity=G, integrator=integrator)
    ids = {}
    for r in range(n):
        for c in range(n):
            mass = math.inf if r == 0 and c in (0, n - 1) else m
            ids[r, c] = world.spawn(Position(c * a, r * a, 0.0), Mass(mass))
    for r in range(n):
        for c in range(n):
            for dr, dc in ((0, 1), (1, 0), (1, 1)):
                if r + dr < n and c + dc < n:
                    world.connect(ids[r, c], ids[r + dr, c + dc], k)
            if r + 1 < n and c >= 1:
                world.connect(ids[r, c], ids[r + 1, c - 1], k)
    return world


def scaled_stiffness(world: World) -> np.ndarray:
    """-M^-1/2 K M^-1/2 over the movable degrees of freedom, assembled column by column; its
    eigenvalues are the squared angular frequencies, rad^2/s^2."""
    columns = world.view.columns
    n = columns.count
    s = np.repeat(np.sqrt(columns.inverse_mass), 3)
    unit = np.eye(3 * n)
    k = np.column_stack(
        [differential(world, "springs", unit[j].reshape(n, 3)).ravel() for j in range(3 * n)]
    )
    free = s > 0
    return -(s[:, None] * k * s[None, :])[np.ix_(free, free)]


def test_stiff_cloth_is_stable_at_fifty_times_the_explicit_limit():
    world = cloth("implicit-euler")
    a = scaled_stiffness(world)
    omega_gershgorin = math.sqrt(np.abs(a).sum(axis=1).max())  # >= the largest omega
    omega_max = math.sqrt(np.linalg.eigvalsh(a).max())
    assert omega_max <= omega_gershgorin
    dt = 50 * 2.0 / omega_gershgorin  # 50 x the Gershgorin-bounded explicit limit
    assert omega_max * dt > 80.0  # and so well beyond the true one (about 88 here)
    start = world.positions.copy()
    springs = model(world, "springs")
    for _ in range(200):
        world.step(dt)
    moved = np.linalg.norm(world.positions - start, axis=1)
    assert np.all(np.isfinite(world.positions)) and moved.max() < 3.0
    assert moved.max() > 0.5  # it fell and swung: not frozen
    lengths = np.linalg.norm(
        world.positions[springs.table.a] - world.positions[springs.table.b], axis=1
    )
    assert np.all(
        np.abs(lengths / springs.table.field("rest_length") - 1.0) < 0.02
    )  # no tearing or crumpling

    explicit = cloth("semi-implicit-euler")
    with pytest.raises(BlowUpError):
        explicit.run(200, dt)


# --- conservation and immovable particles --------------------------------------------------------


def test_momentum_conserved_with_internal_springs():
    rng = np.random.default_rng(4)
    world = random_springs(rng, 20, (0.6, 1.6))  # stretched, compressed and slack springs
    world.integrator = "implicit-euler"
    world.velocities = rng.normal(size=(20, 3)) + np.array([1.0, -2.0, 0.5])
    mass = world.view.columns.mass[:, None]
    p0 = (mass * world.velocities).sum(axis=0)
    scale = np.abs(mass * world.velocities).sum()
    integrator = world.view.active_integrator()
    iterations, worst = 0, 0.0
    for _ in range(100):
        world.step(0.5)  # omega dt up to ~ 7
        iterations += integrator.iterations
        worst = max(worst, integrator.residual)
    assert iterations > 300  # a real multi-iteration solve, not a trivial one
    assert worst <= 1e-10  # every solve met the default tolerance
    p1 = (mass * world.velocities).sum(axis=0)
    assert np.abs(p1 - p0).max() < 1e-12 * scale


def test_immovable_particles_stay_exactly_put():
    world = World(gravity=G, integrator="implicit-euler")
    left = world.spawn_particle((0.0, 0.0, 0.0), mass=math.inf)
    right = world.spawn_particle((1.0, 0.0, 0.0), mass=math.inf)
    chain = [world.spawn_particle((x, 0.0, 0.0), mass=0.1) for x in (0.25, 0.5, 0.75)]
    for a, b in zip([left, *chain], [*chain, right], strict=True):
        world.connect(a, b, stiffness=20.0, rest_length=0.2)
    world.add_component(left, Anchor((0.0, 0.0, 1.0), stiffness=100.0, rest_length=0.0))
    world.add_component(right, Buoyancy(volume=1.0, max_depth=0.5))
    fixed = world.view.rows([left, right])
    start = world.positions.copy()
    world.run(50, 0.05)
    assert np.array_equal(world.positions[fixed], start[fixed])
    assert np.all(world.velocities[fixed] == 0.0)
    assert np.abs(world.positions - start).max() > 0.05  # the chain moved


# --- forces without a differential are explicit ---------------------------------------------------


def test_without_differentials_it_is_semi_implicit_euler():
    # Gravity and drag have no differential: K = 0, dv = h f0 / m, x1 = x0 + h v1, which is
    # semi-implicit Euler; the only difference is dv computed as S (h S f0), not h f0 / m.
    def final(integrator: str) -> np.ndarray:
        world = World(gravity=G, integrator=integrator)
        world.spawn(Position(0.0, 0.0, 10.0), Velocity(3.0, 0.0, 20.0), Mass(2.0), Drag(0.1, 0.05))
        world.run(100, 0.01)
        assert world.view.evaluator.evaluations == 100  # one per step: the force stage's
        return world.positions[0].copy()

    assert np.allclose(final("implicit-euler"), final("semi-implicit-euler"), rtol=1e-13, atol=0)
