"""The journal: every change made to a world from outside its steps, as it was made.

A recorded game is a world changed by its player and its scripts between steps: particles
spawned and despawned, parameters edited, springs connected, settings changed. Those changes are
inputs no re-simulation can derive, so a recording keeps them, the way lockstep and replay games
keep their inputs. What the world's own systems do inside a step (emitters, lifetimes) is left
out: a re-simulation does it again.

While a :class:`Journal` is attached to a world (:func:`start`, by a recording), each composing
call, parameter write through a component handle and settings change made outside a step
notes one *op*, a tuple ``(name, *arguments)`` of plain values, with the frame at whose boundary
it was made (``world.frame``: the steps taken; it takes effect in step ``frame + 1``). Values are
what the world used, after its checks: the float64 arrays and int64 ids of the queued change, a
spring's rest length resolved to the distance it took, so that applying the ops again gives the
same bits. The world applying its queue outside a step notes a ``("flush",)``: a re-application
batches exactly as the played world did.

Ops (arguments in order):

- ``spawn`` entity, components (a particle, a plane, a rod, a cable... as given to ``spawn``);
- ``spawn_particles`` ids, position (n, 3), velocity (n, 3), mass (n,), tables (component type ->
  (indices or None, columns)), names (or None);
- ``despawn`` entity; ``despawn_many`` ids;
- ``add`` entity, component; ``add_many`` ids, component type, columns; ``remove`` entity, type;
- ``connect`` ids, a, b, columns (stiffness, rest_length, bungee, one per spring);
- ``set`` entity, component type, field, value (a write through a component handle);
- ``setting`` name, value (gravity, integrator, gravitational_constant, softening, contacts);
- ``assign`` "positions" or "velocities", the (N, 3) values (``world.positions = ...``);
- ``flush``; ``compact``.

Components are kept as snapshots (:func:`snapshot`): a parameter component as its type and
values, a frozen dataclass as it is. A component that is neither (a game's own) cannot be
replayed: :attr:`Journal.refused` says which. Capture costs an append per call and nothing
when no journal is attached.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, NamedTuple

import esper
import numpy as np

from motes.components import Name
from motes.components.base import Parameters, StateVector
from motes.ecs.particle_store import OTHER

Op = tuple[Any, ...]


class Snapshot(NamedTuple):
    """A parameter component's type and values (field -> array), or a state vector's type and
    value (float64 (3,)), as they were when the change was made."""

    kind: type
    values: Any


class Journal:
    """The ops noted since the last :meth:`take`, each with its frame, in call order."""

    def __init__(self, world: Any) -> None:
        self._world = weakref.ref(world)
        self.depth = 0
        """Steps under way (0: between steps); nothing is noted inside one (its systems'
        changes are re-derived by a replay)."""
        self.ops: list[tuple[int, Op]] = []
        self.refused: str | None = None
        """Why the journal cannot be replayed (the first change it could not keep), or None."""

    def note(self, *op: Any) -> None:
        """Keep ``op`` at the world's frame, unless a step is under way."""
        if self.depth:  # (first: the emitters' spawns inside steps pay only this)
            return
        world = self._world()
        if world is not None:
            self.ops.append((world.frame, op))

    def refuse(self, why: str) -> None:
        world = self._world()
        if self.depth or world is None or self.refused is not None:
            return
        self.refused = f"frame {world.frame}: {why}"

    def take(self, before: int | None = None) -> list[tuple[int, list[Op]]]:
        """The ops of frames below ``before`` (None: all), one (frame, ops) per frame that has
        some, ascending, and forget them."""
        ops = self.ops
        if not ops or (before is not None and ops[0][0] >= before):
            return []
        cut = len(ops) if before is None else next(
            (i for i, (frame, _) in enumerate(ops) if frame >= before), len(ops)
        )  # fmt: skip
        taken, self.ops = ops[:cut], ops[cut:]
        entries: list[tuple[int, list[Op]]] = []
        for frame, op in taken:
            if not entries or entries[-1][0] != frame:
                entries.append((frame, []))
            entries[-1][1].append(op)
        return entries


def start(world: Any) -> Journal:
    """Attach a new journal to ``world`` (replacing any) and return it."""
    journal = Journal(world)
    world._entities.store.journal = journal
    return journal


def stop(world: Any, journal: Journal) -> None:
    """Detach ``journal`` from ``world`` (if it is the one attached)."""
    store = world._entities.store
    if store.journal is journal:
        store.journal = None


def snapshot(journal: Journal, component: Any) -> Any:
    """What the journal keeps of ``component``: a parameter component or a state vector as a
    :class:`Snapshot` (an emitter's with its payload's), a :class:`Name` or a frozen dataclass as
    it is; anything else is refused (and kept as None)."""
    if isinstance(component, Parameters):
        values = component._values if component._binding is None else component.field_values()
        # copies: a bound component's values may be views of a table that later edits write
        kept: dict[str, Any] = {k: np.array(v) for k, v in values.items()}
        if hasattr(component, "payload"):  # an emitter's payload: a component of its own
            payload = component.payload
            kept["payload"] = None if payload is None else snapshot(journal, payload)
        return Snapshot(type(component), kept)
    if isinstance(component, StateVector):
        return Snapshot(type(component), np.array(component.value))
    if isinstance(component, Name):
        return component
    params = getattr(type(component), "__dataclass_params__", None)
    if params is not None and params.frozen:  # a frozen dataclass: kept as it is
        return component
    journal.refuse(f"a {type(component).__name__} component (the journal keeps motes' own only)")
    return None


@contextmanager
def given_ids(world: Any, ids: Any) -> Iterator[None]:
    """Inside, the world's next ids are ``ids`` (int64, passed over by ``skip_ids``), in order,
    whatever the call that allocates them: a restart gives a change its recorded ids when the
    world has passed them (``ValueError`` if one is not free)."""
    table = world._entities.store.ids
    table.given = np.asarray(ids, dtype=np.int64).reshape(-1).copy()
    try:
        yield
    finally:
        table.given = None


def edit(world: Any, entity: int, kind: type, field: str, value: Any) -> None:
    """Write ``field`` of ``entity``'s ``kind`` component as a handle would, without applying the
    queued changes first (a replay applies them where the played world did: at its flushes)."""
    entities = world._entities
    esper_id = entities.esper_id(int(entity))
    if esper_id is not None and entities.kind(int(entity)) == OTHER:  # kept in esper
        with entities.in_esper():
            setattr(esper.component_for_entity(esper_id, kind), field, value)
        return
    setattr(entities.handle(int(entity), kind), field, value)
