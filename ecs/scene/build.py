"""Building a :class:`~motes.ecs.World` from a validated :class:`~motes.ecs.scene.schema.Scene`."""

from __future__ import annotations

from typing import Any

import numpy as np

from motes.components import (
    Anchor,
    Buoyancy,
    Damping,
    Drag,
    Gravitating,
    Mass,
    Name,
    Position,
    Radius,
    Velocity,
)
from motes.ecs.errors import SceneError
from motes.ecs.scene.schema import Scene
from motes.ecs.world import World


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
    ids: dict[str, int] = {}
    for spec in scene.particles:
        components: list[Any] = [
            Position(np.array(spec.position)),
            Velocity(np.array(spec.velocity)),
        ]
        components.append(Mass(spec.mass))
        components.append(Name(spec.name))
        if spec.damping != 1.0:
            components.append(Damping(spec.damping))
        if spec.gravitating:
            components.append(Gravitating())
        if spec.anchor is not None:
            components.append(Anchor(**spec.anchor))
        if spec.buoyancy is not None:
            components.append(Buoyancy(**spec.buoyancy))
        if spec.drag is not None:
            components.append(Drag(**spec.drag))
        if spec.radius > 0.0:
            components.append(Radius(spec.radius))
        ids[spec.name] = world.spawn(*components)
    for spring in scene.springs:
        world.connect(
            ids[spring.a], ids[spring.b], spring.stiffness, spring.rest_length, spring.bungee
        )
    add_constraints(world, scene, ids)
    try:
        world.columns  # noqa: B018  (build now, so that model errors surface before anything runs)
    except ValueError as error:
        raise SceneError(f"{scene.source}: {error}") from None
    return world, np.array([ids[p.name] for p in scene.particles], dtype=np.int64)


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
