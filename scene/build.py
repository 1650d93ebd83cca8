"""Building a :class:`~motes.ecs.World` from a validated :class:`~motes.scene.schema.Scene`.

The particles are spawned in one bulk call and their optional components added in one call per
kind, in file order (which is entity-id order), so a scene of a million particles builds at
numpy's speed; the springs follow in one call, then the planes, rods and cables, then the
emitters.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from motes.components import Anchor, Buoyancy, Damping, Drag, Emitter, Name, Payload, Radius
from motes.ecs.errors import SceneError
from motes.ecs.world import World
from motes.scene.schema import EmitterSpec, ParticleSpec, Scene, SpringSpec
from motes.systems.integrators.tolerance import AdaptiveTolerance

OPTIONAL = ((Anchor, "anchor"), (Buoyancy, "buoyancy"), (Drag, "drag"))
"""Per-particle optional tables of a scene file and the components they become."""


def build_world(scene: Scene) -> tuple[World, np.ndarray]:
    """A world for ``scene`` and its particles' entity ids (int64, in file order = row order)."""
    settings = scene.settings
    world = World(
        gravity=settings.gravity,
        integrator=settings.integrator,
        gravitational_constant=scene.gravitational_constant,
        softening=scene.softening,
        contacts=scene.contacts,
    )
    if settings.tolerance is not None:
        world.add_system(AdaptiveTolerance(settings.tolerance))
    try:
        if scene.ids:
            ids = build_with_ids(world, scene)
            _add_optional(world, scene, ids)
        else:
            ids = _spawn(world, scene.particles)
            _add_optional(world, scene, ids)
            _connect(world, scene, ids)
            add_constraints(world, scene, _by_name(scene, ids))
            for emitter in scene.emitters:
                world.spawn(_emitter(emitter), Name(emitter.name))
        world.view.columns  # noqa: B018  (build now, so that model errors surface before anything runs)
    except ValueError as error:
        raise SceneError(f"{scene.source}: {error}") from None
    return world, ids


def _spawn(world: World, specs: Sequence[ParticleSpec]) -> np.ndarray:
    """Spawn ``specs`` in one call; their ids (handed out in order)."""
    return world.spawn_particles(
        np.array([p.position for p in specs], dtype=np.float64).reshape(-1, 3),
        np.array([p.velocity for p in specs], dtype=np.float64).reshape(-1, 3),
        np.array([p.mass for p in specs], dtype=np.float64),
        gravitating=np.array([p.gravitating for p in specs], dtype=bool),
        names=[p.name for p in specs],
    )


def build_with_ids(world: World, scene: Scene) -> np.ndarray:
    """Spawn a scene whose entries carry ids, each with its own: entities in id order, a run of
    consecutive ids of one kind in one call, the ids between runs passed over."""
    groups: tuple[tuple[Any, ...], ...] = (
        scene.particles, scene.springs, scene.emitters, scene.planes, scene.rods, scene.cables,
    )  # fmt: skip
    entries = sorted(
        (entry.id or 0, kind, i)
        for kind, group in enumerate(groups)
        for i, entry in enumerate(group)
    )  # the schema checked that every entry has one
    index = {p.name: i for i, p in enumerate(scene.particles)}
    ids = np.zeros(len(scene.particles), dtype=np.int64)
    start = 0
    while start < len(entries):
        first, kind, _ = entries[start]
        end = start + 1
        while (
            end < len(entries)
            and entries[end][1] == kind
            and entries[end][0] == first + end - start
        ):
            end += 1
        run = [i for _, _, i in entries[start:end]]
        if first > world.view.next_id:
            world.view.skip_ids(first)
        if kind == 0:
            ids[run] = _spawn(world, [scene.particles[i] for i in run])
        elif kind == 1:
            springs = [scene.springs[i] for i in run]
            _connect_springs(world, springs, ids, index)
        elif kind == 2:
            for i in run:
                world.spawn(_emitter(scene.emitters[i]), Name(scene.emitters[i].name))
        else:
            by_name = {name: int(ids[i]) for name, i in index.items()}
            for i in run:
                _add_constraint(world, kind, groups[kind][i], by_name)
        start = end
    return ids


def _by_name(scene: Scene, ids: np.ndarray) -> dict[str, int]:
    return dict(zip(scene.particle_names(), ids.tolist(), strict=True))


def _add_optional(world: World, scene: Scene, ids: np.ndarray) -> None:
    specs = scene.particles
    damped = np.array([i for i, p in enumerate(specs) if p.damping != 1.0], dtype=np.int64)
    if damped.size:
        keep = np.array([specs[i].damping for i in damped.tolist()])
        world.add_many(ids[damped], Damping, {"keep_per_second": keep})
    spheres = np.array([i for i, p in enumerate(specs) if p.radius > 0.0], dtype=np.int64)
    if spheres.size:
        radii = np.array([specs[i].radius for i in spheres.tolist()])
        world.add_many(ids[spheres], Radius, {"metres": radii})
    for kind, key in OPTIONAL:
        have = [i for i, p in enumerate(specs) if getattr(p, key) is not None]
        if not have:
            continue
        tables = [getattr(specs[i], key) for i in have]
        columns = {name: np.array([t[name] for t in tables]) for name in tables[0]}
        world.add_many(ids[np.array(have, dtype=np.int64)], kind, columns)


def _connect(world: World, scene: Scene, ids: np.ndarray) -> None:
    if scene.springs:
        index = {p.name: i for i, p in enumerate(scene.particles)}
        _connect_springs(world, scene.springs, ids, index)


def _connect_springs(
    world: World, springs: Sequence[SpringSpec], ids: np.ndarray, index: dict[str, int]
) -> None:
    a = np.array([index[s.a] for s in springs], dtype=np.int64)
    b = np.array([index[s.b] for s in springs], dtype=np.int64)
    world.connect_many(
        ids[a], ids[b],
        np.array([s.stiffness for s in springs]),
        np.array([s.rest_length for s in springs]),
        np.array([s.bungee for s in springs]),
    )  # fmt: skip


def _emitter(spec: EmitterSpec) -> Emitter:
    payload: Any = None
    if spec.payload is not None:
        p = spec.payload
        payload = Payload(p.count, p.speed, p.lifetime, p.mass)
    drag = None if spec.drag is None else (spec.drag["k1"], spec.drag["k2"])
    return Emitter(
        spec.position, spec.rate, spec.speed, spec.spread, spec.lifetime, spec.mass,
        direction=spec.direction, drag=drag, seed=spec.seed, payload=payload,
    )  # fmt: skip


def add_constraints(world: World, scene: Scene, ids: dict[str, int]) -> None:
    """The scene's planes, rods and cables (checked already), in file order."""
    for kind, group in ((3, scene.planes), (4, scene.rods), (5, scene.cables)):
        for spec in group:
            _add_constraint(world, kind, spec, ids)


def _add_constraint(world: World, kind: int, spec: Any, ids: dict[str, int]) -> None:
    """Spawn a plane (``kind`` 3, a PlaneSpec), rod (4) or cable (5, BondSpecs)."""
    if kind == 3:
        world.plane(spec.normal, spec.offset, spec.restitution, spec.friction)
        return
    b = None if spec.b is None else ids[spec.b]
    if kind == 4:
        world.rod(ids[spec.a], b, point=spec.point, length=spec.length)
    else:
        world.cable(
            ids[spec.a], b, point=spec.point, length=spec.length, restitution=spec.restitution
        )
