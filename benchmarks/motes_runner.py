"""motes itself, driven through its public World API, as a benchmark runner.

It measures the installed ``motes`` (``pip install -e .`` measures the working tree). Units: m,
m/s, kg, N/m, s.
"""

from __future__ import annotations

import numpy as np
from scenes import Scene


class MotesRunner:
    """A :class:`~scenes.Scene` composed with ``World.spawn_particles`` and
    ``World.connect_many`` (bit-identical to one call per particle and spring)."""

    name = "motes"

    def __init__(self, scene: Scene, integrator: str = "semi-implicit-euler") -> None:
        from motes.ecs import World

        self.scene = scene
        world = World(
            gravity=scene.gravity,
            integrator=integrator,
            gravitational_constant=scene.gravitational_constant,
            softening=scene.softening,
        )
        ids = world.spawn_particles(
            scene.position, scene.velocity, scene.mass, gravitating=scene.gravitating
        )
        if scene.spring_count:
            world.connect_many(
                ids[scene.spring_a], ids[scene.spring_b], scene.stiffness, scene.rest_length
            )
        world.schedule  # noqa: B018  (builds the columns and the model now, not in a timed step)
        # Rows are in entity-id order, and the ids were handed out in scene order.
        if not np.array_equal(world.entity_ids, np.asarray(ids)):
            raise RuntimeError("motes rows are not in spawn order; the comparison would be wrong")
        self.world = world

    def reset(self) -> None:
        """Write the scene's initial positions (m) and velocities (m/s) into the world."""
        self.world.positions = self.scene.position
        self.world.velocities = self.scene.velocity

    def run(self, steps: int, dt: float) -> None:
        """``world.run(steps, dt)``: ``steps`` steps of ``dt`` seconds."""
        self.world.run(steps, dt)

    def positions(self) -> np.ndarray:
        """A copy of ``world.positions``, float64 (N, 3), m."""
        return self.world.positions.copy()

    def describe(self) -> list[str]:
        """The systems one step runs, in order (``world.schedule.describe()``)."""
        return self.world.schedule.describe()

    def close(self) -> None:
        """Drop the world (its esper world is forgotten when it is collected)."""
        del self.world


def build(scene: Scene) -> MotesRunner:
    """motes for ``scene``."""
    return MotesRunner(scene)
