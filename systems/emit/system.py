"""The emit stage's system: expire particles whose lifetime is up, burst payloads, emit sparks.

It runs after the integrator (an integrate-stage post-step system) and only asks for changes,
which the world applies at the end of the step, in its fixed order: the expired particles are
despawned, then the children of expired sparks and the new sparks are spawned, emitter by
emitter in entity-id order, children first. Ages count from 0 at the end of the step that
spawned a particle: at the end of a step ending at time t, a particle born at b is t - b old,
and one with a lifetime L expires once t - b >= L.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from motes.components import Emitter, Lifetime, Spark
from motes.ecs.columns import Columns
from motes.ecs.contracts import ForceEvaluator, PostStep, WorldView
from motes.ecs.registry import register_system
from motes.systems.emit.sampling import (
    EMISSION,
    PAYLOAD,
    cone_directions,
    generator,
    speeds,
    sphere_directions,
)


@register_system
class Emit(PostStep):
    """Lifetimes and emitters (see the module docstring)."""

    name = "emit"
    order = 10  # after damping: the sparks it spawns start from the state the step ended with
    keeps_finite = True  # it changes no state: it only asks for spawns and despawns

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return world.table(Lifetime).count > 0 or bool(world.query(Emitter))

    def __init__(self, world: WorldView) -> None:
        self.world = world
        self.lifetimes = world.table(Lifetime)
        self.sparks = world.table(Spark)

    def advance(self, columns: Columns, dt: float, forces: ForceEvaluator) -> None:
        world = self.world
        start, end = world.time, world.time + dt
        frame = world.frame + 1
        expired = self._expired(end)
        if expired.size:
            world.despawn_many(columns.entity_ids[expired])
        for entity, emitter in world.query(Emitter):
            self._burst(entity, emitter, expired, frame, columns)
            self._emit(entity, emitter, start, end, frame)

    def _expired(self, end: float) -> np.ndarray:
        """Rows of the particles whose age at ``end`` (s) reaches their lifetime, ascending."""
        table = self.lifetimes
        rows = table.rows
        age = end - self.world.born[rows]
        return np.sort(rows[age >= table.field("seconds")])

    def _emit(self, entity: int, emitter: Emitter, start: float, end: float, frame: int) -> None:
        count = math.floor(emitter.rate * end) - math.floor(emitter.rate * start)
        if count <= 0:
            return
        rng = generator(emitter.seed, entity, frame, EMISSION)
        axis = np.asarray(emitter.direction, dtype=np.float64)
        norm = float(np.linalg.norm(axis))  # an edited direction need not be of unit length
        axis = axis / norm if norm > 0.0 else np.array([0.0, 0.0, 1.0])
        low, high = np.asarray(emitter.speed).tolist()
        velocity = (
            cone_directions(rng, count, axis, emitter.spread)
            * speeds(rng, count, low, high)[:, None]
        )
        position = np.broadcast_to(np.asarray(emitter.position), (count, 3))
        self._spawn(entity, emitter, position, velocity, emitter.mass, emitter.lifetime, 0)

    def _burst(
        self, entity: int, emitter: Emitter, expired: np.ndarray, frame: int, columns: Columns
    ) -> None:
        payload = emitter.payload
        if payload is None or not expired.size:
            return
        slots = self.sparks.slot_of_row[expired]
        mine = slots >= 0
        slots = slots[mine]
        parents = expired[mine][
            (self.sparks.field("emitter")[slots] == entity)
            & (self.sparks.field("generation")[slots] == 0)
        ]
        if not parents.size:
            return
        parents = parents[np.argsort(columns.entity_ids[parents], kind="stable")]  # id order
        count = int(payload.count)
        rng = generator(emitter.seed, entity, frame, PAYLOAD)
        n = parents.size * count
        low, high = np.asarray(payload.speed).tolist()
        kick = sphere_directions(rng, n) * speeds(rng, n, low, high)[:, None]
        position = np.repeat(columns.state.position[parents], count, axis=0)
        velocity = np.repeat(columns.state.velocity[parents], count, axis=0) + kick
        self._spawn(entity, emitter, position, velocity, payload.mass, payload.lifetime, 1)

    def _spawn(
        self,
        entity: int,
        emitter: Emitter,
        position: np.ndarray,
        velocity: np.ndarray,
        mass: float,
        lifetime: float,
        generation: int,
    ) -> None:
        drag: Any = np.asarray(emitter.drag)
        self.world.spawn_particles(
            position,
            velocity,
            mass,
            lifetimes=lifetime,
            drags=drag if np.any(drag > 0.0) else None,
            components={Spark: {"emitter": entity, "generation": generation}},
        )

    def describe(self) -> str:
        emitters = len(self.world.query(Emitter))
        return f"{self.lifetimes.count} particles with lifetimes, {emitters} emitters"
