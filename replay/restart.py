"""Restarting a changing world from a recorded frame: the scene's world, made to hold exactly the
particles the recording says were live then, with their ids, state and birth times.

The world built from the scene holds the scene's own particles (ids from 1, in file order), its
springs and its emitters. At the frame restarted from, some of those particles may be gone and
sparks the emitters made are live: the gone ones are despawned (taking their springs along), the
sparks are spawned again with their recorded ids (passed over first with ``skip_ids``, so the
next id handed out is the recording's too) and the components their emitter gave them. Nothing
else is needed: emitters draw from generators counted by the step, and ages are birth times.
"""

from __future__ import annotations

import numpy as np

from motes.components import Emitter, Payload, Spark
from motes.ecs.errors import MotesError
from motes.ecs.world import World
from motes.systems.record.layout import DynamicState


def restart(world: World, state: DynamicState, frame: int) -> None:
    """Put ``world`` (just built from the recording's scene) at recorded ``frame``."""
    made = world.entity_ids
    gone = made[~np.isin(made, state.ids)]
    if gone.size:
        world.despawn_many(gone)
    world.view.skip_ids(state.next_id)
    emitters = dict(world.query(Emitter))
    sparks = ~np.isin(state.ids, made)
    kinds = zip(state.emitter[sparks].tolist(), state.generation[sparks].tolist(), strict=True)
    for origin, generation in sorted(set(kinds)):
        chosen = sparks & (state.emitter == origin) & (state.generation == generation)
        _spawn_sparks(world, emitters, origin, generation, state, np.flatnonzero(chosen))
    rows = world.view.rows(state.ids)
    columns = world.view.columns
    columns.state.position[rows] = state.position
    columns.state.velocity[rows] = state.velocity
    world.view.born[rows] = state.born
    world.frame, world.time = frame, state.time


def _spawn_sparks(
    world: World,
    emitters: dict[int, Emitter],
    origin: int,
    generation: int,
    state: DynamicState,
    chosen: np.ndarray,
) -> None:
    emitter = emitters.get(origin)
    if emitter is None:
        raise MotesError(f"the recorded state names emitter {origin}, which the scene lacks")
    spec: Emitter | Payload | None = emitter.payload if generation else emitter
    if spec is None:
        raise MotesError(f"the recorded state has payload children of emitter {origin}, "
                         "whose scene gives it no payload")  # fmt: skip
    drag = np.asarray(emitter.drag)
    world.spawn_particles(
        state.position[chosen],
        state.velocity[chosen],
        spec.mass,
        lifetimes=spec.lifetime,
        drags=drag if np.any(drag > 0.0) else None,
        components={Spark: {"emitter": origin, "generation": generation}},
        ids=state.ids[chosen],
    )
