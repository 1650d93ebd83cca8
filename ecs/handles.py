"""The per-entity faces of a world's columns and tables: what ``World.component`` hands out.

A handle finds its entity's row or slot on each access, because rows move when the world
compacts; an entity that has been despawned raises :class:`~motes.ecs.errors.UnknownEntityError`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from motes.components import Force, Mass, Position, Spring, Velocity
from motes.ecs.errors import UnknownEntityError
from motes.ecs.particle_store import PARTICLE, SPRING, ParticleStore
from motes.ecs.tables import RowTable, SpringTable

if TYPE_CHECKING:
    from collections.abc import Callable


def particle_row(store: ParticleStore, entity: int) -> int:
    """The row of particle ``entity`` now; :class:`UnknownEntityError` if it is none."""
    ids = store.ids
    if not 0 < entity < ids.next_id or ids.kind[entity] != PARTICLE:
        raise UnknownEntityError(entity, "not a particle")
    return int(ids.index[entity])


def spring_slot_of(store: ParticleStore, entity: int) -> int:
    """The slot of spring ``entity`` now; :class:`UnknownEntityError` if it is none."""
    ids = store.ids
    if not 0 < entity < ids.next_id or ids.kind[entity] != SPRING:
        raise UnknownEntityError(entity, "not a spring")
    return int(ids.index[entity])


STATE_TYPES = {"position": Position, "velocity": Velocity, "force": Force}


class ColumnHandle:
    """A particle's row of one state column (``position``, ``velocity`` or ``force``)."""

    __slots__ = ("column", "entity", "store")

    def __init__(self, store: ParticleStore, entity: int, column: str) -> None:
        self.store, self.entity, self.column = store, entity, column

    def view(self) -> np.ndarray:
        store = self.store
        return getattr(store, self.column)[particle_row(store, self.entity)]

    def write(self, vector: np.ndarray) -> None:
        """Assign the row (``component.value = ...``: the journal notes it, a view's in-place
        writes it cannot see)."""
        self.view()[:] = vector
        if self.store.journal is not None:
            kind = STATE_TYPES[self.column]
            self.store.journal.note("set", self.entity, kind, "value", vector)


class MassBinding:
    """A particle's mass in the store's columns; ``changed(row)`` tells the world of an edit."""

    __slots__ = ("changed", "entity", "store")

    def __init__(self, store: ParticleStore, entity: int, changed: Callable[[int], None]) -> None:
        self.store, self.entity, self.changed = store, entity, changed

    def get(self, field: str) -> Any:
        return self.store.mass[particle_row(self.store, self.entity)]

    def set(self, field: str, value: Any) -> None:
        row = particle_row(self.store, self.entity)
        self.store.set_mass(np.array([row]), np.array([value]))
        self.changed(row)
        if self.store.journal is not None:
            self.store.journal.note("set", self.entity, Mass, field, value)


class TableBinding:
    """A particle's entry of a :class:`RowTable`."""

    __slots__ = ("entity", "store", "table")

    def __init__(self, store: ParticleStore, table: RowTable, entity: int) -> None:
        self.store, self.table, self.entity = store, table, entity

    def _row(self) -> int:
        row = particle_row(self.store, self.entity)
        if not self.table.has(row):
            name = self.table.component.__name__
            raise UnknownEntityError(self.entity, f"its {name} component was removed")
        return row

    def get(self, field: str) -> Any:
        return self.table.get(self._row(), field)

    def set(self, field: str, value: Any) -> None:
        self.table.set(self._row(), field, value)
        if self.store.journal is not None:
            self.store.journal.note("set", self.entity, self.table.component, field, value)


class OwnBinding:
    """The values of a parameter component kept in esper (an emitter's, say): its own, where
    they were, but written through here so that the journal sees the write."""

    __slots__ = ("entity", "kind", "store", "values")

    def __init__(self, store: ParticleStore, entity: int, kind: type, values: dict) -> None:
        self.store, self.entity, self.kind, self.values = store, entity, kind, values

    def get(self, field: str) -> Any:
        return self.values[field]

    def set(self, field: str, value: Any) -> None:
        self.values[field] = value
        if self.store.journal is not None:
            self.store.journal.note("set", self.entity, self.kind, field, value)


class SpringBinding:
    """A spring's slot of the :class:`SpringTable`; its ends read as particle entities."""

    __slots__ = ("entity", "store", "table")

    def __init__(self, store: ParticleStore, table: SpringTable, entity: int) -> None:
        self.store, self.table, self.entity = store, table, entity

    def get(self, field: str) -> Any:
        slot = spring_slot_of(self.store, self.entity)
        if field in ("a", "b"):
            return self.store.row_entity[self.table.get(slot, field)]
        return self.table.get(slot, field)

    def set(self, field: str, value: Any) -> None:
        slot = spring_slot_of(self.store, self.entity)
        if field in ("a", "b"):
            raise ValueError("a spring's ends cannot change: despawn it and connect another")
        self.table.set(slot, field, value)
        if self.store.journal is not None:
            self.store.journal.note("set", self.entity, Spring, field, value)
