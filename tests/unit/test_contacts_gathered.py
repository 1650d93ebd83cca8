"""The contact system gathers planes, rods and cables once per change of them, not per frame."""

from __future__ import annotations

import numpy as np

from motes.ecs import Stage, World
from motes.systems.constraints import system as constraint_system


def churning_bridge() -> tuple[World, list[np.ndarray]]:
    """Ten pendulums on rods over a ground plane, and sparks spawned and despawned each frame."""
    world = World(gravity=(0.0, 0.0, -9.807))
    world.plane((0.0, 0.0, 1.0))
    rng = np.random.default_rng(0)
    sparks = [world.spawn_particles(rng.uniform(1, 2, (5, 3)), None, 0.01) for _ in range(3)]
    bobs = world.spawn_particles(np.column_stack([np.arange(10.0), np.zeros(10), np.ones(10)]))
    for i, bob in enumerate(bobs.tolist()):  # after the first sparks: their rows move later
        world.rod(bob, point=(float(i), 1.0, 1.0))  # 1 m long
    return world, sparks


def test_churning_particles_does_not_gather_the_bonds_again(monkeypatch):
    world, sparks = churning_bridge()
    world.step(1e-3)
    calls: list[int] = []
    original = constraint_system.gather_bonds
    monkeypatch.setattr(constraint_system, "gather_bonds", lambda w: calls.append(1) or original(w))
    rng = np.random.default_rng(1)
    for _ in range(20):
        world.despawn_many(sparks.pop(0))
        sparks.append(world.spawn_particles(rng.uniform(1, 2, (5, 3)), None, 0.01))
        world.step(1e-3)
    assert calls == []
    world.rod(int(sparks[-1][0]), point=(0.0, 0.0, 3.0))
    world.step(1e-3)
    assert calls == [1]


def test_a_churned_world_solves_its_rods_at_the_rows_they_moved_to():
    """Rows move as particles come and go; the cached bonds are looked up by id each time, so
    every rod keeps its length (a stale row would pull some other particle)."""
    world, sparks = churning_bridge()
    rows_before = world_links(world)[0].a.copy()
    rng = np.random.default_rng(2)
    for _ in range(300):
        world.despawn_many(sparks.pop(0))
        sparks.append(world.spawn_particles(rng.uniform(1, 2, (5, 3)), None, 0.01))
        world.step(1e-3)
    world.view.compact()
    world.step(1e-3)
    links, ids = world_links(world)
    ends = world.view.columns.state.position[links.a]
    lengths = np.linalg.norm(ends - links.point, axis=1)
    assert not np.array_equal(links.a, rows_before)  # the bobs' rows did move
    assert ids.shape[0] == 10 and np.allclose(lengths, 1.0, rtol=1e-9, atol=0.0)


def world_links(world: World):
    (system,) = world.schedule.stage(Stage.CONSTRAIN)
    return system.gathered.bonds(world.view)
