"""Building a :class:`~motes.ecs.World` from a validated :class:`~motes.ecs.scene.schema.Scene`.

The particles are spawned in one bulk call and their optional components added in one call per
kind, in file order (which is entity-id order), so a scene of a million particles builds at
numpy's speed; the springs follow in one call, then the planes, rods and cables, then the
emitters.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motes.components import Anchor, Buoyancy, Damping, Drag, Emitter, Name, Payload, Radius
from motes.ecs.errors import SceneError
from motes.ecs.scene.schema import EmitterSpec, Scene
from motes.ecs.world import World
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
    specs = scene.particles
    try:
        ids = world.spawn_particles(
            np.array([p.position for p in specs], dtype=np.float64).reshape(-1, 3),
            np.array([p.velocity for p in specs], dtype=np.float64).reshape(-1, 3),
            np.array([p.mass for p in specs], dtype=np.float64),
            gravitating=np.array([p.gravitating for p in specs], dtype=bool),
            names=[p.name for p in specs],
        )
        _add_optional(world, scene, ids)
        _connect(world, scene, ids)
        add_constraints(world, scene, dict(zip(scene.particle_names(), ids.tolist(), strict=True)))
        for emitter in scene.emitters:
            world.spawn(_emitter(emitter), Name(emitter.name))
        world.columns  # noqa: B018  (build now, so that model errors surface before anything runs)
    except ValueError as error:
        raise SceneError(f"{scene.source}: {error}") from None
    return world, ids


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
    if not scene.springs:
        return
    index = {p.name: i for i, p in enumerate(scene.particles)}
    a = np.array([index[s.a] for s in scene.springs], dtype=np.int64)
    b = np.array([index[s.b] for s in scene.springs], dtype=np.int64)
    world.connect_many(
        ids[a], ids[b],
        np.array([s.stiffness for s in scene.springs]),
        np.array([s.rest_length for s in scene.springs]),
        np.array([s.bungee for s in scene.springs]),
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
    for plane in scene.planes:
        world.plane(plane.normal, plane.offset, plane.restitution, plane.friction)
    for rod in scene.rods:
        b = None if rod.b is None else ids[rod.b]
        world.rod(ids[rod.a], b, point=rod.point, length=rod.length)
    for cable in scene.cables:
        b = None if cable.b is None else ids[cable.b]
        world.cable(
            ids[cable.a], b, point=cable.point, length=cable.length, restitution=cable.restitution
        )
