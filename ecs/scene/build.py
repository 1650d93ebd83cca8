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
    Velocity,
)
from motes.ecs.errors import SceneError
from motes.ecs.scene.schema import Scene
from motes.ecs.world import World
from motes.systems.integrators.tolerance import AdaptiveTolerance


def build_world(scene: Scene) -> tuple[World, np.ndarray]:
    """A world for ``scene`` and its particles' entity ids (int64, in file order = row order)."""
    settings = scene.settings
    world = World(
        gravity=settings.gravity,
        integrator=settings.integrator,
        gravitational_constant=scene.gravitational_constant,
        softening=scene.softening,
    )
    if settings.tolerance is not None:
        world.add_system(AdaptiveTolerance(settings.tolerance))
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
        ids[spec.name] = world.spawn(*components)
    for spring in scene.springs:
        world.connect(
            ids[spring.a], ids[spring.b], spring.stiffness, spring.rest_length, spring.bungee
        )
    try:
        world.columns  # noqa: B018  (build now, so that model errors surface before anything runs)
    except ValueError as error:
        raise SceneError(f"{scene.source}: {error}") from None
    return world, np.array([ids[p.name] for p in scene.particles], dtype=np.int64)
