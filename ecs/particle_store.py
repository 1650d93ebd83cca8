"""The particle store: motes owns the rows of its particles.

One column per quantity (position, velocity, force, mass, inverse mass, birth time), with spare
capacity, so spawning a particle writes a row and despawning one makes its row inert; nothing is
rebuilt. Rows ``[0, rows)`` are in use; a despawned row inside them is a *hole*: inverse mass 0,
velocity, force and position 0, no entry in any table, so the dense kernels run over it without
a mask and without changing any live row's bits. Holes are reused, most recently freed first;
when fewer than half the rows in use are live, a compaction moves the live rows to the front in
entity-id order (one old-to-new row map, applied to every table by the world).

Entity ids only grow and are never reused. :class:`Ids` says what each id is (a particle and its
row, a spring and its slot, another entity, or gone).
"""

from __future__ import annotations

import math

import numpy as np

from motes.ecs.bookkeeping import kinds_of, replace_rows
from motes.ecs.columns import Columns, State
from motes.ecs.pages import small_pages

GONE, PARTICLE, SPRING, OTHER, PENDING, SKIPPED, PENDING_PARTICLE = 0, 1, 2, 3, 4, 5, 6
"""Kinds of entity id: despawned (or never made), particle, spring, another entity (esper),
spawned but not yet applied (see :mod:`motes.ecs.changes`; a particle so has a kind of its
own, which springs may join), or passed over by :meth:`Ids.skip_to` and so still free to be
claimed once, by a restart."""
QUEUED = (PENDING, PENDING_PARTICLE)

_NO_IDS = np.zeros(0, dtype=np.int64)  # (nothing writes these: they have no elements)
_NO_PARTICLES = (_NO_IDS, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(1))
"""(ids, position, velocity, mass, born) of no particle: what a despawn alone spawns."""

MIN_COMPACT_ROWS = 64
"""Below this many rows in use a world never compacts by itself (holes cost nothing there)."""


class Ids:
    """Entity id -> (kind, index): the row of a particle, the slot of a spring, -1 otherwise.

    Dense arrays indexed by id, grown by doubling: 10 bytes an id ever made.
    """

    def __init__(self, capacity: int = 64) -> None:
        self.kind = np.zeros(capacity, dtype=np.int8)
        self.index = np.full(capacity, -1, dtype=np.int64)
        self.marked = np.zeros(capacity, dtype=np.uint8)
        """1 for an id whose despawn is queued (a second despawn fails at once)."""
        self.next_id = 1  # esper's convention: entity ids start at 1

    def allocate_one(self, kind: int) -> int:
        """One new id, recorded as ``kind`` (the one-at-a-time calls' path: no arrays)."""
        entity = self.next_id
        self.next_id += 1
        if self.next_id > self.kind.shape[0]:
            self._reserve(self.next_id)
        self.kind[entity] = kind
        return entity

    def allocate(self, count: int, kind: int) -> np.ndarray:
        """``count`` new ids (int64, ascending), recorded as ``kind``."""
        first = self.next_id
        self.next_id += count
        self._reserve(self.next_id)
        ids = np.arange(first, first + count, dtype=np.int64)
        self.kind[first : first + count] = kind
        return ids

    def pending(self, ids: np.ndarray) -> np.ndarray:
        """Whether each id is queued for spawning (of any kind), bool."""
        kinds = self.kinds(ids)
        return (kinds == PENDING) | (kinds == PENDING_PARTICLE)

    def skip_to(self, next_id: int) -> None:
        """Hand out ``next_id`` next; the ids passed over may each be claimed once."""
        if next_id < self.next_id:
            raise ValueError(f"ids only grow: {next_id} is below the next id {self.next_id}")
        self._reserve(next_id)
        self.kind[self.next_id : next_id] = SKIPPED
        self.next_id = next_id

    def claim(self, ids: np.ndarray, kind: int) -> None:
        """Take ``ids`` (passed over by :meth:`skip_to`) as ``kind``; ``ValueError`` if any was
        not, so no id is ever used twice."""
        if ids.size and (ids.min() < 1 or ids.max() >= self.next_id):
            raise ValueError("only ids passed over by skip_to can be claimed")
        free = self.kind[ids] == SKIPPED
        if not free.all():
            raise ValueError(f"id {int(ids[~free][0])} was used already: ids are never reused")
        self.kind[ids] = kind

    def _reserve(self, size: int) -> None:
        if size <= self.kind.shape[0]:
            return
        with small_pages():  # (ecs/pages.py)
            self._grow_to(size)

    def _grow_to(self, size: int) -> None:
        capacity = max(size, 2 * self.kind.shape[0])
        kind = np.zeros(capacity, dtype=np.int8)
        index = np.full(capacity, -1, dtype=np.int64)
        marked = np.zeros(capacity, dtype=np.uint8)
        kind[: self.kind.shape[0]] = self.kind
        index[: self.index.shape[0]] = self.index
        marked[: self.marked.shape[0]] = self.marked
        self.kind, self.index, self.marked = kind, index, marked

    def kinds(self, ids: np.ndarray) -> np.ndarray:
        """The kind of each id (int8); ids out of range are GONE."""
        flat = ids.reshape(-1).astype(np.int64, copy=False)
        out: np.ndarray = kinds_of(flat, self.kind, self.next_id)
        return out.reshape(ids.shape)


class ParticleStore:
    """The particle columns with spare capacity, the rows in use, holes and the id table.

    Columns are float64: ``position`` (m), ``velocity`` (m/s), ``force`` (N), each (capacity, 3);
    ``mass`` (kg, ``inf`` immovable), ``inverse_mass`` (1/kg), ``inverse_mass_xyz`` (the same
    per component, (capacity, 3)), ``born`` (s, the world time at the end of the step that spawned
    the particle: its age is the time since); ``row_entity`` (int64, -1 in a
    hole). :attr:`columns` gives views of the rows in use, as integrators and models see them.
    """

    position: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    mass: np.ndarray
    inverse_mass: np.ndarray
    inverse_mass_xyz: np.ndarray
    born: np.ndarray
    row_entity: np.ndarray

    def __init__(self, capacity: int = 16) -> None:
        self.ids = Ids()
        self.rows = 0
        """Rows in use: live particles and holes."""
        self.live = 0
        self.mass_version = 0
        """Counts mass writes: models that keep masses gather them again when it moved."""
        self.ordered = True
        """Whether the rows in use, holes aside, ascend by entity id."""
        self._free = np.zeros(0, dtype=np.int64)  # a stack of holes, most recently freed last
        self._free_count = 0
        self._born = np.zeros(1)
        self._allocate(capacity)
        self._columns: Columns | None = None

    # --- the columns ------------------------------------------------------------------------

    def _allocate(self, capacity: int) -> None:
        with small_pages():  # the columns grow by doubling: soon past 4 MB (ecs/pages.py)
            self._allocate_now(capacity)

    def _allocate_now(self, capacity: int) -> None:
        old = getattr(self, "position", None)
        n = self.rows
        arrays = {
            "position": np.zeros((capacity, 3)),
            "velocity": np.zeros((capacity, 3)),
            "force": np.zeros((capacity, 3)),
            "mass": np.full(capacity, math.inf),
            "inverse_mass": np.zeros(capacity),
            "inverse_mass_xyz": np.zeros((capacity, 3)),
            "born": np.zeros(capacity),
            "row_entity": np.full(capacity, -1, dtype=np.int64),
        }
        for name, array in arrays.items():
            if old is not None:
                array[:n] = getattr(self, name)[:n]
            setattr(self, name, array)
        self.capacity = capacity
        self._columns = None

    @property
    def columns(self) -> Columns:
        """Views of the rows in use (made again only when the rows or the capacity change)."""
        columns = self._columns
        if columns is None:
            n = self.rows
            state = State(self.position[:n], self.velocity[:n])
            columns = Columns(
                self.row_entity[:n], state, self.force[:n], self.mass[:n],
                self.inverse_mass[:n], self.inverse_mass_xyz[:n],
            )  # fmt: skip
            self._columns = columns
        return columns

    # --- adding and removing rows -------------------------------------------------------------

    def add(
        self,
        ids: np.ndarray,
        position: np.ndarray,
        velocity: np.ndarray,
        mass: np.ndarray,
        born: float | np.ndarray,
    ) -> np.ndarray:
        """Give the particles ``ids`` (int64 (n,)) rows, their state and birth time (s); return
        the rows.

        Holes are filled first, most recently freed first, then new rows at the end.
        """
        rows = self.replace(_NO_IDS, ids, position, velocity, mass, born)
        assert rows is not None  # (nothing despawned: nothing to refuse)
        return rows

    def remove(self, ids: np.ndarray) -> None:
        """Despawn the particles ``ids`` (int64 (k,), unique, all particles: the caller knows):
        their rows become holes, inert (inverse mass 0, zero state) and free for reuse."""
        done = self._replace(ids, _NO_PARTICLES)
        assert done is not None, "remove: some id is no particle"

    def replace(
        self,
        gone: np.ndarray,
        ids: np.ndarray,
        position: np.ndarray,
        velocity: np.ndarray,
        mass: np.ndarray,
        born: float | np.ndarray,
    ) -> np.ndarray | None:
        """:meth:`remove` the particles ``gone`` (ids, int64 (k,), unique, in any order; their
        despawn marks cleared), then :meth:`add` ``ids`` (``born``: s, one for all or (n,)), in
        one kernel call (:func:`~motes.ecs.bookkeeping.replace_rows`); return the rows changed:
        those of ``gone``, then those given to ``ids`` (int64 (k + n,)). None, having changed
        nothing but perhaps the capacity, if some id of ``gone`` is no particle."""
        if isinstance(born, float):
            self._born[0] = born  # (one for all, as the kernel takes it: no array made)
            column = self._born
        else:
            column = np.asarray(born, dtype=np.float64).reshape(-1)
        done = self._replace(gone, (ids, position, velocity, mass, column))
        if done is None:
            return None
        changed, reused, fresh = done
        self._filled(ids, reused, fresh)
        return changed

    def _replace(
        self, gone: np.ndarray, new: tuple[np.ndarray, ...]
    ) -> tuple[np.ndarray, int, int] | None:
        """:meth:`replace` of the particles ``new`` (the kernel's tuple: ids, position,
        velocity, mass, born (n,) or (1,)) but for the mass version and order: (rows changed,
        how many took holes, how many new rows), or None. A despawn alone (:meth:`remove`)
        leaves the mass version where it was, as it always has (what reads masses also watches
        its table's version and the counts, which a despawn moves)."""
        k, n = gone.shape[0], new[0].shape[0]
        self._reserve_free(k)
        reused = min(n, self._free_count + k)
        fresh = n - reused
        if self.rows + fresh > self.capacity:
            self._allocate(max(self.rows + fresh, 2 * self.capacity))
        table = self.ids
        store = (
            table.kind, table.index, table.marked, self.row_entity, self.position, self.velocity,
            self.force, self.born, self.mass, self.inverse_mass, self.inverse_mass_xyz,
            self._free,
        )  # fmt: skip
        done, changed = replace_rows(gone, new, store, table.next_id, self._free_count, self.rows)
        if not done:
            return None
        self._free_count += k - reused
        self.live += n - k
        return changed, reused, fresh

    def _reserve_free(self, count: int) -> None:
        """Room in the free list for ``count`` more rows."""
        if self._free_count + count > self._free.shape[0]:
            grown = np.zeros(max(self._free_count + count, 2 * self._free.shape[0]), np.int64)
            grown[: self._free_count] = self._free[: self._free_count]
            self._free = grown

    def _filled(self, ids: np.ndarray, reused: int, fresh: int) -> None:
        """After ``ids`` took ``reused`` freed rows and ``fresh`` new ones at the end."""
        self.mass_version += 1
        if fresh:
            self.rows += fresh
            self._columns = None
        if reused or (
            fresh and self.rows > fresh and ids[0] < self.row_entity[self.rows - fresh - 1]
        ):
            self.ordered = False  # a hole refilled, or a restart's lower id after higher ones

    def set_mass(self, rows: np.ndarray | slice, mass: np.ndarray) -> None:
        """Write ``mass`` (kg; inf: immovable) of ``rows`` and their inverse masses."""
        self.mass_version += 1
        self.mass[rows] = mass
        finite = ~np.isinf(mass)
        inverse = np.zeros(np.shape(mass))
        np.divide(1.0, mass, out=inverse, where=finite)
        self.inverse_mass[rows] = inverse
        self.inverse_mass_xyz[rows] = inverse[:, None]

    # --- order and compaction -----------------------------------------------------------------

    @property
    def holes(self) -> int:
        """Rows in use that hold no particle."""
        return self.rows - self.live

    def wants_compaction(self) -> bool:
        """Whether fewer than half the rows in use are live (and there are enough to matter)."""
        return self.rows >= MIN_COMPACT_ROWS and 2 * self.live < self.rows

    def live_rows(self) -> np.ndarray:
        """The rows of the live particles in entity-id order, int64 (live,)."""
        entities = self.row_entity[: self.rows]
        rows = np.flatnonzero(entities >= 0)
        if self.holes == 0 and self.in_id_order():
            return rows
        return rows[np.argsort(entities[rows], kind="stable")]

    def in_id_order(self) -> bool:
        """Whether the rows in use are exactly the live particles, ascending by entity id."""
        return self.holes == 0 and self.ordered

    def compact(self) -> np.ndarray:
        """Move the live particles to rows [0, live) in entity-id order; return the map from old
        row to new row (int64 (old rows,), -1 for the holes)."""
        order = self.live_rows()
        moved = np.full(self.rows, -1, dtype=np.int64)
        moved[order] = np.arange(order.shape[0])
        for name in ("position", "velocity", "force", "inverse_mass_xyz"):
            column = getattr(self, name)
            column[: order.shape[0]] = column[order]
            column[order.shape[0] : self.rows] = 0.0
        for name, blank in (("mass", math.inf), ("inverse_mass", 0.0), ("born", 0.0)):
            column = getattr(self, name)
            column[: order.shape[0]] = column[order]
            column[order.shape[0] : self.rows] = blank
        entities = self.row_entity[order]
        self.row_entity[: order.shape[0]] = entities
        self.row_entity[order.shape[0] : self.rows] = -1
        self.ids.index[entities] = np.arange(order.shape[0])
        self.rows = order.shape[0]
        self._free_count = 0
        self._columns = None
        self.ordered = True
        return moved
