"""Composing a world: spawning, despawning, components and springs, one at a time or in bulk.

Every call is checked at once (an unknown or despawned id raises
:class:`~motes.ecs.errors.UnknownEntityError`, a bad value the component's
:class:`~motes.components.fields.FieldError`, a ``ValueError``, and the world is left
unchanged), hands out its ids at once, and queues the change (:mod:`motes.ecs.changes`); the
world applies the queue before its next read, or at the end of the step that made it.

Bulk calls (``spawn_particles``, ``connect_many``, ``add_many``, ``despawn_many``,
``connect_grid``) take each value as one for all or one per entity, checked by the same
component fields as a single call (vectorised: no Python loop per entity). A keyword that takes
a quantity per entity is plural (``positions``, ``masses``, ``dampings``, ``stiffnesses``...), a
flag keeps its adjective (``gravitating``, ``bungee``), a component's own fields keep their names
(``columns={"stiffness": ...}``); a bad entity is named by the keyword and its index
(``masses[3]: must be > 0 or inf, got -1.0``). They return the ids they made as int64 arrays.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from motes.components import (
    Cable,
    Damping,
    Drag,
    Force,
    Gravitating,
    Lifetime,
    Mass,
    Name,
    Plane,
    Position,
    Radius,
    Rod,
    Spring,
    Velocity,
)
from motes.components.base import FieldError, Parameters
from motes.components.contacts import does_nothing, joins_itself
from motes.components.particle import IMMOVABLE_GRAVITATING, check_gravitating
from motes.ecs.bookkeeping import mark_despawns
from motes.ecs.changes import Changes, ParticleSpawn, SingleSpawn, SpringSpawn
from motes.ecs.errors import UnknownEntityError
from motes.ecs.pages import small_pages
from motes.ecs.particle_store import GONE, OTHER, PARTICLE, PENDING, PENDING_PARTICLE, QUEUED

if TYPE_CHECKING:
    from motes.ecs.entities import Entities

C = TypeVar("C")

STATE_TYPES = (Position, Velocity, Force)
PARTICLE_TYPES = (Position, Velocity, Force, Mass)
"""What only a particle has: ``spawn`` of one without both a Position and a Mass is refused."""
LARGE_BATCH = 100_000
"""From this many particles a bulk spawn allocates on ordinary pages (ecs/pages.py): its
columns pass numpy's 4 MB huge-page threshold."""
_PLAIN = (float, int)
_PAIR = (tuple, list)


class Composing:
    """The composing half of :class:`motes.ecs.World` (it needs ``_entities``, ``_changes``,
    ``_flush`` and ``_stepping``)."""

    _entities: Entities
    _changes: Changes
    _stepping: bool

    def _flush(self) -> None:
        raise NotImplementedError

    # --- particles ----------------------------------------------------------------------------

    def spawn(self, *components: Any) -> int:
        """Create an entity with ``components`` and return its id.

        An entity with a :class:`Position` and a :class:`Mass` is a particle (it gets a zero
        :class:`Velocity` and a :class:`Force` accumulator if it has none; a Position, Velocity,
        Force or Mass without the other two of Position and Mass is refused, as it would never
        be simulated); one with a :class:`Spring` is a spring between the spring's ``a`` and
        ``b``; any other entity keeps its components in the world's esper world. Components
        given here become live: after the change is applied, reading a field reads the world,
        assigning one writes it.
        """
        single = _particle(components)
        if single is not None:  # a particle: its values kept as they are until applied
            single.entity = self._entities.store.ids.allocate_one(PENDING_PARTICLE)
            self._changes.spawns.append(single)
            return single.entity
        kinds = [type(c) for c in components]
        if Spring in kinds:
            spring = components[kinds.index(Spring)]
            return int(self._connect([spring.a], [spring.b], spring.field_values(), [spring])[0])
        for bond in components:
            if isinstance(bond, Rod | Cable):
                self._check_bond(bond)
        entity = int(self._entities.store.ids.allocate(1, PENDING)[0])
        self._changes.spawns.append((entity, list(components)))
        self._changes.others = True
        return entity

    def spawn_particle(
        self,
        position: Iterable[float],
        *components: Any,
        velocity: Iterable[float] = (0.0, 0.0, 0.0),
        mass: float = 1.0,
    ) -> int:
        """Spawn a particle at ``position`` (m) with ``velocity`` (m/s), ``mass`` (kg) and any
        other ``components``: ``spawn_particle(p, Radius(0.1), mass=2.0)``. The velocity and
        mass may also come first among the positional arguments, as 3 numbers and a number:
        ``spawn_particle(p, (1.0, 0.0, 0.0), 2.0, Drag(k1=0.1))``."""
        rest = list(components)
        if rest and _is_vector(rest[0]):
            velocity = rest.pop(0)
            if rest and _is_number(rest[0]):
                mass = rest.pop(0)
        kinds = {type(c) for c in rest}  # a Velocity or Mass among them is the one to use
        given: list[Any] = [Position(position)]
        if Velocity not in kinds:
            given.append(Velocity(velocity))
        if Mass not in kinds:
            given.append(Mass(mass))
        return self.spawn(*given, *rest)

    def spawn_particles(
        self,
        positions: Any,
        velocities: Any = None,
        masses: Any = 1.0,
        *,
        dampings: Any = None,
        drags: Any = None,
        gravitating: Any = False,
        names: Sequence[str] | None = None,
        lifetimes: Any = None,
        radii: Any = None,
        components: dict[type[Parameters], dict[str, Any]] | None = None,
        ids: Any = None,
    ) -> np.ndarray:
        """Spawn N particles at once and return their ids (int64 (N,), ascending).

        ``positions`` (N, 3) m; ``velocities`` (N, 3) m/s or None (at rest); ``masses`` kg,
        scalar or (N,) (``inf``: immovable). Optional, each a scalar (for all) or one per
        particle: ``dampings`` (fraction kept per second), ``drags`` ((2,) or (N, 2) as
        (k1, k2)), ``gravitating`` (bool), ``lifetimes`` (s), ``radii`` (m, >= 0: spheres that
        collide; 0 a point); ``names``: N strings; ``components``: other per-particle parameter
        components, by class, as columns: ``components={Anchor: {"point": points,
        "stiffness": 10.0}}``. No Python object is made per particle; the result is
        bit-identical to spawning them one at a time. ``ids`` is for restarts only: ids passed
        over by ``world.view.skip_ids`` to give these particles.
        """
        count = positions.shape[0] if type(positions) is np.ndarray else np.shape(positions)[0]
        args = (positions, velocities, masses, dampings, drags, gravitating, names, lifetimes,
                radii, components, ids)  # fmt: skip
        if count < LARGE_BATCH:  # (the common case, a frame's few: no switch to pay for)
            return self._spawn_particles(count, *args)
        with small_pages():  # the batch's columns are large (ecs/pages.py)
            return self._spawn_particles(count, *args)

    def _spawn_particles(
        self,
        n: int,
        positions: Any,
        velocities: Any,
        masses: Any,
        dampings: Any,
        drags: Any,
        gravitating: Any,
        names: Sequence[str] | None,
        lifetimes: Any,
        radii: Any,
        components: dict[type[Parameters], dict[str, Any]] | None,
        ids: Any,
    ) -> np.ndarray:
        """:meth:`spawn_particles` of ``n`` particles (the length of ``positions``): every
        value checked before an id is handed out, so a bad one leaves the world unchanged."""
        position = Position.FIELD.column(positions, n, "positions")
        velocity = Velocity.FIELD.column(0.0 if velocities is None else velocities, n, "velocities")
        mass = Mass.FIELDS["kg"].column(masses, n, "masses")
        tables: dict[type, tuple[np.ndarray | None, dict[str, np.ndarray]]] = {}
        for kind, values, what in (
            (Damping, dampings, "dampings"), (Lifetime, lifetimes, "lifetimes"),
            (Radius, radii, "radii"),
        ):  # fmt: skip
            if values is not None:
                ((name, field),) = kind.FIELDS.items()
                tables[kind] = (None, {name: field.column(values, n, what)})
        if drags is not None:
            tables[Drag] = (None, _drag_columns(drags, n))
        for key, values in (components or {}).items():
            cls = _component_class(key)
            tables[cls] = (None, cls.columns(n, values))
        if gravitating is not False:  # (the default: nothing to check)
            flags = np.broadcast_to(np.asarray(gravitating, dtype=bool), (n,))
            check_gravitating(mass, flags, "gravitating")
            if flags.any():
                tables[Gravitating] = (None if flags.all() else np.flatnonzero(flags), {})
        texts = None
        if names is not None:
            if len(names) != n:
                raise ValueError(f"names: expected {n}, got {len(names)}")
            texts = [str(name) for name in names]
        table = self._entities.store.ids
        if ids is None:
            made = table.allocate(n, PENDING_PARTICLE)
        else:
            made = np.asarray(ids, dtype=np.int64).reshape(n)
            table.claim(made, PENDING_PARTICLE)
        self._changes.spawns.append(ParticleSpawn(made, position, velocity, mass, tables, texts))
        return made

    def despawn(self, entity: int) -> None:
        """Despawn ``entity``; a particle takes the springs attached to it along."""
        kind = self._check_alive(entity, "despawn")
        self._entities.store.ids.marked[int(entity)] = 1
        self._changes.marked += 1
        self._changes.cancels |= kind in QUEUED
        self._changes.despawns.append(int(entity))

    def despawn_many(self, ids: Any) -> None:
        """Despawn every entity of ``ids`` (int (K,), unique); as many :meth:`despawn` calls."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        table = self._entities.store.ids
        bad, queued = mark_despawns(ids, table.kind, table.next_id, table.marked)
        if bad >= 0:
            raise UnknownEntityError(int(ids[bad]), "despawn")
        self._changes.marked += ids.shape[0]
        self._changes.cancels |= queued > 0
        self._changes.despawn_arrays.append(ids)

    # --- components ---------------------------------------------------------------------------

    def add_component(self, entity: int, component: Any) -> None:
        """Give ``entity`` a component (replacing one of the same type)."""
        kind = self._check_alive(entity, "add_component")
        if kind != OTHER and type(component) is Spring:
            raise ValueError("a Spring is an entity of its own: use connect()")
        self._changes.edits.append(("add", int(entity), component))

    def add_many(self, ids: Any, component_type: type[Parameters], columns: dict[str, Any]) -> None:
        """Give each particle of ``ids`` (int (K,), unique) a ``component_type`` parameter
        component, its fields given as columns (one value for all, or one per particle):
        ``world.add_many(ids, Anchor, {"point": points, "stiffness": 10.0})``. As many
        :meth:`add_component` calls, with no object made per particle."""
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        bad = ~self._particles_or_pending(ids)
        if bad.any():
            raise UnknownEntityError(int(ids[np.flatnonzero(bad)[0]]), "add_many")
        values = _component_class(component_type).columns(ids.shape[0], columns)
        self._changes.edits.append(("add_many", -1, (ids, component_type, values)))

    def remove_component(self, entity: int, component_type: type[C]) -> C:
        """Take the ``component_type`` component off ``entity`` and return it (a copy of its
        values, no longer bound to the world)."""
        self._check_alive(entity, "remove_component")
        if component_type in (Position, Velocity, Mass, Force):
            raise ValueError(f"a particle cannot lose its {component_type.__name__}")
        self._flush()
        found = self.component(entity, component_type)  # type: ignore[attr-defined]
        copy = _detached(found)
        self._changes.edits.append(("remove", int(entity), component_type))
        return copy

    # --- springs ------------------------------------------------------------------------------

    def connect(
        self,
        a: int,
        b: int,
        stiffness: float,
        rest_length: float | None = None,
        bungee: bool = False,
    ) -> int:
        """Join particles ``a`` and ``b`` by a spring entity (stiffness N/m, rest length m).

        Without ``rest_length`` the spring rests at the particles' current distance.
        """
        values = {"stiffness": stiffness, "rest_length": rest_length, "bungee": bungee}
        return int(self._connect([a], [b], values, [])[0])

    def connect_many(
        self,
        a_ids: Any,
        b_ids: Any,
        stiffnesses: Any,
        rest_lengths: Any = None,
        bungee: Any = False,
    ) -> np.ndarray:
        """Join ``a_ids[i]`` to ``b_ids[i]`` (int (S,)) by springs; return their ids (int64).

        ``stiffnesses`` N/m, ``rest_lengths`` m (None: each pair's current distance) and
        ``bungee``, each a scalar or one per spring. Bit-identical to :meth:`connect` calls.
        """
        values = {"stiffness": stiffnesses, "rest_length": rest_lengths, "bungee": bungee}
        return self._connect(a_ids, b_ids, values, [])

    def connect_grid(
        self, ids: Sequence[int], columns: int, stiffness: float, rest_length: float | None = None
    ) -> np.ndarray:
        """Join a grid of particles to their right and lower neighbours: a cloth's springs.

        ``ids`` lists the particles row by row, ``columns`` to a row. For each particle in turn
        the spring to its right comes before the one below it, so the springs (2 R C - R - C of
        them, their ids returned as int64) have a fixed, documented order. Stiffness N/m, rest
        length m (default: each spring's current length), one for every spring.
        """
        grid = np.asarray(ids, dtype=np.int64)
        rows = grid.shape[0] // columns
        if rows * columns != grid.shape[0]:
            raise ValueError(f"{grid.shape[0]} particles do not fill rows of {columns}")
        index = np.arange(grid.shape[0]).reshape(rows, columns)
        right = np.zeros((rows, columns), dtype=bool)
        right[:, :-1] = True
        down = np.zeros((rows, columns), dtype=bool)
        down[:-1, :] = True
        # Per particle, right then down: interleave the two candidates in that order.
        a = np.stack([index, index], axis=-1).reshape(-1)
        b = np.stack([index + 1, index + columns], axis=-1).reshape(-1)
        keep = np.stack([right, down], axis=-1).reshape(-1)
        return self.connect_many(grid[a[keep]], grid[b[keep]], stiffness, rest_length)

    def _connect(
        self, a_ids: Any, b_ids: Any, values: dict[str, Any], bind: list[Any]
    ) -> np.ndarray:
        a = np.asarray(a_ids, dtype=np.int64).reshape(-1)
        b = np.asarray(b_ids, dtype=np.int64).reshape(-1)
        if a.shape != b.shape:
            raise ValueError(f"a and b: {a.shape[0]} and {b.shape[0]} ends")
        for end in (a, b):
            bad = ~self._particles_or_pending(end)
            if bad.any():
                raise UnknownEntityError(int(end[np.flatnonzero(bad)[0]]), "a spring's end")
        same = np.flatnonzero(a == b)
        if same.size:
            raise FieldError("Spring.b", joins_itself(f"particle {int(a[same[0]])}"))
        if values.get("rest_length") is None:
            self._flush()  # the current distance needs the ends' current positions
            position = self._positions_of(a), self._positions_of(b)  # type: ignore[attr-defined]
            values = {**values, "rest_length": _distances(*position)}
        columns = Spring.columns(a.shape[0], {**values, "a": a, "b": b})
        ids = self._entities.store.ids.allocate(a.shape[0], PENDING)
        links = SpringSpawn(
            ids, a, b, {k: columns[k] for k in ("stiffness", "rest_length", "bungee")}
        )
        links.bind = [(int(ids[0]), obj) for obj in bind]
        self._changes.springs.append(links)
        return ids

    # --- planes, rods and cables ---------------------------------------------------------------

    def plane(
        self,
        normal: Iterable[float],
        offset: float = 0.0,
        restitution: float = 0.0,
        friction: float = 0.0,
    ) -> int:
        """Spawn the half-space n . x >= ``offset`` (m, along the unit normal; ``normal`` is
        normalised) that particles are kept in, with its ``restitution`` in [0, 1] and Coulomb
        ``friction``; returns its entity id."""
        return self.spawn(Plane(tuple(normal), offset, restitution, friction))  # type: ignore[arg-type]

    def rod(
        self,
        a: int,
        b: int | None = None,
        *,
        point: Iterable[float] | None = None,
        length: float | None = None,
    ) -> int:
        """Join particle ``a`` to particle ``b`` (or to the fixed ``point``, m) at the fixed
        distance ``length`` (m; default: the current distance); returns the rod's entity id."""
        return self._bond(Rod, a, b, point, length, {})

    def cable(
        self,
        a: int,
        b: int | None = None,
        *,
        point: Iterable[float] | None = None,
        length: float | None = None,
        restitution: float = 0.0,
    ) -> int:
        """Join ``a`` to ``b`` (or ``point``) by a cable of maximum length ``length`` (m;
        default: the current distance) that rebounds with ``restitution`` when it goes taut;
        returns its entity id."""
        return self._bond(Cable, a, b, point, length, {"restitution": restitution})

    def _bond(
        self,
        kind: type[Rod] | type[Cable],
        a: int,
        b: int | None,
        point: Iterable[float] | None,
        length: float | None,
        extra: dict[str, Any],
    ) -> int:
        fixed = None if point is None else tuple(float(c) for c in point)
        if length is None:
            ends = [a] if b is None else [a, b]
            bad = ~self._particles_or_pending(np.array(ends, dtype=np.int64))
            if bad.any():
                raise UnknownEntityError(int(ends[int(np.flatnonzero(bad)[0])]), kind.kind)
            self._flush()  # the current distance needs the ends' current positions
            where = self._positions_of(ends)  # type: ignore[attr-defined]
            other = np.array(fixed, dtype=np.float64) if b is None else where[1]
            length = float(np.sqrt(np.sum((where[0] - other) ** 2)))
        return self.spawn(kind(a, b, fixed, length, **extra))  # type: ignore[arg-type]

    def _check_bond(self, bond: Rod | Cable) -> None:
        """A rod's or cable's ends must be particles (or queued ones), not both immovable."""
        ends = np.array(bond.ends(), dtype=np.int64)
        bad = ~self._particles_or_pending(ends)
        if bad.any():
            raise UnknownEntityError(int(ends[np.flatnonzero(bad)[0]]), f"a {bond.kind}'s end")
        store = self._entities.store
        known = store.ids.kinds(ends) == PARTICLE
        if known.all():
            immovable = store.inverse_mass[store.ids.index[ends]] == 0.0
            if immovable.all():
                name = type(bond).__name__
                raise FieldError(f"{name}.a", does_nothing(bond.kind, bond.b is None))

    # --- checks -------------------------------------------------------------------------------

    def _check_alive(self, entity: int, what: str) -> int:
        kind = self._entities.kind(int(entity))
        if kind == GONE or self._entities.store.ids.marked[int(entity)]:
            raise UnknownEntityError(int(entity), what)
        return kind

    def _particles_or_pending(self, ids: np.ndarray) -> np.ndarray:
        """Whether each id is a particle or a particle queued for spawning, and not despawning."""
        kinds = self._entities.store.ids.kinds(ids)
        ok = (kinds == PARTICLE) | (kinds == PENDING_PARTICLE)
        if self._changes.marked:  # ok ids are in the table's range
            ok[ok] = self._entities.store.ids.marked[ids[ok]] == 0
        return ok


def _particle(components: Sequence[Any]) -> SingleSpawn | None:
    """A particle's spawn (id still 0) from ``spawn``'s components, or None if they hold no
    :class:`Position` or no :class:`Mass` (then they are no particle)."""
    position = velocity = mass = None
    name = None
    parameters, others, bind = [], [], []
    for component in components:
        kind = type(component)
        if kind is Position:  # (a component made for this call is bound to nothing yet:
            # its own value is read without the property)
            position = component._value if component._handle is None else component.value
            bind.append(component)
        elif kind is Velocity:
            velocity = component._value if component._handle is None else component.value
            bind.append(component)
        elif kind is Force:
            bind.append(component)
        elif kind is Mass:
            mass = component._values["kg"] if component._binding is None else component.kg
            bind.append(component)
        elif kind is Name:
            name = component.text
        elif isinstance(component, Parameters):
            parameters.append(component)
            bind.append(component)
        else:
            others.append(component)
    if position is None or mass is None:
        _refuse_part_particle(components)
        return None
    if math.isinf(mass) and any(type(p) is Gravitating for p in parameters):
        raise FieldError("Gravitating", IMMOVABLE_GRAVITATING)
    return SingleSpawn(0, position, velocity if velocity is not None else (0.0, 0.0, 0.0),
                  mass, parameters, name, others, bind)  # fmt: skip


def _refuse_part_particle(components: Sequence[Any]) -> None:
    """``ValueError`` if ``components`` hold part of a particle (a Position, Velocity, Force or
    Mass) but not both a Position and a Mass: such an entity would never be simulated."""
    kinds = {type(c) for c in components}
    have = [k.__name__ for k in PARTICLE_TYPES if k in kinds]
    if not have:
        return
    fixes = {Position: "Position(x, y, z)", Mass: "Mass(kg) (math.inf: immovable)"}
    lack = [k for k in (Position, Mass) if k not in kinds]
    raise ValueError(
        f"spawn: a {' and a '.join(have)} without a {' and a '.join(k.__name__ for k in lack)} "
        f"is never simulated: add {' and '.join(fixes[k] for k in lack)}, or use spawn_particle"
    )


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.number) and not isinstance(value, bool)


def _is_vector(value: Any) -> bool:
    """Whether ``value`` is 3 numbers (a velocity) rather than a component."""
    if isinstance(value, np.ndarray):
        return value.shape == (3,)
    return type(value) in _PAIR and len(value) == 3 and all(_is_number(v) for v in value)


def _drag_columns(drags: Any, count: int) -> dict[str, np.ndarray]:
    """``drags`` ((2,) for all or (count, 2), as (k1, k2)) as Drag's checked columns."""
    if type(drags) in _PAIR and len(drags) == 2 and all(type(k) in _PLAIN for k in drags):
        pairs: Any = drags  # one plain (k1, k2) for all: checked as two numbers
    else:
        pairs = np.broadcast_to(np.asarray(drags, dtype=np.float64), (count, 2)).T
    return Drag.columns(count, {"k1": pairs[0], "k2": pairs[1]})


def _component_class(kind: Any) -> type[Parameters]:
    if isinstance(kind, type) and issubclass(kind, Parameters):
        return kind
    raise TypeError(f"{kind!r}: spawn_particles takes parameter components by class")


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| per row, computed as ``connect`` always has (so bulk and single agree)."""
    d = a - b
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def _detached(component: Any) -> Any:
    """A copy of a bound parameter component holding its values, bound to nothing."""
    if isinstance(component, Parameters):
        copy = type(component).__new__(type(component))
        object.__setattr__(copy, "_binding", None)
        values = {k: np.array(v) for k, v in component.field_values().items()}
        object.__setattr__(copy, "_values", values)
        return copy
    return component
