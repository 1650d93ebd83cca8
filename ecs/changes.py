"""Structural changes, queued: what a world applies at the frame boundary, in one batch.

Calls that change a world's structure (spawn, despawn, add or remove a component, connect) are
recorded here and applied together, in a fixed order: despawns (by id), spawns (by id),
component additions and removals (in call order), springs (by id). Ids are handed out at once.
Between steps a world applies the queue before anything reads it; during a step it applies it
at the end of the step, so a system reads the structure the step began with.

One-at-a-time spawns are kept as plain Python values and turned into columns when applied, so a
spawn call costs a few appends; bulk spawns arrive as columns already.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class ParticleSpawn:
    """Particles to spawn: ``ids`` int64 (n,), ``position`` and ``velocity`` float64 (n, 3),
    ``mass`` float64 (n,); ``tables``: per component type, the particles that have it (indices
    into the batch, or None for all) and its checked columns for them; ``names``: one per
    particle or None; ``others``: (id, components) kept in esper; ``bind``: (id, object)
    components given to ``spawn`` that become live handles."""

    ids: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    mass: np.ndarray
    tables: dict[type, tuple[np.ndarray | None, dict[str, np.ndarray]]] = field(
        default_factory=dict
    )
    names: list[str] | None = None
    others: list[tuple[int, list[Any]]] = field(default_factory=list)
    bind: list[tuple[int, list[Any]]] = field(default_factory=list)
    """(id, the components of that particle to bind), one pair per particle that has some."""


@dataclass
class SingleSpawn:
    """One particle from ``spawn``, as plain values until the queue is applied."""

    entity: int
    position: Any
    velocity: Any
    mass: float
    parameters: list[Any]
    name: str | None
    others: list[Any]
    bind: list[Any]


@dataclass
class SpringSpawn:
    """Springs to make: ids int64 (s,), ends ``a``/``b`` (particle ids), checked columns."""

    ids: np.ndarray
    a: np.ndarray
    b: np.ndarray
    values: dict[str, np.ndarray]
    bind: list[tuple[int, Any]] = field(default_factory=list)


@dataclass
class Changes:
    """The queue. ``spawns`` keeps particle batches, single spawns and other entities in id
    order; ``edits`` keeps component additions and removals in call order."""

    despawns: list[int] = field(default_factory=list)
    despawn_arrays: list[np.ndarray] = field(default_factory=list)
    spawns: list[ParticleSpawn | SingleSpawn | tuple[int, list[Any]]] = field(default_factory=list)
    edits: list[tuple[str, int, Any]] = field(default_factory=list)
    springs: list[SpringSpawn] = field(default_factory=list)
    marked: int = 0
    """Ids marked as despawning in the id table (``Ids.marked``), so a second despawn of the
    same id fails at once; the world unmarks them when it applies the queue."""
    others: bool = False
    """Whether ``spawns`` holds an entity that is no particle (a rod, a cable, a plane...)."""
    cancels: bool = False
    """Whether some queued despawn names a queued spawn (which is then dropped, not applied)."""
    _batched: list[Any] | None = None

    def batches(self) -> list[Any]:
        """The queued spawns as :func:`batched` makes them (made once, until the spawns change
        through :meth:`keep_spawns` or the queue is cleared)."""
        if self._batched is None:
            self._batched = batched(self.spawns)
        return self._batched

    def keep_spawns(self, kept: list[Any]) -> None:
        """Replace the queued spawns by ``kept`` (those a despawn in the queue left)."""
        self.spawns[:] = kept
        self._batched = None

    def __bool__(self) -> bool:
        return bool(
            self.despawns or self.despawn_arrays or self.spawns or self.edits or self.springs
        )

    def despawned_unsorted(self) -> np.ndarray:
        """Every queued despawn, each once, in any order (no sort where the order is moot)."""
        if self.despawns or len(self.despawn_arrays) > 1:
            return self.despawned_ids()
        return self.despawn_arrays[0] if self.despawn_arrays else _NONE

    def despawned_ids(self) -> np.ndarray:
        """Every queued despawn, sorted by id (each once: a second despawn fails when asked)."""
        if not self.despawns and len(self.despawn_arrays) == 1:
            return np.sort(self.despawn_arrays[0])
        arrays = [np.array(self.despawns, dtype=np.int64), *self.despawn_arrays]
        return np.sort(np.concatenate(arrays) if len(arrays) > 1 else arrays[0])

    def clear(self) -> None:
        self.despawns.clear()
        self.despawn_arrays.clear()
        self.spawns.clear()
        self.edits.clear()
        self.springs.clear()
        self.marked = 0
        self.others = False
        self.cancels = False
        self._batched = None


_NONE = np.zeros(0, dtype=np.int64)  # no despawns (nothing writes it: it has no elements)


def batched(items: list[Any]) -> list[Any]:
    """Queued spawns as batches: runs of single spawns with the same parameter types become one
    :class:`ParticleSpawn`; bulk spawns and other entities pass as they are."""
    out: list[Any] = []
    run: list[SingleSpawn] = []
    kinds: set[type] = set()  # the parameter types of the run's singles
    for item in items:
        if isinstance(item, SingleSpawn):
            mine = {type(p) for p in item.parameters}
            if run and kinds != mine:
                out.append(gather_singles(run))
                run = []
            kinds = mine
            run.append(item)
            continue
        if run:
            out.append(gather_singles(run))
            run = []
        out.append(item)
    if run:
        out.append(gather_singles(run))
    return out


def subset(batch: ParticleSpawn, keep: np.ndarray) -> ParticleSpawn:
    """The particles ``keep`` (indices) of a queued bulk spawn."""
    position = np.full(batch.ids.shape[0], -1, dtype=np.int64)
    position[keep] = np.arange(keep.shape[0])
    tables: dict[type, tuple[np.ndarray | None, dict[str, np.ndarray]]] = {}
    for kind, (part, values) in batch.tables.items():
        if part is None:
            tables[kind] = (None, {k: v[keep] for k, v in values.items()})
        else:
            inside = position[part] >= 0
            tables[kind] = (position[part[inside]], {k: v[inside] for k, v in values.items()})
    names = None if batch.names is None else [batch.names[i] for i in keep.tolist()]
    return ParticleSpawn(
        batch.ids[keep], batch.position[keep], batch.velocity[keep], batch.mass[keep], tables,
        names, batch.others, batch.bind,
    )  # fmt: skip


def merged_springs(batches: list[SpringSpawn]) -> SpringSpawn | None:
    """Queued springs as one batch (their ids ascend across the batches), or None."""
    batches = [b for b in batches if b.ids.size]
    if not batches:
        return None
    if len(batches) == 1:
        return batches[0]
    return SpringSpawn(
        np.concatenate([b.ids for b in batches]),
        np.concatenate([b.a for b in batches]),
        np.concatenate([b.b for b in batches]),
        {k: np.concatenate([b.values[k] for b in batches]) for k in batches[0].values},
        [pair for b in batches for pair in b.bind],
    )


def gather_singles(singles: list[SingleSpawn]) -> ParticleSpawn:
    """Columns of consecutive single spawns that carry the same parameter component types."""
    n = len(singles)
    spawn = ParticleSpawn(
        ids=np.fromiter((s.entity for s in singles), dtype=np.int64, count=n),
        position=_rows3([s.position for s in singles]),
        velocity=_rows3([s.velocity for s in singles]),
        mass=np.fromiter((s.mass for s in singles), dtype=np.float64, count=n),
    )
    for kind in {type(p) for p in singles[0].parameters}:
        own = [_parameter(s, kind) for s in singles]
        values = {}
        for name in kind.FIELDS:  # a component's own values while it is bound to nothing
            column = [p._values[name] if p._binding is None else getattr(p, name) for p in own]
            values[name] = np.array(column)
        spawn.tables[kind] = (None, values)
    if any(s.name is not None for s in singles):
        spawn.names = [s.name for s in singles]  # type: ignore[misc]
    spawn.others = [(s.entity, s.others) for s in singles if s.others]
    spawn.bind = [(s.entity, s.bind) for s in singles if s.bind]
    return spawn


def _parameter(single: SingleSpawn, kind: type) -> Any:
    for parameter in single.parameters:
        if type(parameter) is kind:
            return parameter
    raise AssertionError(kind)


def _rows3(vectors: list[Any]) -> np.ndarray:
    """float64 (n, 3) from n vectors of 3 (arrays or sequences), as ``np.array`` makes it."""
    if all(type(v) is np.ndarray for v in vectors):
        return np.concatenate(vectors).astype(np.float64, copy=False).reshape(len(vectors), 3)
    return np.array(vectors, dtype=np.float64).reshape(len(vectors), 3)
