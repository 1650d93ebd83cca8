"""Model tables: the parameters of one component type, one entry per entity that has it.

- :class:`RowTable` holds a per-particle component (drag, anchor, buoyancy, damping,
  gravitating, lifetime): entries in slots [0, count), each naming the row of its particle.
  Adding appends, removing moves the last entry into the hole (so a change costs what changed);
  every particle has at most one entry, and each model adds one term per entry, so the order of
  the slots never changes a bit of the result.
- :class:`SpringTable` holds springs, whose order matters: each particle sums its springs in
  entity-id order. Springs are appended (ids only grow) and removed by tombstone; a stable
  compaction drops the tombstones when they outnumber the live springs. A list per particle row
  (head, next) names its springs in id order: what despawning a particle takes with it, and
  what a parallel sum gathers.

Fields are the component's (:class:`motes.components.base.Field`): one array per field, grown by
doubling. ``version`` counts structural changes, ``edits`` parameter edits, for models that
derive arrays of their own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motes.components.base import Parameters
from motes.ecs.bookkeeping import (
    linked_slots,
    table_churn,
    table_churn_floats,
    table_remove,
    table_slots,
)
from motes.ecs.pages import small_pages


def _grow(array: np.ndarray, size: int, fill: Any = 0) -> np.ndarray:
    """``array`` with at least ``size`` rows (doubling), new rows set to ``fill``."""
    if size <= array.shape[0]:
        return array
    with small_pages():  # (ecs/pages.py)
        grown = np.full((max(size, 2 * array.shape[0]), *array.shape[1:]), fill, dtype=array.dtype)
    grown[: array.shape[0]] = array
    return grown


class RowTable:
    """Entries of one per-particle component type: ``rows`` and ``entity`` (int64), one array per
    field, in slots [0, :attr:`count`); ``slot_of_row`` (int64, -1 for none) by store row."""

    def __init__(self, component: type[Parameters], row_capacity: int) -> None:
        self.component = component
        self.count = 0
        self.version = 0
        self.edits = 0
        capacity = 4
        self._rows = np.zeros(capacity, dtype=np.int64)
        self._entity = np.zeros(capacity, dtype=np.int64)
        self._fields = {
            name: np.zeros((capacity, *f.shape), dtype=f.dtype)
            for name, f in component.FIELDS.items()
        }
        self._floats = bool(component.FIELDS) and all(
            f.dtype is np.float64 and not f.shape for f in component.FIELDS.values()
        )  # every field one float64 number: see churn()
        self._row_capacity = row_capacity
        self._slot_of_row: np.ndarray | None = (
            None  # made on the first entry: most tables stay empty
        )

    @property
    def slot_of_row(self) -> np.ndarray:
        """Per store row, the slot of its entry, int64 (-1 for none)."""
        if self._slot_of_row is None:
            with small_pages():  # (ecs/pages.py)
                self._slot_of_row = np.full(self._row_capacity, -1, dtype=np.int64)
        return self._slot_of_row

    @property
    def rows(self) -> np.ndarray:
        """The particle row of each entry, int64 (count,)."""
        return self._rows[: self.count]

    @property
    def entities(self) -> np.ndarray:
        """The entity of each entry, int64 (count,)."""
        return self._entity[: self.count]

    def field(self, name: str) -> np.ndarray:
        """The values of field ``name`` of every entry, (count, *shape): a view."""
        return self._fields[name][: self.count]

    def _entries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the bookkeeping kernels move: (slot_of_row, rows, entity), whole arrays."""
        return self.slot_of_row, self._rows, self._entity

    def grow_rows(self, row_capacity: int) -> None:
        """Follow the store's capacity."""
        self._row_capacity = row_capacity
        if self._slot_of_row is not None:
            self._slot_of_row = _grow(self._slot_of_row, row_capacity, -1)

    def put(self, rows: np.ndarray, entities: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """Give ``rows`` (int64 (n,), unique) entries with checked ``values`` (n, *shape) per
        field; a row that has one already gets its values replaced."""
        end = self.count + rows.shape[0]  # at most: some rows may have entries already
        if end > self._rows.shape[0]:
            self._rows = _grow(self._rows, end)
            self._entity = _grow(self._entity, end)
            for name in self._fields:
                self._fields[name] = _grow(self._fields[name], end)
        slots, fresh = table_slots(rows, entities, self._entries(), self.count)
        if fresh:
            self.count += fresh
            self.version += 1
        for name, array in self._fields.items():
            array[slots] = values[name]
        if fresh < rows.shape[0]:
            self.edits += 1

    def remove(self, rows: np.ndarray) -> None:
        """Take the entries of ``rows`` out (rows without one are ignored)."""
        if self._slot_of_row is None:
            return  # no entry was ever made
        holes, movers, end = table_remove(rows, self._entries(), self.count)
        if end == self.count:
            return
        for array in self._fields.values():
            array[holes] = array[movers]
        self.count = end
        self.version += 1

    def churn(
        self,
        removed: np.ndarray,
        rows: np.ndarray,
        entities: np.ndarray,
        values: dict[str, np.ndarray],
    ) -> int:
        """A batch's despawns and spawns in one kernel call: the entries of ``removed`` go,
        ``rows`` (unique) get entries with ``values``; a new entry takes back its row's old
        slot if that row was just freed, so a churning table keeps its order (see
        :func:`~motes.ecs.bookkeeping.table_churn`). Returns the count there would be between
        the removal and the new entries (0: the table emptied, or was empty)."""
        end = self.count + rows.shape[0]
        if end > self._rows.shape[0]:
            self._rows = _grow(self._rows, end)
            self._entity = _grow(self._entity, end)
            for name in self._fields:
                self._fields[name] = _grow(self._fields[name], end)
        if self._floats:
            # Every field a float64 number (drag, damping, lifetimes): the fields in the kernel
            # too, for a frame's fixed cost is mostly calls. (The kernel takes the new values
            # as one tuple of C-ordered arrays: ascontiguousarray returns them as they are.)
            floats = tuple(map(np.ascontiguousarray, map(values.__getitem__, self._fields)))
            fields = tuple(self._fields.values())
            count, fresh = table_churn_floats(
                removed, rows, entities, self._entries(), self.count, fields, floats
            )
        else:
            holes, movers, slots, count, fresh = table_churn(
                removed, rows, entities, self._entries(), self.count
            )
            for name, array in self._fields.items():
                if holes.shape[0]:
                    array[holes] = array[movers]
                array[slots] = values[name]
        if count != self.count or fresh or removed.shape[0]:
            self.version += 1
        if fresh < rows.shape[0]:
            self.edits += 1
        self.count = int(count)
        return self.count - int(fresh)

    def has(self, row: int) -> bool:
        return self._slot_of_row is not None and bool(self._slot_of_row[row] >= 0)

    def get(self, row: int, name: str) -> Any:
        """Field ``name`` of the entry of ``row`` (a view for vector fields)."""
        return self._fields[name][self.slot_of_row[row]]

    def set(self, row: int, name: str, value: Any) -> None:
        """Write field ``name`` of the entry of ``row`` (checked already)."""
        self._fields[name][self.slot_of_row[row]] = value
        self.edits += 1

    def remap(self, moved: np.ndarray, row_capacity: int) -> None:
        """Apply a store compaction's old-to-new row map."""
        self._rows[: self.count] = moved[self._rows[: self.count]]
        self._row_capacity = row_capacity
        self._slot_of_row = None
        if self.count:
            self.slot_of_row[self.rows] = np.arange(self.count)
        self.version += 1


class SpringTable:
    """Springs in entity-id order: per slot ``a`` and ``b`` (particle rows), ``stiffness``,
    ``rest_length``, ``bungee``, ``alive`` and ``entity``, in slots [0, :attr:`count`)
    including tombstones; per particle row, ``head`` and ``tail`` of the list of its springs'
    nodes (node 2 s is spring s's end a, 2 s + 1 its end b; ``next`` links them; -1 ends)."""

    FIELDS = ("stiffness", "rest_length", "bungee")

    def __init__(self, row_capacity: int) -> None:
        self.count = 0
        self.live = 0
        self.version = 0
        self.edits = 0
        capacity = 4
        self._a = np.zeros(capacity, dtype=np.int64)
        self._b = np.zeros(capacity, dtype=np.int64)
        self._entity = np.zeros(capacity, dtype=np.int64)
        self._alive = np.zeros(capacity, dtype=np.bool_)
        self._fields = {
            "stiffness": np.zeros(capacity),
            "rest_length": np.zeros(capacity),
            "bungee": np.zeros(capacity, dtype=np.bool_),
        }
        self._next = np.full(2 * capacity, -1, dtype=np.int64)
        self.head = np.full(row_capacity, -1, dtype=np.int64)
        self.tail = np.full(row_capacity, -1, dtype=np.int64)

    # --- views for the kernels --------------------------------------------------------------

    @property
    def a(self) -> np.ndarray:
        return self._a[: self.count]

    @property
    def b(self) -> np.ndarray:
        return self._b[: self.count]

    @property
    def alive(self) -> np.ndarray:
        return self._alive[: self.count]

    @property
    def entities(self) -> np.ndarray:
        return self._entity[: self.count]

    @property
    def next(self) -> np.ndarray:
        return self._next[: 2 * self.count]

    def field(self, name: str) -> np.ndarray:
        return self._fields[name][: self.count]

    # --- changes ------------------------------------------------------------------------------

    def grow_rows(self, row_capacity: int) -> None:
        self.head = _grow(self.head, row_capacity, -1)
        self.tail = _grow(self.tail, row_capacity, -1)

    def append(
        self,
        entities: np.ndarray,
        a: np.ndarray,
        b: np.ndarray,
        values: dict[str, np.ndarray],
    ) -> np.ndarray:
        """Add springs (ids ascending, above every id in the table) and return their slots."""
        n = entities.shape[0]
        start, end = self.count, self.count + n
        for name in ("_a", "_b", "_entity", "_alive"):
            setattr(self, name, _grow(getattr(self, name), end))
        for name in self._fields:
            self._fields[name] = _grow(self._fields[name], end)
        self._next = _grow(self._next, 2 * end, -1)
        self._next[2 * start : 2 * end] = -1  # slots past a compaction's end held old nodes
        slots = np.arange(start, end)
        self._a[slots], self._b[slots] = a, b
        self._entity[slots] = entities
        self._alive[slots] = True
        for name, array in self._fields.items():
            array[slots] = values[name]
        self.count, self.live = end, self.live + n
        _link_nodes(self.head, self.tail, self._next, self._a, self._b, start, end)
        self.version += 1
        return slots

    def kill(self, slots: np.ndarray) -> None:
        """Tombstone the springs in ``slots`` (already dead ones are ignored)."""
        slots = slots[self._alive[slots]]
        self._alive[slots] = False
        self.live -= int(slots.shape[0])
        self.version += 1

    def slots_of_rows(self, rows: np.ndarray) -> np.ndarray:
        """The live springs with an end in one of ``rows``, slots ascending (unique)."""
        result: np.ndarray = linked_slots(rows, self.head, self._next, self._alive)
        return result

    def forget_rows(self, rows: np.ndarray) -> None:
        """Empty the lists of ``rows`` (their particles are gone; their springs are dead)."""
        self.head[rows] = -1
        self.tail[rows] = -1

    def wants_compaction(self) -> bool:
        return self.count >= 64 and 2 * self.live < self.count

    def compact(self) -> np.ndarray:
        """Drop the tombstones, keeping the order; return old slot -> new slot (-1 dropped)."""
        keep = np.flatnonzero(self._alive[: self.count])
        moved = np.full(self.count, -1, dtype=np.int64)
        moved[keep] = np.arange(keep.shape[0])
        for name in ("_a", "_b", "_entity", "_alive"):
            array = getattr(self, name)
            array[: keep.shape[0]] = array[keep]
        for array in self._fields.values():
            array[: keep.shape[0]] = array[keep]
        self.count = self.live = keep.shape[0]
        self._relink()
        self.version += 1
        return moved

    def remap_rows(self, moved: np.ndarray, row_capacity: int) -> None:
        """Apply a store compaction's old-to-new row map (dead springs keep stale rows)."""
        alive = self.alive
        self._a[: self.count][alive] = moved[self.a[alive]]
        self._b[: self.count][alive] = moved[self.b[alive]]
        with small_pages():  # (ecs/pages.py)
            self.head = np.full(row_capacity, -1, dtype=np.int64)
            self.tail = np.full(row_capacity, -1, dtype=np.int64)
        self._relink()
        self.version += 1

    def _relink(self) -> None:
        self.head[:] = -1
        self.tail[:] = -1
        self._next[: 2 * self.count] = -1
        alive = np.flatnonzero(self._alive[: self.count])
        _link_slots(self.head, self.tail, self._next, self._a, self._b, alive)

    # --- one spring ---------------------------------------------------------------------------

    def get(self, slot: int, name: str) -> Any:
        if name == "a" or name == "b":
            return getattr(self, "_" + name)[slot]
        return self._fields[name][slot]

    def set(self, slot: int, name: str, value: Any) -> None:
        self._fields[name][slot] = value
        self.edits += 1


def _link_nodes(head, tail, nxt, a, b, start: int, end: int) -> None:
    """Append the nodes of slots [start, end) to their rows' lists, in slot order."""
    _link_slots(head, tail, nxt, a, b, np.arange(start, end))


def _link_slots(head, tail, nxt, a, b, slots: np.ndarray) -> None:
    """Append both nodes of each of ``slots`` (ascending) to its ends' lists, in slot order.

    A vectorized append: each row's new nodes are chained in order, then the chain is hung
    after the row's old tail.
    """
    if not slots.size:
        return
    nodes = np.empty(2 * slots.shape[0], dtype=np.int64)
    nodes[0::2], nodes[1::2] = 2 * slots, 2 * slots + 1
    rows = np.empty_like(nodes)
    rows[0::2], rows[1::2] = a[slots], b[slots]
    order = np.argsort(rows, kind="stable")  # by row, nodes of a row in slot order
    rows, nodes = rows[order], nodes[order]
    first = np.ones(nodes.shape[0], dtype=bool)
    first[1:] = rows[1:] != rows[:-1]
    last = np.ones(nodes.shape[0], dtype=bool)
    last[:-1] = first[1:]
    nxt[nodes[:-1][~last[:-1]]] = nodes[1:][~last[:-1]]  # chain within each row
    starts, ends = nodes[first], nodes[last]
    run_rows = rows[first]
    old_tail = tail[run_rows]
    empty = old_tail < 0
    head[run_rows[empty]] = starts[empty]
    nxt[old_tail[~empty]] = starts[~empty]
    tail[run_rows] = ends
