"""The ECS facade: columns as views, rebuilds, the schedule's fixed order, composing in code."""

from __future__ import annotations

import itertools
import math
import random

import numpy as np
import pytest

from motes.components import Anchor, Drag, Gravitating, Mass, Position, Radius, Spring, Velocity
from motes.ecs import Stage, World, registry
from motes.ecs.schedule import Schedule


def chain_world(n: int = 6) -> World:
    world = World(integrator="velocity-verlet")
    ids = [world.spawn_particle((i * 0.5, 0.0, 0.0), mass=1.0 + 0.1 * i) for i in range(n)]
    world.add_component(ids[0], Anchor((0, 0, 0), 100.0, 0.0))
    for a, b in itertools.pairwise(ids):
        world.connect(a, b, stiffness=80.0, rest_length=0.4)
    return world


def test_components_are_views_of_the_columns():
    world = World()
    e = world.spawn_particle((1.0, 2.0, 3.0))
    world.step(0.01)
    position = world.component(e, Position)
    assert np.shares_memory(position.value, world.view.columns.state.position)
    position.value[2] = 100.0  # writing the component writes the column
    assert world.positions[0, 2] == 100.0
    world.step(0.01)
    assert position.value[2] == world.positions[0, 2] < 100.0


def test_rows_follow_entity_ids_and_rebuild_on_structure_change():
    world = World(gravity=(0, 0, 0))
    a = world.spawn_particle((0, 0, 0))
    b = world.spawn_particle((1, 0, 0), velocity=(1, 0, 0))
    world.step(0.1)
    columns = world.view.columns
    c = world.spawn_particle((2, 0, 0))
    assert world.view.columns is not columns  # rebuilt
    assert world.entity_ids.tolist() == [a, b, c]
    assert world.positions[1].tolist() == pytest.approx([1.1, 0, 0])  # state carried over
    world.despawn(b)
    assert world.entity_ids.tolist() == [a, c]


def test_unchanged_world_is_not_rebuilt():
    world = chain_world()
    world.step(0.001)
    columns = world.view.columns
    world.run(5, 0.001)
    assert world.view.columns is columns


def test_user_components_live_in_esper_beside_the_particle_store():
    class Tag:
        pass

    world = chain_world()
    tag = Tag()
    world.add_component(world.entity_ids[2], tag)
    other = world.spawn(Tag())  # not a particle: an entity of esper's only
    assert [e for e, _ in world.query(Tag)] == [int(world.entity_ids[2]), other]
    assert world.component(world.entity_ids[2], Tag) is tag
    assert world.particle_count() == 6


def test_parameter_edit_reaches_the_model():
    world = World(gravity=(0, 0, 0))
    a = world.spawn_particle((0, 0, 0))
    b = world.spawn_particle((2, 0, 0))
    spring = world.component(world.connect(a, b, stiffness=1.0, rest_length=1.0), Spring)
    out = np.zeros((2, 3))
    world.view.evaluator(world.view.columns.state, out)
    assert out[0, 0] == 1.0
    spring.stiffness = 3.0
    world.step(0.0)
    world.view.evaluator(world.view.columns.state, out)
    assert out[0, 0] == 3.0


def test_only_models_with_components_are_scheduled():
    world = World(gravity=(0, 0, 0))
    world.spawn_particle((0, 0, 0))
    names = [s.name for s in world.schedule]
    assert "springs" not in names and "pairwise-gravity" not in names
    assert "uniform-gravity" not in names  # zero gravity: nothing to do
    world.add_component(world.entity_ids[0], Gravitating())
    assert "pairwise-gravity" in [s.name for s in world.schedule]


def test_stages_run_in_named_order():
    world = chain_world()
    stages = [s.stage for s in world.schedule]
    assert stages == sorted(stages)
    assert [s.label for s in Stage] == ["clear", "force", "integrate", "constrain", "record"]


class Wind:
    """A user force system: a constant push along x."""

    stage = Stage.FORCE
    order = 0

    def __init__(self, name: str, push: float) -> None:
        self.name = name
        self.push = push

    def accumulate(self, position, velocity, force):
        force[:, 0] += self.push


class Probe:
    stage = Stage.RECORD
    order = 0

    def __init__(self, name: str) -> None:
        self.name = name
        self.seen: list[int] = []

    def observe(self, world):
        self.seen.append(world.frame)


def test_shuffled_registration_gives_identical_results(monkeypatch):
    def run(seed: int) -> np.ndarray:
        rng = random.Random(seed)
        systems = [Wind("wind-a", 0.1), Wind("wind-b", 1e-7), Wind("wind-c", 3.3), Probe("probe")]
        rng.shuffle(systems)
        builtin = list(registry.systems().items())
        rng.shuffle(builtin)
        monkeypatch.setattr(registry, "_SYSTEMS", dict(builtin))
        world = chain_world()
        for system in systems:
            world.add_system(system)
        world.run(200, 0.002)
        return world.positions.copy()

    reference = run(0)
    for seed in range(1, 6):
        assert np.array_equal(run(seed), reference)


def test_schedule_orders_by_stage_order_and_name_not_insertion():
    systems = [Probe("z"), Wind("b", 0), Wind("a", 0)]
    assert [s.name for s in Schedule(systems)] == ["a", "b", "z"]
    with pytest.raises(ValueError, match="already scheduled"):
        Schedule([Wind("a", 0), Wind("a", 1)])


def test_record_systems_see_every_frame():
    world = chain_world()
    probe = Probe("probe")
    world.add_system(probe)
    world.run(3, 0.001)
    assert probe.seen == [1, 2, 3]


def test_invalid_mass_is_rejected_when_made_and_when_edited():
    with pytest.raises(ValueError, match=r"^Mass\.kg: must be > 0 or inf, got -1\.0$"):
        Mass(-1.0)
    with pytest.raises(ValueError, match=r"^Mass\.kg: must be >= 5\.56e-309 \(1/m finite\)"):
        Mass(1e-310)  # its inverse would be inf
    world = World()
    mass = world.component(world.spawn(Position(0, 0, 0), Mass(2.0)), Mass)
    with pytest.raises(ValueError, match=r"got 0\.0"):
        mass.kg = 0.0
    assert mass.kg == 2.0


@pytest.mark.parametrize("bad", [-1.0, -1, 0, math.nan, -math.inf])
def test_an_edit_checks_plain_numbers_as_it_checks_numpy_ones(bad):
    # A plain float or int takes a shorter path than an array; both must store and refuse alike.
    world = World()
    mass = world.component(world.spawn(Position(0, 0, 0), Mass(2.0)), Mass)
    mass.kg = 3
    assert mass.kg == 3.0 and type(mass.kg) is float
    messages = []
    for value in (bad, np.float64(bad), np.array([bad])):
        with pytest.raises(ValueError) as caught:
            mass.kg = value
        messages.append(str(caught.value))
    assert len(set(messages)) == 1 and mass.kg == 3.0


def test_unknown_integrator_is_rejected():
    with pytest.raises(ValueError, match="unknown integrator 'leapfrog'"):
        World(integrator="leapfrog")


def test_worlds_are_independent_esper_worlds():
    one, two = World(), World()
    one.spawn_particle((0, 0, 0))
    assert one.particle_count() == 1 and two.particle_count() == 0


def test_gravity_is_replaced_not_mutated_so_the_model_follows():
    world = World(gravity=(0, 0, -9.807))
    world.spawn_particle((0, 0, 0), mass=2.0)
    with pytest.raises(ValueError, match="read-only"):
        world.gravity[2] = -15.0
    world.gravity = (0, 0, -15.0)
    out = np.zeros((1, 3))
    world.view.evaluator(world.view.columns.state, out)
    assert out[0].tolist() == [0.0, 0.0, -30.0]


def test_connect_grid_joins_right_then_down_neighbours_in_order():
    world = World(gravity=(0, 0, 0))
    ids = [world.spawn_particle((j, -i, 0)) for i in range(2) for j in range(3)]
    springs = [world.component(s, Spring) for s in world.connect_grid(ids, 3, 10.0)]
    pairs = [(s.a, s.b) for s in springs]
    assert len(pairs) == 2 * 2 * 3 - 2 - 3
    assert pairs[:3] == [(ids[0], ids[1]), (ids[0], ids[3]), (ids[1], ids[2])]
    assert all(s.rest_length == 1.0 for s in springs)  # each at its current length
    with pytest.raises(ValueError, match="do not fill rows"):
        world.connect_grid(ids[:5], 3, 10.0)


def test_the_constraint_version_moves_only_when_a_plane_rod_or_cable_comes_or_goes():
    """Systems cache what they gather of planes, rods and cables by this count: it must move on
    every way one comes or goes, and stay put for particles' churn."""
    from motes.components import Plane, Rod

    world = World()
    a, b, c = (int(i) for i in world.spawn_particles(np.eye(3), None, 1.0))
    seen = [world.view.constraint_version]

    def moved() -> bool:
        seen.append(world.view.constraint_version)
        return seen[-1] != seen[-2]

    world.despawn_many(world.spawn_particles(np.zeros((4, 3)), None, 1.0))
    assert not moved()
    plane = world.plane((0.0, 0.0, 1.0))
    assert moved()
    rod = world.rod(a, b)
    assert moved()
    world.cable(b, point=(0.0, 0.0, 5.0))
    assert moved()
    world.remove_component(plane, Plane)
    assert moved()
    world.add_component(plane, Plane((1.0, 0.0, 0.0)))
    assert moved()
    world.despawn(rod)
    assert moved()
    world.spawn(Rod(a, c, length=1.0))
    assert moved()
    world.despawn(b)  # takes its cable along
    assert moved()
    world.despawn(c)  # and the rod a-c
    assert moved()
    world.despawn(a)  # nothing joined to it any more
    assert not moved()


def test_spawn_of_part_of_a_particle_is_refused_naming_the_fix():
    """A Position and Velocity without a Mass would be an entity never simulated."""
    world = World()
    with pytest.raises(ValueError, match=r"without a Mass is never simulated: add Mass\(kg\)"):
        world.spawn(Position(0, 0, 0), Velocity(1, 0, 0))
    with pytest.raises(ValueError, match=r"a Mass without a Position .* add Position\(x, y, z\)"):
        world.spawn(Mass(1.0))
    assert world.particle_count() == 0 and world.view.next_id == 1  # nothing made, no id spent


def test_spawn_particle_takes_components_after_the_position():
    world = World()
    ball = world.spawn_particle((0, 0, 1), Radius(0.1), mass=2.0)
    legacy = world.spawn_particle((1, 0, 0), (0.5, 0, 0), 3.0, Drag(k1=0.1))
    moving = world.spawn_particle((2, 0, 0), Velocity(0, 1, 0), Radius(0.2))
    assert world.component(ball, Radius).metres == 0.1 and world.component(ball, Mass).kg == 2.0
    assert world.component(legacy, Mass).kg == 3.0 and world.component(legacy, Drag).k1 == 0.1
    assert world.velocities.tolist() == [[0, 0, 0], [0.5, 0, 0], [0, 1, 0]]
    assert world.component(moving, Mass).kg == 1.0


def test_bulk_calls_return_int64_ids():
    world = World()
    ids = world.spawn_particles(np.zeros((4, 3)))
    springs = world.connect_many(ids[:2], ids[2:], 1.0)
    grid = world.connect_grid(ids, 2, 1.0)
    assert all(a.dtype == np.int64 for a in (ids, springs, grid))
