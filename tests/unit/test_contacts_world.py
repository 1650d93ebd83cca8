"""The constrain stage in a world: API and checks, determinism, restart, threads, and a world
that got its rows by spawns and despawns stepping like one built from scratch."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from motes.components import Cable, ContactSettings, Mass, Plane, Position, Radius, Rod
from motes.ecs import World
from motes.ecs.errors import UnknownEntityError
from motes.ecs.schedule import Stage
from motes.systems.constraints import system as constraint_system

DT = 1 / 600
R = 0.05


def lattice(side: int, layers: int, seed: int = 1) -> np.ndarray:
    """A jittered lattice (spacing 0.11 m, z slowest) above z = 0."""
    rng = np.random.default_rng(seed)
    idx = np.stack(
        np.meshgrid(np.arange(side), np.arange(side), np.arange(layers), indexing="ij"), -1
    ).reshape(-1, 3)
    idx = idx[np.lexsort((idx[:, 0], idx[:, 1], idx[:, 2]))]
    x = np.column_stack(
        [(idx[:, 0] - (side - 1) / 2) * 0.11, (idx[:, 1] - (side - 1) / 2) * 0.11,
         0.06 + idx[:, 2] * 0.11]
    )  # fmt: skip
    return x + rng.uniform(-0.004, 0.004, x.shape)


def box(world: World, half: float = 0.45) -> None:
    for normal, offset in (((0, 0, 1), 0.0), ((1, 0, 0), -half), ((-1, 0, 0), -half),
                           ((0, 1, 0), -half), ((0, -1, 0), -half)):  # fmt: skip
        world.plane(normal, offset, restitution=0.2, friction=0.5)


def mixed_world(x: np.ndarray | None = None, v: np.ndarray | None = None) -> World:
    """A pile with friction and restitution, rods and cables among the particles (alone, a
    chain of two rods and a cable solved as one component, and a triangle of rods with a tail),
    a rod to a fixed point and one point particle: every kernel path at once."""
    world = World(contacts=ContactSettings(restitution=0.3, friction=0.4, iterations=2))
    box(world)
    x = lattice(8, 8) if x is None else x
    radii = np.full(x.shape[0], R)
    radii[-1] = 0.0  # a point
    ids = world.spawn_particles(x, v, 1.0, radii=radii)
    world.rod(int(ids[3]), int(ids[4]))
    world.cable(int(ids[100]), int(ids[164]), restitution=0.2)
    world.rod(int(ids[200]), int(ids[201]))
    world.rod(int(ids[300]), point=x[300] + 0.2)
    world.cable(int(ids[7]), int(ids[-1]))
    world.rod(int(ids[10]), int(ids[11]))
    world.rod(int(ids[11]), int(ids[12]))
    world.cable(int(ids[12]), int(ids[13]), restitution=0.3)
    for a, b in ((20, 21), (21, 28), (28, 20), (28, 36)):
        world.rod(int(ids[a]), int(ids[b]))  # a loop with a tail: the sparse elimination
    return world


def constraint(world: World):
    return world.schedule.stage(Stage.CONSTRAIN)[0]


def state(world: World) -> np.ndarray:
    return np.concatenate([world.positions, world.velocities])


def test_the_stage_runs_after_damping_and_before_recording():
    world = mixed_world()
    labels = world.schedule.describe()
    assert labels.index("integrate: semi-implicit-euler") < labels.index("constrain: contacts")
    assert labels.index("constrain: contacts") < labels.index("record: blow-up-guard")


def test_same_script_same_bits():
    a, b = mixed_world(), mixed_world()
    a.run(300, DT)
    b.run(300, DT)
    assert np.array_equal(state(a), state(b))


def threaded(two: bool, workers: int | None = None) -> np.ndarray:
    previous = numba.get_num_threads()
    if workers is not None:
        numba.set_num_threads(workers)
    try:
        world = mixed_world()
        world.step(DT)
        solver = constraint(world)
        assert solver.governor is not None
        solver.governor.pin(two)
        world.run(300, DT)
        return state(world)
    finally:
        numba.set_num_threads(previous)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba may use only one thread")
def test_one_and_two_threads_give_the_same_bits(monkeypatch):
    monkeypatch.setattr(constraint_system, "PARALLEL_MIN_SPHERES", 0)
    monkeypatch.setattr(constraint_system, "threads_pay", lambda: True)
    in_turn = threaded(False)
    assert np.array_equal(in_turn, threaded(True, workers=2))
    assert np.array_equal(in_turn, threaded(True, workers=1))  # the parallel kernels, 1 thread


def test_restart_from_the_state_is_bit_exact():
    # No cached impulses or warm starts: a new world given the state at step 100 reproduces
    # step 200 of the unbroken run.
    world = mixed_world()
    world.run(100, DT)
    x, v = world.positions.copy(), world.velocities.copy()
    world.run(100, DT)
    restarted = mixed_world()
    restarted.positions, restarted.velocities = x, v
    restarted.run(100, DT)
    assert np.array_equal(state(restarted), state(world))


def test_rows_out_of_id_order_step_like_a_world_built_from_scratch():
    # World A: 200 spheres, 20 despawned, 20 new ones spawned into the holes: their rows hold
    # higher ids than the rows after them. World B: the same particles (same relative id order,
    # same states) spawned in id order. The solve order depends on ids, not rows: same bits.
    x = lattice(6, 6)[:200]
    a = World(contacts=ContactSettings(friction=0.3, restitution=0.2))
    box(a)
    ids = a.spawn_particles(x, None, 1.0, radii=R)
    a.run(50, DT)
    a.despawn_many(ids[40:60])
    a.step(DT)
    new = a.spawn_particles(lattice(5, 1)[:20] + np.array([0.0, 0.0, 1.0]), None, 1.0, radii=R)
    a.step(DT)
    rows = a.view.rows(a.entity_ids)
    assert not np.all(np.diff(rows) > 0), "the test needs rows out of id order"
    b = World(contacts=ContactSettings(friction=0.3, restitution=0.2))
    box(b)
    b.spawn_particles(a.positions, a.velocities, 1.0, radii=R)
    assert len(new) == 20
    a.run(200, DT)
    b.run(200, DT)
    assert np.array_equal(state(a), state(b))


def test_steady_state_grows_nothing():
    # Once the pile has landed (its plane candidates peak about 0.23 s in), nothing grows.
    world = mixed_world()
    world.run(200, DT)
    grown = constraint(world).scratch.grow_events
    world.run(200, DT)
    assert constraint(world).scratch.grow_events == grown


def test_planes_rods_and_cables_are_entities():
    world = World()
    ground = world.plane((0.0, 0.0, 2.0), 0.5, restitution=0.5, friction=0.3)
    assert world.component(ground, Plane) == Plane((0.0, 0.0, 1.0), 0.5, 0.5, 0.3)
    a, b = world.spawn_particles([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    rod = world.rod(int(a), int(b))
    cable = world.cable(int(a), point=(3.0, 0.0, 1.0), restitution=0.1)
    assert world.component(rod, Rod).length == 1.0
    assert world.component(cable, Cable).length == 3.0
    assert [e for e, _ in world.query(Plane)] == [ground]
    # A plane given later joins the model at the next step.
    world.step(DT)
    world.despawn(rod)
    world.step(DT)
    assert [e for e, _ in world.query(Rod)] == []


def test_bad_values_are_refused_at_once():
    world = World()
    a, b = world.spawn_particles([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], masses=[np.inf, np.inf])
    free = int(world.spawn_particles([[2.0, 0.0, 0.0]])[0])
    with pytest.raises(ValueError, match="non-zero"):
        world.plane((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        world.plane((0.0, 0.0, 1.0), restitution=1.5)
    with pytest.raises(ValueError, match=">= 0"):
        world.plane((0.0, 0.0, 1.0), friction=-0.1)
    with pytest.raises(ValueError, match="two immovable"):
        world.rod(int(a), int(b))
    with pytest.raises(ValueError, match="exactly one"):
        Rod(free, 1, (0.0, 0.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="> 0"):
        world.rod(free, point=(2.0, 0.0, 0.0))  # length 0
    with pytest.raises(UnknownEntityError):
        world.rod(free, 999)
    with pytest.raises(ValueError, match=">= 1"):
        ContactSettings(iterations=0)
    with pytest.raises(ValueError, match=">= 0"):
        world.spawn_particles([[0.0, 0.0, 0.0]], radii=-1.0)
    with pytest.raises(TypeError):
        world.contacts = {"restitution": 0.5}  # type: ignore[assignment]
    assert world.particle_count() == 3


def test_spawn_particles_radii_is_the_radius_column():
    world = World()
    ids = world.spawn_particles(np.zeros((3, 3)), radii=[0.1, 0.0, 0.3])
    assert world.component(int(ids[2]), Radius).metres == 0.3
    single = World()
    for r in (0.1, 0.0, 0.3):
        single.spawn(Position(0.0, 0.0, 0.0), Mass(1.0), Radius(r))
    single.particle_count()  # applies the queued spawns
    assert np.array_equal(
        single.view.table(Radius).field("metres"), world.view.table(Radius).field("metres")
    )


def test_profile_times_the_constrain_stage():
    world = mixed_world()
    costs, _ = world.view.profile(3, DT)
    found = [c for c in costs if c.stage == "constrain"]
    assert len(found) == 1 and found[0].seconds > 0.0
    assert "spheres" in found[0].description
