"""What a world is made of, and how a batch of changes is applied to it.

:class:`Entities` holds the particle store, one :class:`~motes.ecs.tables.RowTable` per
per-particle parameter component type, the springs' :class:`~motes.ecs.tables.SpringTable`, the
particles' names, and an esper world for every other component (user components, entities that
are not particles). Everything it applies was checked when the change was asked for, so a batch
never fails halfway. Each method reports what it changed in a :class:`BatchEffects`, from which the
world updates its models.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import esper
import numpy as np

from motes.components import Force, Mass, Name, Position, Spring, Velocity
from motes.components.base import Parameters
from motes.components.contacts import CONSTRAINT_TYPES, Cable, Rod
from motes.ecs.bookkeeping import particle_rows
from motes.ecs.changes import Changes, ParticleSpawn, SpringSpawn
from motes.ecs.handles import ColumnHandle, MassBinding, SpringBinding, TableBinding
from motes.ecs.pages import small_pages
from motes.ecs.particle_store import GONE, OTHER, PARTICLE, SPRING, ParticleStore
from motes.ecs.tables import RowTable, SpringTable

STATE_COLUMNS = {Position: "position", Velocity: "velocity", Force: "force"}
_esper_names = itertools.count(1)


@dataclass
class BatchEffects:
    """What a batch changed: rows whose mass (and so weight) changed, whether the rows in use
    moved (a compaction's old-to-new map) or grew, and which component types gained or lost
    their first or last entry."""

    mass_rows: list[np.ndarray] = field(default_factory=list)
    moved: np.ndarray | None = None
    grew: bool = False
    kinds: bool = False

    def rows(self) -> np.ndarray:
        """The rows whose mass changed (a row may appear twice: freed, then reused)."""
        if not self.mass_rows:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate(self.mass_rows) if len(self.mass_rows) > 1 else self.mass_rows[0]


class Entities:
    """A world's entities and components (see the module docstring)."""

    def __init__(self) -> None:
        self.store = ParticleStore()
        self.tables: dict[type, RowTable] = {}
        self.springs = SpringTable(self.store.capacity)
        self.names: dict[int, str] = {}
        self.esper_name = f"motes-world-{next(_esper_names)}"
        self._esper_of: dict[int, int] = {}  # motes id -> esper id
        self._motes_of: dict[int, int] = {}  # esper id -> motes id
        self.mass_changed: list[int] = []  # rows of mass edits since the world last looked
        self.bonds_of: dict[int, set[int]] = {}  # particle id -> the rods and cables joined to it
        self.constraint_version = 0  # moves when a plane, rod or cable comes or goes
        with self.in_esper():
            pass

    # --- tables -------------------------------------------------------------------------------

    def table(self, kind: type[Parameters]) -> RowTable:
        """The table of a per-particle parameter component type (made empty on first use)."""
        table = self.tables.get(kind)
        if table is None:
            table = self.tables[kind] = RowTable(kind, self.store.capacity)
        return table

    def _follow_capacity(self, before: int) -> bool:
        capacity = self.store.capacity
        if capacity == before:
            return False
        for table in self.tables.values():
            table.grow_rows(capacity)
        self.springs.grow_rows(capacity)
        return True

    # --- applying a batch -----------------------------------------------------------------------

    def despawn(self, ids: np.ndarray, touched: BatchEffects) -> None:
        """Despawn ``ids`` (sorted): particles with their springs, springs, other entities."""
        if not (self.springs.live or self.names or self._esper_of or self.bonds_of):
            table = self.store.ids
            only = particle_rows(ids, table.kind, table.index, table.next_id)
            if only is not None:  # particles only, nothing joined to them: just their rows
                self._free(ids, only, touched)
                return
        kinds = self.store.ids.kinds(ids)
        particles, springs = ids[kinds == PARTICLE], ids[kinds == SPRING]
        rows = self.store.ids.index[particles]
        slots = self.store.ids.index[springs]
        if self.springs.live:
            slots = np.union1d(slots, self.springs.slots_of_rows(rows))
        if slots.size:
            dead = self.springs.entities[slots]
            self.springs.kill(slots)
            self.store.ids.kind[dead] = GONE
            self.store.ids.index[dead] = -1
        if rows.size:
            if self.names:
                for entity in particles.tolist():
                    self.names.pop(entity, None)
            self._free(particles, rows, touched)
        # A particle takes its rods and cables along, like its springs.
        bonds: set[int] = set()
        if self.bonds_of:  # (the few particles joined to some, found by a set intersection)
            for entity in self.bonds_of.keys() & set(particles.tolist()):
                bonds |= self.bonds_of[entity]
        others = set(ids[kinds == OTHER].tolist()) | bonds
        touched.kinds |= bool(bonds)
        for entity in sorted(others):
            self._forget_esper(entity)
            self.store.ids.kind[entity] = GONE
            touched.kinds = True
        if self._esper_of:  # particles with user components (rods and cables are gone now)
            esper_of = self._esper_of
            for entity in [e for e in particles.tolist() if e in esper_of]:
                self._forget_esper(entity)

    def _free(self, ids: np.ndarray, rows: np.ndarray, touched: BatchEffects) -> None:
        """Make the particles ``ids``' ``rows`` holes, their table entries and spring lists
        gone."""
        if self.springs.count:  # (dead springs too: a reused row must start with no list)
            self.springs.forget_rows(rows)
        for table in self.tables.values():
            if table.count:
                table.remove(rows)
                touched.kinds |= table.count == 0
        self.store.remove(ids)
        touched.mass_rows.append(rows)

    def spawn(self, batch: ParticleSpawn, born: float, touched: BatchEffects) -> None:
        """Give ``batch``'s particles rows, table entries, names and esper components."""
        store = self.store
        before, rows_before = store.capacity, store.rows
        rows = store.add(batch.ids, batch.position, batch.velocity, batch.mass, born)
        touched.grew |= self._follow_capacity(before) or store.rows != rows_before
        touched.mass_rows.append(rows)
        for kind, (subset, values) in batch.tables.items():
            table = self.table(kind)
            touched.kinds |= table.count == 0
            if subset is None:
                table.put(rows, batch.ids, values)
            else:
                table.put(rows[subset], batch.ids[subset], values)
        if batch.names is not None:
            self.names.update(zip(batch.ids.tolist(), batch.names, strict=True))
        for entity, components in batch.others:
            self._add_esper(entity, components)
        if batch.bind:
            self._bind_all(batch.bind)

    def churn(self, changes: Changes, born: float, touched: BatchEffects) -> bool:
        """Apply a churning frame's queue in one pass, the one fast path of a batch: the rows of
        the despawned particles freed and the spawned ones filled in one kernel call, and one
        call per table, which keeps its order (see :meth:`RowTable.churn`).

        It applies, and returns True, when the world has no springs, names, esper components,
        rods or cables, and the queue holds only despawns of particles and spawns that make one
        batch of plain particles (in bulk or one at a time: no names, esper components or
        tables for part of the batch). Otherwise it returns False having changed nothing (but
        perhaps the capacity): the world applies the queue the general way."""
        if self.springs.live or self.names or self._esper_of or self.bonds_of:
            return False
        if changes.cancels or changes.edits or changes.springs or changes.others:
            return False
        batches = changes.batches()
        if len(batches) != 1:
            return False
        batch = batches[0]
        if batch.names is not None or batch.others:
            return False
        if any(part is not None for part, _ in batch.tables.values()):
            return False
        gone = changes.despawned_unsorted()
        store = self.store
        before, rows_before = store.capacity, store.rows
        changed = store.replace(gone, batch.ids, batch.position, batch.velocity, batch.mass, born)
        touched.grew |= self._follow_capacity(before)  # (the tables follow the capacity)
        if changed is None:  # a despawned id is no particle (one passed over by skip_ids)
            return False
        touched.grew |= store.rows != rows_before
        touched.mass_rows.append(changed)
        freed, rows = changed[: gone.shape[0]], changed[gone.shape[0] :]
        if self.springs.count:  # as _free(): a reused row starts with no list
            self.springs.forget_rows(freed)
        spawned = batch.tables
        for kind, (_, values) in spawned.items():  # as remove() then put(): was it empty?
            touched.kinds |= self.table(kind).churn(freed, rows, batch.ids, values) == 0
        for kind, table in self.tables.items():  # the other tables lose the freed rows' entries
            if table.count and kind not in spawned:
                table.remove(freed)
                touched.kinds |= table.count == 0
        if batch.bind:  # one-at-a-time spawns' components become live
            self._bind_all(batch.bind)
        return True

    def _bind_all(self, pairs: list[tuple[int, list[Any]]]) -> None:
        """:meth:`bind` the components of each (entity, components) of a spawn, the common
        kinds inline (a one-at-a-time spawn binds four or so: a call saved on each counts)."""
        store, changed, bind, tables = self.store, self.mass_changed.append, self.bind, self.tables
        for entity, objs in pairs:
            for obj in objs:
                kind = type(obj)
                column = STATE_COLUMNS.get(kind)
                if column is not None:
                    obj._handle = ColumnHandle(store, entity, column)
                elif kind is Mass:
                    obj._binding = MassBinding(store, entity, changed)
                elif kind in tables:
                    obj._binding = TableBinding(store, tables[kind], entity)
                else:
                    bind(entity, obj)

    def spawn_other(self, entity: int, components: list[Any], touched: BatchEffects) -> None:
        """An entity that is not a particle nor a spring: its components live in esper (and
        may make a system wanted: an emitter, a plane)."""
        self.store.ids.kind[entity] = OTHER
        self._add_esper(entity, components)
        touched.kinds = True

    def connect(self, batch: SpringSpawn) -> None:
        """Make ``batch``'s springs (ids above every spring's, so id order is kept)."""
        index = self.store.ids.index
        slots = self.springs.append(batch.ids, index[batch.a], index[batch.b], batch.values)
        self.store.ids.kind[batch.ids] = SPRING
        self.store.ids.index[batch.ids] = slots
        for entity, obj in batch.bind:
            self.bind(entity, obj)

    def add_component(self, entity: int, component: Any, touched: BatchEffects) -> None:
        """Give ``entity`` a component (replacing one of the same type)."""
        kind = type(component)
        is_particle = self.store.ids.kind[entity] == PARTICLE
        if is_particle and kind in STATE_COLUMNS:
            getattr(self.store, STATE_COLUMNS[kind])[self.row(entity)] = component.value
            self.bind(entity, component)
        elif is_particle and kind is Mass:
            row = self.row(entity)
            self.store.set_mass(np.array([row]), np.array([component.kg]))
            touched.mass_rows.append(np.array([row]))
            self.bind(entity, component)
        elif is_particle and kind is Name:
            self.names[entity] = component.text
        elif is_particle and isinstance(component, Parameters):
            table = self.table(kind)
            touched.kinds |= table.count == 0
            rows = np.array([self.row(entity)])
            values = {name: np.array([v]) for name, v in component.field_values().items()}
            table.put(rows, np.array([entity]), values)
            self.bind(entity, component)
        else:
            touched.kinds |= isinstance(component, CONSTRAINT_TYPES)
            self._add_esper(entity, [component])
            touched.kinds = True

    def add_many(
        self, ids: np.ndarray, kind: type, values: dict[str, np.ndarray], touched: BatchEffects
    ) -> None:
        """Give the particles ``ids`` (those still live) a parameter component, as columns."""
        live = self.store.ids.kinds(ids) == PARTICLE
        table = self.table(kind)
        touched.kinds |= table.count == 0 and bool(live.any())
        rows = self.store.ids.index[ids[live]]
        table.put(rows, ids[live], {k: v[live] for k, v in values.items()})

    def remove_component(self, entity: int, kind: type, touched: BatchEffects) -> None:
        """Take ``entity``'s component of type ``kind`` off (checked to exist)."""
        if self.store.ids.kind[entity] == PARTICLE and kind in self.tables:
            table = self.tables[kind]
            table.remove(np.array([self.row(entity)]))
            touched.kinds |= table.count == 0
        elif self.store.ids.kind[entity] == PARTICLE and kind is Name:
            self.names.pop(entity, None)
        else:
            touched.kinds |= kind in CONSTRAINT_TYPES
            self.constraint_version += kind in CONSTRAINT_TYPES
            if kind in (Rod, Cable):
                self._unindex_bond(entity)
            with self.in_esper():
                esper.remove_component(self._esper_of[entity], kind)
            touched.kinds = True

    def compact(self, touched: BatchEffects) -> None:
        """Move the live particles to the first rows, in id order, and remap every table."""
        with small_pages():  # its temporaries are as large as the columns (ecs/pages.py)
            self._compact(touched)

    def _compact(self, touched: BatchEffects) -> None:
        moved = self.store.compact()
        capacity = self.store.capacity
        for table in self.tables.values():
            table.remap(moved, capacity)
        self.springs.remap_rows(moved, capacity)
        touched.moved = moved
        touched.grew = True

    def compact_springs(self) -> None:
        """Drop the springs' tombstones (their ids' slots move down)."""
        moved = self.springs.compact()
        live = np.flatnonzero(moved >= 0)
        self.store.ids.index[self.springs.entities] = moved[live]

    # --- reading ------------------------------------------------------------------------------

    def row(self, entity: int) -> int:
        return int(self.store.ids.index[entity])

    def kind(self, entity: int) -> int:
        ids = self.store.ids
        return int(ids.kind[entity]) if 0 < entity < ids.next_id else GONE

    def bind(self, entity: int, obj: Any) -> Any:
        """Make ``obj`` (a component of ``entity``) a live face of the world's data; return it."""
        kind = type(obj)
        if kind in STATE_COLUMNS:
            obj._bind(ColumnHandle(self.store, entity, STATE_COLUMNS[kind]))
        elif kind is Mass:
            obj._bind(MassBinding(self.store, entity, self.mass_changed.append))
        elif kind is Spring:
            obj._bind(SpringBinding(self.store, self.springs, entity))
        elif kind in self.tables:
            obj._bind(TableBinding(self.store, self.tables[kind], entity))
        return obj

    def handle(self, entity: int, kind: type) -> Any:
        """A new live component of ``entity`` (checked to have one)."""
        obj: Any = object.__new__(kind)
        if kind in STATE_COLUMNS:
            obj._value = np.zeros(3)
        else:
            object.__setattr__(obj, "_values", {})
        return self.bind(entity, obj)

    # --- esper --------------------------------------------------------------------------------

    def in_esper(self) -> Any:
        return _Switched(self.esper_name)

    def esper_id(self, entity: int) -> int | None:
        return self._esper_of.get(entity)

    def motes_id(self, esper_entity: int) -> int:
        return self._motes_of[esper_entity]

    def esper_entities(self) -> list[int]:
        """The esper ids in use, ascending."""
        return sorted(self._motes_of)

    def _add_esper(self, entity: int, components: list[Any]) -> None:
        if any(isinstance(c, CONSTRAINT_TYPES) for c in components):
            self.constraint_version += 1
            self._unindex_bond(entity)  # a new rod or cable replaces the entity's old one
        with self.in_esper():
            found = self._esper_of.get(entity)
            if found is None:
                found = esper.create_entity()
                self._esper_of[entity] = found
                self._motes_of[found] = entity
            for component in components:
                esper.add_component(found, component)
        for component in components:
            if isinstance(component, Rod | Cable):
                for end in component.ends():
                    self.bonds_of.setdefault(end, set()).add(entity)

    def _bond_components(self, entity: int) -> list[Any]:
        found = self._esper_of.get(entity)
        if found is None:
            return []
        with self.in_esper():
            bonds = [esper.try_component(found, kind) for kind in (Rod, Cable)]
        return [bond for bond in bonds if bond is not None]

    def _unindex_bond(self, entity: int) -> None:
        """Forget ``entity``'s rods and cables in :attr:`bonds_of`."""
        for bond in self._bond_components(entity):
            for end in bond.ends():
                joined = self.bonds_of.get(end)
                if joined is not None:
                    joined.discard(entity)
                    if not joined:
                        del self.bonds_of[end]

    def _forget_esper(self, entity: int) -> bool:
        """Delete ``entity``'s esper components; whether one was a plane, rod or cable."""
        self._unindex_bond(entity)
        found = self._esper_of.pop(entity, None)
        if found is None:
            return False
        del self._motes_of[found]
        with self.in_esper():
            constraint = any(esper.has_component(found, k) for k in CONSTRAINT_TYPES)
            esper.delete_entity(found, immediate=True)
        self.constraint_version += constraint
        return constraint


class _Switched:
    """Make esper's current world ``name`` for the block (and restore the previous one)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.previous: str | None = None

    def __enter__(self) -> None:
        self.previous = esper.current_world
        if self.previous != self.name:
            esper.switch_world(self.name)

    def __exit__(self, *exc: object) -> None:
        if self.previous is not None and self.previous != self.name:
            esper.switch_world(self.previous)
