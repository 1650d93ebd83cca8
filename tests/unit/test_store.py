"""Worlds that change: structural changes cost what changed, and never change a live bit.

The promise under test: a world that reached its live entities through any sequence of spawns
and despawns steps bit for bit like a world built from scratch with the same entities,
components and state in the same relative id order.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from motes.components import (
    Anchor,
    Buoyancy,
    Damping,
    Drag,
    Gravitating,
    Mass,
    Position,
    Spring,
    Velocity,
)
from motes.ecs import Stage, UnknownEntityError, World

RNG = np.random.default_rng(12)


def churned(seed: int = 5) -> tuple[World, dict[int, dict]]:
    """A world with every kind of model, changed by spawns, despawns, edits and new springs;
    and, per surviving particle id, what a from-scratch world needs to rebuild it."""
    rng = np.random.default_rng(seed)
    world = World(gravitational_constant=1.0, softening=0.1)
    ids = world.spawn_particles(rng.normal(0.0, 1.0, (60, 3)), rng.normal(0.0, 0.1, (60, 3)),
                                rng.uniform(0.5, 2.0, 60), dampings=0.9,
                                drags=(0.01, 0.001), gravitating=rng.random(60) < 0.2)  # fmt: skip
    world.add_many(ids[::3], Anchor, {"point": rng.normal(0, 1, (20, 3)), "stiffness": 5.0})
    world.add_many(ids[1::4], Buoyancy, {"volume": 1e-3, "max_depth": 0.1})
    world.connect_many(ids[:-1], ids[1:], 20.0)
    world.step(0.01)
    world.despawn_many(ids[5:25:2])  # holes, and springs gone with their particles
    fresh = world.spawn_particles(rng.normal(0.0, 1.0, (7, 3)), masses=1.5, drags=(0.02, 0.0))
    world.connect_many(fresh[:-1], fresh[1:], 30.0)  # new springs, ids above the others
    world.connect(int(fresh[0]), int(ids[0]), 15.0)
    world.add_component(int(ids[2]), Gravitating())
    world.component(int(ids[1]), Drag).k1 = 0.05  # a parameter edit
    world.remove_component(int(ids[4]), Damping)
    world.step(0.01)
    return world, snapshot(world)


def snapshot(world: World) -> dict[int, dict]:
    """Everything about each live particle, keyed by id (state and components)."""
    out = {}
    for entity in world.entity_ids.tolist():
        entry = {"position": world.component(entity, Position).value.copy(),
                 "velocity": world.component(entity, Velocity).value.copy(),
                 "mass": world.component(entity, Mass).kg}  # fmt: skip
        for kind in (Anchor, Buoyancy, Damping, Drag, Gravitating):
            if world.has(entity, kind):
                entry[kind] = world.component(entity, kind).field_values()
        out[entity] = entry
    return out


def rebuilt(old: World, particles: dict[int, dict]) -> World:
    """A fresh world with the same particles, components and springs, in the same id order."""
    world = World(gravitational_constant=1.0, softening=0.1)
    new_id = {}
    for entity, entry in sorted(particles.items()):
        components = [Position(entry["position"]), Velocity(entry["velocity"]), Mass(entry["mass"])]
        for kind in (Anchor, Buoyancy, Damping, Drag):
            if kind in entry:
                components.append(kind(**entry[kind]))
        if Gravitating in entry:
            components.append(Gravitating())
        new_id[entity] = world.spawn(*components)
    for _, spring in old.query(Spring):
        world.connect(new_id[spring.a], new_id[spring.b], spring.stiffness, spring.rest_length)
    return world


def test_a_churned_world_steps_bit_for_bit_like_one_built_from_scratch():
    world, particles = churned()
    fresh = rebuilt(world, particles)
    assert not world._entities.store.in_id_order()  # holes were reused: rows out of id order
    for _ in range(50):
        world.step(0.01)
        fresh.step(0.01)
    assert np.array_equal(world.positions, fresh.positions)
    assert np.array_equal(world.velocities, fresh.velocities)
    out_a, out_b = np.zeros((world.view.columns.count, 3)), np.zeros((fresh.view.columns.count, 3))
    world.view.evaluator(world.view.columns.state, out_a)
    fresh.view.evaluator(fresh.view.columns.state, out_b)
    assert np.array_equal(out_a[world.view.live_rows()], out_b[fresh.view.live_rows()])


@pytest.mark.parametrize("bulk", [True, False])
def test_a_world_churned_frame_after_frame_steps_like_one_built_from_scratch(bulk):
    """The churning frames' own path (despawns then spawns of particles, nothing else: one
    kernel for the store and one per table), in bulk or one call each, keeps the promise."""
    rng = np.random.default_rng(8)
    world = World()
    ids = world.spawn_particles(rng.normal(0, 1, (80, 3)), rng.normal(0, 1, (80, 3)), 0.5,
                                drags=(0.01, 0.002), dampings=0.95)  # fmt: skip
    queue = [ids[i : i + 10] for i in range(0, 80, 10)]
    for frame in range(30):
        gone = queue.pop(int(rng.integers(0, len(queue))))
        n = int(rng.integers(5, 15))  # the live count wanders, so tables grow and shrink
        x, v, m = rng.normal(0, 1, (n, 3)), rng.normal(0, 1, (n, 3)), 0.5 + 0.01 * frame
        if bulk:
            world.despawn_many(gone)
            made = world.spawn_particles(x, v, m, drags=(0.01, 0.002), dampings=0.95)
        else:
            for entity in gone.tolist():
                world.despawn(entity)
            given = [(Position(p), Velocity(u), Mass(m), Drag(0.01, 0.002), Damping(0.95))
                     for p, u in zip(x, v, strict=True)]  # fmt: skip
            made = np.array([world.spawn(*components) for components in given])
        queue.append(made)
        world.step(0.01)
        if not bulk:  # the components given to spawn() became live faces of the world
            position, _, mass, drag, _ = given[-1]
            row = world.view.rows(made[-1])
            assert np.array_equal(position.value, world.view.columns.state.position[row])
            assert mass.kg == m and drag.k2 == 0.002
    assert not world._entities.store.in_id_order()
    fresh = rebuilt(world, snapshot(world))
    for _ in range(20):
        world.step(0.01)
        fresh.step(0.01)
    assert np.array_equal(world.positions, fresh.positions)
    assert np.array_equal(world.velocities, fresh.velocities)


def test_the_same_script_twice_gives_the_same_bits():
    first, _ = churned()
    again, _ = churned()
    first.run(30, 0.01)
    again.run(30, 0.01)
    assert np.array_equal(first.positions, again.positions)
    assert np.array_equal(first.entity_ids, again.entity_ids)


def test_bulk_and_one_at_a_time_spawns_give_the_same_bits():
    positions, velocities = RNG.normal(0, 1, (40, 3)), RNG.normal(0, 1, (40, 3))
    masses = RNG.uniform(0.5, 2.0, 40)
    bulk, single = World(), World()
    ids = bulk.spawn_particles(positions, velocities, masses, drags=(0.1, 0.01), dampings=0.8)
    bulk.connect_many(ids[:-1], ids[1:], 50.0)
    made = [single.spawn(Position(p), Velocity(v), Mass(m), Drag(0.1, 0.01), Damping(0.8))
            for p, v, m in zip(positions, velocities, masses.tolist(), strict=True)]  # fmt: skip
    for a, b in itertools.pairwise(made):
        single.connect(a, b, 50.0)  # rest length: the current distance, computed the same way
    assert made == ids.tolist()
    bulk.run(40, 0.005)
    single.run(40, 0.005)
    assert np.array_equal(bulk.positions, single.positions)


def test_despawning_a_particle_takes_its_springs_and_a_spring_leaves_its_particles():
    world = World(gravity=(0, 0, 0))
    a, b, c = world.spawn_particles([[0, 0, 0], [1, 0, 0], [2, 0, 0]]).tolist()
    ab, bc = world.connect(a, b, 1.0), world.connect(b, c, 1.0)
    world.despawn(ab)
    assert world.particle_count() == 3 and [e for e, _ in world.query(Spring)] == [bc]
    world.despawn(c)
    assert world.query(Spring) == [] and world.entity_ids.tolist() == [a, b]
    with pytest.raises(UnknownEntityError):
        world.component(bc, Spring)


def test_ids_only_grow_and_are_never_reused():
    world = World()
    first = world.spawn_particles(np.zeros((5, 3)))
    world.despawn_many(first)
    again = world.spawn_particles(np.zeros((5, 3)))
    assert again.min() > first.max()
    assert world.entity_ids.tolist() == again.tolist()


@pytest.mark.parametrize(
    "use",
    [
        lambda w, e: w.component(e, Position),
        lambda w, e: w.connect(e, int(w.entity_ids[0]), 1.0),
        lambda w, e: w.add_component(e, Drag(1.0)),
        lambda w, e: w.remove_component(e, Drag),
        lambda w, e: w.despawn(e),
        lambda w, e: w.view.rows([e]),
        lambda w, e: w.despawn_many([e]),
    ],
)
def test_a_despawned_id_fails_clearly_and_changes_nothing(use):
    world = World()
    _, gone = world.spawn_particles(np.zeros((2, 3)), drags=(1.0, 0.0)).tolist()
    world.despawn(gone)
    before = world.entity_ids.copy()
    with pytest.raises(UnknownEntityError, match=rf"entity {gone}\b") as caught:
        use(world, gone)
    assert isinstance(caught.value, KeyError)
    assert str(caught.value).startswith(f"entity {gone} is not in this world")
    assert np.array_equal(world.entity_ids, before)


def test_an_unknown_id_fails_like_a_despawned_one():
    with pytest.raises(UnknownEntityError, match="entity 999"):
        World().component(999, Position)


class Reaper:
    """A user system that despawns the first particle, during the force stage."""

    name, stage, order = "reaper", Stage.FORCE, 5

    def __init__(self, world: World) -> None:
        self.world = world
        self.seen: list[int] = []

    def accumulate(self, position, velocity, force):
        self.seen.append(self.world.particle_count())  # the structure the step began with
        if self.world.particle_count() == 3:
            self.world.despawn(int(self.world.entity_ids[0]))
            self.seen.append(self.world.particle_count())  # still 3: the change is queued


def test_changes_made_during_a_step_are_applied_at_its_end():
    world = World(gravity=(0, 0, 0))
    world.spawn_particles(np.zeros((3, 3)))
    reaper = Reaper(world)
    world.add_system(reaper)
    world.step(0.01)
    assert reaper.seen == [3, 3]
    assert world.particle_count() == 2
    world.step(0.01)
    assert reaper.seen == [3, 3, 2]


def test_positions_are_a_read_only_snapshot_before_and_after_a_despawn():
    """One behaviour whatever the rows' order: a copy made at each read that a write to raises
    on and later changes leave alone; assigning writes the live particles in id order."""
    world = World()
    ids = world.spawn_particles(np.arange(12.0).reshape(4, 3), velocities=np.ones((4, 3)))
    for gone in (None, 1):
        if gone is not None:
            world.despawn(int(ids[gone]))  # a hole: the rows leave id order
            ids = np.delete(ids, gone)
        for name in ("positions", "velocities", "entity_ids"):
            snapshot = getattr(world, name)
            assert not snapshot.flags.writeable
            with pytest.raises(ValueError):
                snapshot[0] = 1
        before = world.positions
        moved = before + 10.0 * np.arange(1.0, ids.shape[0] + 1.0)[:, None]
        world.positions = moved
        assert np.array_equal(before, moved - 10.0 * np.arange(1.0, ids.shape[0] + 1.0)[:, None])
        rows = world.view.rows(ids)
        assert np.array_equal(world.view.columns.state.position[rows], moved)  # in id order
        world.velocities = (0.0, 0.0, -1.0)  # one for all
        assert np.array_equal(world.velocities, np.tile([0.0, 0.0, -1.0], (ids.shape[0], 1)))
        assert np.array_equal(world.entity_ids, ids)
    with pytest.raises(ValueError, match="positions: expected 3 rows of 3"):
        world.positions = np.zeros((4, 3))


def test_compaction_keeps_every_bit_and_puts_rows_back_in_id_order():
    world, particles = churned()
    before = world.positions.copy()
    world.view.compact()
    assert world._entities.store.in_id_order()
    assert np.array_equal(world.positions, before)
    fresh = rebuilt(world, particles)
    world.run(20, 0.01)
    fresh.run(20, 0.01)
    assert np.array_equal(world.positions, fresh.positions)


def test_a_parameter_edit_writes_one_table_entry_and_reaches_the_next_step():
    world = World(gravity=(0, 0, 0))
    a, b = world.spawn_particles([[0.0, 0, 0], [2.0, 0, 0]]).tolist()
    spring = world.component(world.connect(a, b, 1.0, 1.0), Spring)
    out = np.zeros((2, 3))
    world.view.evaluator(world.view.columns.state, out)
    assert out[0, 0] == 1.0
    spring.stiffness = 3.0
    world.view.evaluator(world.view.columns.state, out)
    assert out[0, 0] == 3.0 and spring.a == a and spring.b == b
    with pytest.raises(ValueError, match="ends cannot change"):
        spring.a = b


@pytest.mark.slow
def test_a_million_particle_world_is_built_without_a_python_object_a_particle():
    """A bulk spawn makes no Python object per particle (what made big worlds slow to build and
    the garbage collector slow to run); counted, not timed (benchmarks/ time it)."""
    import gc

    World().spawn_particles(np.zeros((10, 3)), masses=1.0)  # the spawn's kernels, compiled
    world = World()
    gc.collect()
    before = len(gc.get_objects())
    world.spawn_particles(np.zeros((1_000_000, 3)), masses=1.0)
    made = len(gc.get_objects()) - before
    assert made < 1_000, made  # one a particle would be 1,000,000
    world.step(1 / 60)
    assert world.particle_count() == 1_000_000
    assert world.positions[0, 2] == pytest.approx(-9.807 / 3600)


def test_advance_takes_the_fixed_steps_real_time_covers_and_keeps_the_rest():
    world = World(gravity=(0, 0, -10.0))
    world.spawn_particles([[0.0, 0.0, 0.0]])
    dt = 0.01
    alpha = world.advance(0.025, dt=dt)
    assert world.frame == 2 and alpha == pytest.approx(0.5)
    alpha = world.advance(0.006, dt=dt)  # 0.005 left + 0.006 = 0.011: one more step
    assert world.frame == 3 and alpha == pytest.approx(0.1)
    assert world.advance(0.0) == pytest.approx(0.1)  # dt stays the last one
    assert world.advance(1.0, max_steps=8) < 1.0 and world.frame == 11  # a slow frame: capped


def test_interpolated_positions_blend_the_last_two_steps_for_particles_in_both():
    world = World(gravity=(0, 0, 0))
    (first,) = world.spawn_particles([[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]]).tolist()
    world.advance(0.02, dt=0.01)  # x: 0.01, then 0.02
    world.spawn_particles([[5.0, 0.0, 0.0]])
    drawn = world.interpolated_positions(0.25)
    assert drawn[0, 0] == pytest.approx(0.0125)  # 0.75 * 0.01 + 0.25 * 0.02
    assert drawn[1, 0] == 5.0  # new since the last step: drawn where it is
    assert world.entity_ids[0] == first
