"""Rods and cables solved exactly per connected component: ropes and chains keep their lengths at
game rates, a swinging chain keeps its energy to the integrator's own order, a violation the step
did not cause is corrected without becoming velocity, and bad structures get an answer, never a
NaN."""

from __future__ import annotations

import numpy as np
import pytest

from motes.components import Rod
from motes.ecs import World
from motes.ecs.schedule import Stage
from motes.scene.builtin import scene_path
from motes.systems.constraints.bond_solve import TOLERANCE


def rope(rods: int, link: float = 0.1, mass: float = 0.1, integrator: str = "semi-implicit-euler"):
    """``rods`` rods of ``link`` m between particles of ``mass`` kg, hung from the origin by
    the first and released horizontally along +x; returns the world and the rods' ids."""
    world = World(integrator=integrator)
    ids = world.spawn_particles([[link * (k + 1), 0.0, 0.0] for k in range(rods)], None, mass)
    bonds = [world.rod(int(ids[0]), point=(0.0, 0.0, 0.0))]
    bonds += [world.rod(int(ids[k]), int(ids[k - 1])) for k in range(1, rods)]
    return world, bonds


def worst_length_error(world: World) -> float:
    """The largest |length - l| / l over the world's rods, from the positions."""
    out = 0.0
    for _, rod in world.query(Rod):
        a = world.positions[world.view.rows([rod.a])][0]
        b = np.array(rod.point) if rod.b is None else world.positions[world.view.rows([rod.b])][0]
        out = max(out, abs(np.linalg.norm(a - b) - rod.length) / rod.length)
    return out


def solver(world: World):
    return world.schedule.stage(Stage.CONSTRAIN)[0]


@pytest.mark.parametrize("hz", [60, 120, 600])
def test_a_50_rod_rope_keeps_every_length_before_and_after_it_is_cut(hz):
    # The rope: at 60 Hz one Gauss-Seidel sweep left it 2.81 times its length.
    world, bonds = rope(50)
    dt = 1.0 / hz
    worst, capped = 0.0, 0
    for step in range(2 * hz):
        if step == hz:
            world.despawn(bonds[25])  # cut mid-rope after 1 s: the lower half falls free
        world.step(dt)
        worst = max(worst, worst_length_error(world))
        capped += solver(world).last.capped_components
    assert len(world.query(Rod)) == 49
    assert worst <= TOLERANCE
    assert capped == 0


@pytest.mark.parametrize("hz", [60, 120, 600])
def test_a_1000_rod_chain_keeps_every_length(hz):
    world, _ = rope(1000)
    reported = 0.0
    for _ in range(hz):
        world.step(1 / hz)
        reported = max(reported, solver(world).last.link_residual)
        assert solver(world).last.capped_components == 0
    assert worst_length_error(world) <= TOLERANCE
    assert reported <= TOLERANCE


def swinging_chain(integrator: str, dt: float, seconds: float = 10.0) -> np.ndarray:
    """Energy (J) of five rods of 0.2 m and unequal masses, hung from a point and released bent,
    after every step, minus the initial energy."""
    world = World(integrator=integrator)
    points, end = [], np.zeros(3)
    for k in range(5):
        angle = 0.5 * (1 + 0.3 * k)
        end = end + 0.2 * np.array([np.sin(angle), 0.0, -np.cos(angle)])
        points.append(end)
    ids = world.spawn_particles(np.array(points), None, [0.1, 0.3, 0.1, 0.2, 0.15])
    world.rod(int(ids[0]), point=(0.0, 0.0, 0.0))
    for k in range(1, 5):
        world.rod(int(ids[k]), int(ids[k - 1]))
    start = world.view.kinetic_energy() + world.view.potential_energy()
    energy = []
    for _ in range(round(seconds / dt)):
        world.step(dt)
        energy.append(world.view.kinetic_energy() + world.view.potential_energy() - start)
    return np.array(energy)


@pytest.mark.parametrize(
    ("integrator", "order"), [("semi-implicit-euler", 1), ("velocity-verlet", 2)]
)
def test_a_swinging_chain_keeps_its_energy_to_the_integrators_order(integrator, order):
    # SHAKE along the start directions and RATTLE are exact for the chain, so what remains is the
    # integrator's own energy error: it falls as dt^order (first order for semi-implicit Euler,
    # second for Verlet; measured ratios 2.003 and 4.000 per halving) and does not drift (the
    # mean over the last second equals the first second's within a few percent of the
    # oscillation). A solver that dissipated would show a drift and a ratio off the order.
    runs = [swinging_chain(integrator, dt) for dt in (1 / 300, 1 / 600)]
    swing = [np.max(np.abs(e)) for e in runs]
    assert swing[0] / swing[1] == pytest.approx(2.0**order, rel=0.05)
    for e, dt in zip(runs, (1 / 300, 1 / 600), strict=True):
        second = round(1.0 / dt)
        assert abs(e[-second:].mean() - e[:second].mean()) <= 0.05 * np.max(np.abs(e))


def test_the_rope_bridge_starts_stretched_and_gains_no_energy():
    # Its side cables start at 2.0 m for a length of 1.9 m. Projecting them in the first step and
    # feeding the 0.1 m into velocity gained 457 J in 0.01 s; pre-stabilisation corrects the
    # start without velocity, and with damping the energy only falls.
    world = World.from_scene(scene_path("rope-bridge"))
    start = world.view.kinetic_energy() + world.view.potential_energy()
    world.step(0.005)
    assert solver(world).last.prestabilised > 0
    assert solver(world).last.link_residual <= TOLERANCE
    highest = start
    for _ in range(400):
        world.step(0.005)
        highest = max(highest, world.view.kinetic_energy() + world.view.potential_energy())
        assert solver(world).last.prestabilised == 0  # the first step corrected it all
    assert highest <= start


def test_a_teleported_particle_is_pulled_back_without_velocity():
    # A chain hanging at rest; a game moves its middle particle 5 cm aside between steps. The
    # next step restores the lengths by moving the start positions, not by a 5 cm / dt kick.
    world, _ = rope(10)
    world.positions = [[0.0, 0.0, -0.1 * (k + 1)] for k in range(10)]
    world.step(1 / 60)
    moved = world.positions.copy()
    moved[4, 0] += 0.05
    world.positions = moved
    world.step(1 / 60)
    assert solver(world).last.prestabilised == 1
    assert worst_length_error(world) <= TOLERANCE
    assert np.max(np.abs(world.velocities)) <= 2 * 9.807 / 60  # what gravity alone gives


def test_cables_in_a_chain_go_slack_and_taut_without_pushing():
    # Two cables in series from a fixed point, both slack, the masses thrown up: the same bits
    # as without cables until one goes taut; then they catch them, never longer than their
    # lengths.
    tied, free = World(), World()
    for world in (tied, free):
        x = [[0.0, 0.0, -0.4], [0.0, 0.0, -0.8]]
        world.spawn_particles(x, [[0.0, 0.0, 1.0], [0.3, 0.0, 2.0]], 1.0)
    ids = tied.entity_ids
    tied.cable(int(ids[0]), point=(0.0, 0.0, 0.0), length=0.5)
    tied.cable(int(ids[1]), int(ids[0]), length=0.5)
    slack, taut = 0, 0
    for _ in range(600):
        tied.step(1 / 600)
        free.step(1 / 600)
        x = tied.positions
        assert np.linalg.norm(x[0]) <= 0.5 * (1 + TOLERANCE)
        assert np.linalg.norm(x[1] - x[0]) <= 0.5 * (1 + TOLERANCE)
        if solver(tied).last.taut_links == 0 and taut == 0:
            assert np.array_equal(tied.positions, free.positions)
            slack += 1
        elif solver(tied).last.taut_links:
            taut += 1
    assert slack > 10 and taut > 10


@pytest.mark.parametrize(
    "lengths", [(1.0, 1.0, 1.0), (1.0, 1.0, 3.0)], ids=["a triangle", "a loop that cannot close"]
)
def test_a_triangle_of_rods_closes_or_ends_at_the_least_squares_answer(lengths):
    # A loop: solved when it can close; when it cannot (3 > 1 + 1) the solve stops at its cap
    # with the damped least-squares positions, counted, and nothing is ever NaN.
    world = World(gravity=(0.0, 0.0, 0.0))
    ids = world.spawn_particles([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.9, 0.0]], None, 1.0)
    for (a, b), length in zip(((0, 1), (1, 2), (2, 0)), lengths, strict=True):
        world.rod(int(ids[a]), int(ids[b]), length=length)
    capped = 0
    for _ in range(100):
        world.step(1 / 60)
        capped += solver(world).last.capped_components
        assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
    if lengths == (1.0, 1.0, 1.0):
        assert capped == 0 and worst_length_error(world) <= TOLERANCE
    else:
        # Collinear, each error e = 1/3 m: the least of e1^2 + e2^2 + e3^2 (equal masses) with
        # (1 + e1) + (1 + e2) = 3 - e3.
        assert capped >= 100  # every step (pre-stabilisation and solve each count)
        x = world.positions
        sides = [np.linalg.norm(x[a] - x[b]) for a, b in ((0, 1), (1, 2), (2, 0))]
        assert sides == pytest.approx([4 / 3, 4 / 3, 8 / 3], abs=1e-6)
        assert np.max(np.abs(world.velocities)) <= 1e-3


def test_redundant_rods_are_solved():
    # Two rods of the same length over the same pair, and a straight chain pulled taut between
    # two fixed points: both make the linearised system singular; the ridge solves them.
    world = World()
    ids = world.spawn_particles([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.5, 0.0, 0.0]], None, 1.0)
    world.rod(int(ids[0]), point=(0.0, 0.0, 0.0))
    world.rod(int(ids[0]), int(ids[1]))
    world.rod(int(ids[0]), int(ids[1]))
    world.rod(int(ids[1]), int(ids[2]))
    world.rod(int(ids[2]), point=(2.0, 0.0, 0.0))
    for _ in range(120):
        world.step(1 / 60)
        assert solver(world).last.capped_components == 0
    assert worst_length_error(world) <= TOLERANCE
    assert np.all(np.isfinite(world.velocities))


def state(world: World) -> np.ndarray:
    return np.concatenate([world.positions, world.velocities])


@pytest.mark.parametrize("scene", ["rope", "rope-bridge"])
def test_a_restart_from_the_state_equals_the_unbroken_run(scene):
    # The direct solve keeps nothing from one step to the next (no warm start, no remembered
    # active set of cables): a world given the state of step 60 reproduces step 120 bit for
    # bit. The rope at 60 Hz takes the fallback projection on some steps; the bridge has loops
    # (the sparse elimination) and cables going slack and taut.
    def build() -> World:
        return rope(50)[0] if scene == "rope" else World.from_scene(scene_path(scene))

    dt = 1 / 60 if scene == "rope" else 0.005
    world = build()
    fallbacks = 0
    for _ in range(60):
        world.step(dt)
        fallbacks += solver(world).last.fallbacks
    x, v = world.positions.copy(), world.velocities.copy()
    world.run(60, dt)
    restarted = build()
    restarted.positions, restarted.velocities = x, v
    restarted.run(60, dt)
    assert np.array_equal(state(restarted), state(world))
    if scene == "rope":
        assert fallbacks > 0, "the test needs steps that take the fallback"


def test_contradictory_rods_over_one_pair_end_at_the_least_squares_answer():
    # Over-constrained and inconsistent: rods of 1.0 m and 1.2 m over the same pair of equal
    # masses, without gravity. No length satisfies both; the answer is the least of
    # (d - 1.0)^2 + (d - 1.2)^2, d = 1.1 m, reached without NaN and counted as capped.
    world = World(gravity=(0.0, 0.0, 0.0))
    ids = world.spawn_particles([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], None, 1.0)
    world.rod(int(ids[0]), int(ids[1]), length=1.0)
    world.rod(int(ids[0]), int(ids[1]), length=1.2)
    capped = 0
    for _ in range(60):
        world.step(1 / 60)
        capped += solver(world).last.capped_components
        assert np.all(np.isfinite(state(world)))
    x = world.positions
    assert np.linalg.norm(x[1] - x[0]) == pytest.approx(1.1, abs=1e-6)
    assert capped >= 60
    assert np.max(np.abs(world.velocities)) <= 1e-3
