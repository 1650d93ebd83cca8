"""The world: a particle store, its model tables and the systems that step it.

motes owns its particles' rows (:mod:`motes.ecs.particle_store`) and their parameters' tables
(:mod:`motes.ecs.tables`); other components live in an esper world. A structural change costs
what changed: it is queued (:mod:`motes.ecs.changes`), applied in one batch at the frame
boundary, and only the rows and entries it names are written. The per-frame work runs on the
store's columns through the stages of :mod:`motes.ecs.schedule`; which systems run is decided by
the components present, and the systems come from :mod:`motes.ecs.registry`, which the core fills
from entry points, never by importing them.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable
from time import perf_counter
from typing import Any, TypeVar

import esper
import numpy as np

from motes.components import (
    Cable,
    ContactSettings,
    Force,
    Mass,
    Name,
    Position,
    Rod,
    Spring,
    Velocity,
    settings,
)
from motes.ecs.changes import Changes, ParticleSpawn, SingleSpawn, merged_springs, subset
from motes.ecs.columns import Columns, State
from motes.ecs.compose import Composing
from motes.ecs.contracts import Integrator
from motes.ecs.entities import STATE_COLUMNS, BatchEffects, Entities
from motes.ecs.errors import UnknownEntityError
from motes.ecs.evaluator import Evaluator
from motes.ecs.governor import ThreadGovernor
from motes.ecs.pages import small_pages
from motes.ecs.particle_store import GONE, PARTICLE, QUEUED, SPRING
from motes.ecs.profile import SystemCost, Timed, TimedEvaluator
from motes.ecs.registry import front_end, integrator_class, systems
from motes.ecs.schedule import Schedule, Stage
from motes.ecs.view import View

DEFAULT_GRAVITY = (0.0, 0.0, -9.807)
"""m/s^2, z up."""
GRAVITATIONAL_CONSTANT = 6.674e-11
"""m^3 kg^-1 s^-2."""
DEFAULT_INTEGRATOR = "semi-implicit-euler"

C = TypeVar("C")


class World(Composing):
    """A particle world.

    ``gravity``: uniform acceleration, m/s^2, shape (3,). ``integrator``: a registered name.
    ``gravitational_constant`` (m^3 kg^-1 s^-2) and ``softening`` (m, Plummer) set pairwise gravity
    among particles marked :class:`~motes.components.Gravitating`.

    Compose with :meth:`spawn`, :meth:`spawn_particles`, :meth:`connect` and their kin (see
    :mod:`motes.ecs.compose`), advance with :meth:`step`, :meth:`run` or :meth:`advance`, read
    the live particles through :attr:`entity_ids`, :attr:`positions` and :attr:`velocities`
    (snapshots) or the components' views (:meth:`component`). What systems and tools read
    (columns, tables, the model in use) is :attr:`view`.
    """

    def __init__(
        self,
        *,
        gravity: Iterable[float] = DEFAULT_GRAVITY,
        integrator: str = DEFAULT_INTEGRATOR,
        gravitational_constant: float = GRAVITATIONAL_CONSTANT,
        softening: float = 0.0,
        contacts: ContactSettings | None = None,
    ) -> None:
        self._entities = Entities()
        self._changes = Changes()
        self._stepping = False
        self._user_systems: list[Any] = []
        self._models: dict[str, Any] = {}  # the automatic systems in use, by name
        self._schedule = Schedule()
        self._integrator: Integrator | None = None
        self._integrator_rows = -1  # the rows the integrator's scratch was made for
        self._forces: Evaluator | TimedEvaluator | None = None
        self._post_step: list[Any] = []
        self._record_systems: list[Any] = []
        self._post_step_keeps_finite = True
        self._base = np.zeros((0, 3))  # the constant forces of every row, N
        self._constant: list[Any] = []
        self._model_dirty = True  # settings or systems changed: make every model anew
        self._layout_dirty = True  # rows or the set of wanted systems changed: wire again
        self._governor: ThreadGovernor | None = None  # kept across rebuilds (ecs.governor)
        self._previous: tuple[np.ndarray, np.ndarray] | None = None  # for interpolation
        self._constrain: list[Any] = []  # the constrain stage's systems
        self._start = (np.zeros((0, 3)), np.zeros((0, 3)))  # the step's start state, for them
        self._version = 0  # counts applied structural changes (WorldView.version)
        self._accumulated = 0.0  # s of real time not yet simulated (advance)
        self.gravity = gravity
        self.integrator = integrator
        self.gravitational_constant = gravitational_constant
        self.softening = softening
        self.contacts = contacts if contacts is not None else ContactSettings()
        self.frame = 0
        """Steps taken since the world was made."""
        self.time = 0.0
        """Simulated time in s: the sum of the dt of every step."""
        self._last_dt = 0.0  # the dt of the latest step, s (world.view.last_dt)
        self._state_check: tuple[int, int] | None = None  # (WorldView.state_check)
        self._view = View(self)
        weakref.finalize(self, _forget_esper_world, self._entities.esper_name)

    # --- settings that change the model --------------------------------------------------------

    @property
    def gravity(self) -> np.ndarray:
        """Uniform gravity, m/s^2, float64 (3,), read-only: assign a new vector to change it."""
        return self._gravity

    @gravity.setter
    def gravity(self, value: Iterable[float]) -> None:
        vector = settings.gravity(value)
        vector.flags.writeable = False  # an in-place edit would go unnoticed by the model
        self._gravity = vector
        self._model_dirty = True

    @property
    def integrator(self) -> str:
        """The name of the integrator (a registered one)."""
        return self._integrator_name

    @integrator.setter
    def integrator(self, name: str) -> None:
        integrator_class(name)  # unknown names fail here, not at the next step
        self._integrator_name = name
        self._model_dirty = True

    @property
    def gravitational_constant(self) -> float:
        """G of pairwise gravity among :class:`~motes.components.Gravitating` particles,
        m^3 kg^-1 s^-2."""
        return self._gravitational_constant

    @gravitational_constant.setter
    def gravitational_constant(self, value: float) -> None:
        self._gravitational_constant = settings.gravitational_constant(value)
        self._model_dirty = True

    @property
    def softening(self) -> float:
        """Plummer softening length of pairwise gravity, m."""
        return self._softening

    @softening.setter
    def softening(self, value: float) -> None:
        self._softening = settings.softening(value)
        self._model_dirty = True

    @property
    def contacts(self) -> ContactSettings:
        """Particle-particle contact settings (restitution, friction, threshold, iterations)."""
        return self._contacts

    @contacts.setter
    def contacts(self, value: ContactSettings) -> None:
        if not isinstance(value, ContactSettings):
            raise TypeError(f"contacts: expected ContactSettings, got {type(value).__name__}")
        self._contacts = value
        self._model_dirty = True

    # --- systems -------------------------------------------------------------------------------

    def add_system(self, system: Any) -> None:
        """Schedule a user system (needs ``name``, ``stage``, ``order`` and its stage's method).

        Stage methods: clear ``clear(force)``, force ``accumulate(position, velocity, force)``,
        integrate ``advance(columns, dt, forces)``, constrain ``constrain(columns, start, dt)``
        (``start``: the state the step began from), record ``observe(view)``. A system with a
        ``rebuild(view)`` method gets it called after each rebuild of the model. ``view`` is
        the world's :attr:`view` (a :class:`~motes.ecs.contracts.WorldView`).
        """
        Schedule([*self._user_systems, system])  # a taken name fails here
        self._user_systems.append(system)
        self._model_dirty = True

    def remove_system(self, name: str) -> Any:
        """Take a user system out of the schedule."""
        for index, system in enumerate(self._user_systems):
            if system.name == name:
                del self._user_systems[index]
                self._model_dirty = True
                return system
        raise KeyError(name)

    # --- reading -------------------------------------------------------------------------------

    @property
    def view(self) -> View:
        """What systems and tools read of this world (:mod:`motes.ecs.view`): its columns and
        tables, the model in use, counters that move with changes."""
        return self._view

    @property
    def entity_ids(self) -> np.ndarray:
        """The live particles' ids, int64 (N,), ascending: a snapshot, as :attr:`positions`."""
        return self._snapshot("row_entity")

    @property
    def positions(self) -> np.ndarray:
        """The live particles' positions, float64 (N, 3), m, rows in :attr:`entity_ids` order.

        A snapshot: a read-only copy made at each read, which does not follow later steps (a
        write to it raises). Assign to move the particles: ``world.positions = new`` ((N, 3),
        or (3,) for all). The columns the systems step are ``world.view.columns``."""
        return self._snapshot("position")

    @positions.setter
    def positions(self, values: Any) -> None:
        self._assign("position", values)

    @property
    def velocities(self) -> np.ndarray:
        """The live particles' velocities, float64 (N, 3), m/s, as :attr:`positions` (assign
        to set them)."""
        return self._snapshot("velocity")

    @velocities.setter
    def velocities(self, values: Any) -> None:
        self._assign("velocity", values)

    def _snapshot(self, column: str) -> np.ndarray:
        self._flush()
        store = self._entities.store
        array = getattr(store, column)
        ordered = store.in_id_order()
        copy = array[: store.rows].copy() if ordered else array[store.live_rows()]
        copy.flags.writeable = False
        return copy

    def _assign(self, column: str, values: Any) -> None:
        self._flush()
        store = self._entities.store
        shape = (store.live, 3)
        try:
            new = np.broadcast_to(np.asarray(values, dtype=np.float64), shape)
        except ValueError:
            given = np.shape(values)
            raise ValueError(
                f"{column}s: expected {shape[0]} rows of 3 (or one for all), got shape {given}"
            ) from None
        array = getattr(store, column)
        if store.in_id_order():
            array[: store.rows] = new
        else:
            array[store.live_rows()] = new

    def _positions_of(self, ids: Any) -> np.ndarray:
        """Positions (m) of particles ``ids``, float64 (K, 3), a copy."""
        return self._entities.store.position[self._view.rows(ids)]

    def particle_count(self) -> int:
        """Number of live particles N."""
        self._flush()
        return self._entities.store.live

    def component(self, entity: int, component_type: type[C]) -> C:
        """The ``component_type`` component of ``entity``: a live view of the world's data.

        :class:`UnknownEntityError` if ``entity`` is not in the world, ``KeyError`` if it has no
        such component.
        """
        self._flush()
        kind = self._entities.kind(int(entity))
        if kind == GONE or kind in QUEUED:
            raise UnknownEntityError(int(entity), "component")
        if not self.has(entity, component_type):
            raise KeyError(f"entity {entity} has no {component_type.__name__} component")
        entities = self._entities
        if kind == PARTICLE and component_type is Name:
            return Name(entities.names[int(entity)])  # type: ignore[return-value,unused-ignore]
        if (
            kind == PARTICLE
            and (
                component_type in STATE_COLUMNS
                or component_type is Mass
                or component_type in entities.tables
            )
        ) or kind == SPRING:
            return entities.handle(int(entity), component_type)  # type: ignore[no-any-return,unused-ignore]
        esper_id = entities.esper_id(int(entity))
        assert esper_id is not None  # has() said so
        with entities.in_esper():
            found = esper.component_for_entity(esper_id, component_type)
        return found  # type: ignore[no-any-return,unused-ignore]

    def has(self, entity: int, component_type: type) -> bool:
        """Whether ``entity`` has a component of ``component_type``."""
        self._flush()
        entities = self._entities
        kind = entities.kind(int(entity))
        if kind == PARTICLE:
            if component_type in STATE_COLUMNS or component_type is Mass:
                return True
            if component_type is Name:
                return int(entity) in entities.names
            table = entities.tables.get(component_type)
            if table is not None:
                return table.has(entities.row(int(entity)))
        if kind == SPRING:
            return component_type is Spring
        esper_id = entities.esper_id(int(entity))
        if esper_id is None:
            return False
        with entities.in_esper():
            return esper.has_component(esper_id, component_type)

    def query(self, component_type: type[C]) -> list[tuple[int, C]]:
        """(entity, component) pairs for ``component_type``, sorted by entity id."""
        self._flush()
        entities = self._entities
        if component_type in STATE_COLUMNS or component_type is Mass:
            ids = self.entity_ids.tolist()
        elif component_type is Spring:
            springs = entities.springs
            ids = springs.entities[springs.alive].tolist()
        elif component_type is Name:
            ids = sorted(entities.names)
        elif component_type in entities.tables:
            ids = sorted(entities.tables[component_type].entities.tolist())
        else:
            with entities.in_esper():
                found = esper.get_component(component_type)
            pairs = [(entities.motes_id(e), c) for e, c in found]
            return sorted(pairs, key=lambda pair: pair[0])
        return [(entity, self.component(entity, component_type)) for entity in ids]

    @property
    def schedule(self) -> Schedule:
        """The systems that a step runs, in order."""
        self._ensure_built()
        return self._schedule

    # --- stepping ------------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds: the clear, force, integrate and constrain stages, then
        apply the structural changes the step asked for (lifetimes, emitters, systems), then
        the record stage (see :mod:`motes.ecs.schedule`)."""
        self._ensure_built()
        columns, forces, integrator = self._entities.store.columns, self._forces, self._integrator
        assert forces is not None and integrator is not None
        self._stepping = True
        try:
            governor = forces.governor  # times the stages that may run on two threads (halves)
            started = perf_counter() if governor is not None else 0.0
            if integrator.needs_start_forces and not integrator.forces_at_start(columns, forces):
                forces(columns.state, columns.force)  # the clear and force stages
            start = self._keep_start(columns) if self._constrain else None
            check = integrator.step(columns, dt, forces)
            if governor is not None:
                governor.observe(perf_counter() - started)
            for system in self._post_step:
                system.advance(columns, dt, forces)
            if start is not None:
                for system in self._constrain:
                    system.constrain(columns, start, dt)
                check = check if self._constrain_keeps_finite else None
            # What the integrator found scanning the new state (see Integrator.step), trusted
            # only if no later system could have changed it; None makes the guard scan itself.
            self._state_check = check if self._post_step_keeps_finite else None
            self.frame += 1
            self.time += dt
            self._last_dt = dt
        finally:
            self._stepping = False
        if self._changes:
            self._state_check = None  # rows may have moved: the guard scans the new state
            self._ensure_built()
        self._stepping = True
        try:
            for system in self._record_systems:
                system.observe(self._view)
        finally:
            self._stepping = False
        self._flush()

    def _keep_start(self, columns: Columns) -> State:
        """Copies of the positions and velocities the step starts from, for the constrain stage."""
        x0, v0 = self._start
        n = columns.count
        if x0.shape[0] < n:
            x0, v0 = np.zeros((2 * n, 3)), np.zeros((2 * n, 3))
            self._start = (x0, v0)
        start = State(x0[:n], v0[:n])
        np.copyto(start.position, columns.state.position)
        np.copyto(start.velocity, columns.state.velocity)
        return start

    def run(self, frames: int, dt: float) -> None:
        """Take ``frames`` steps of ``dt`` seconds."""
        for _ in range(frames):
            self.step(dt)

    def advance(self, elapsed: float, dt: float | None = None, max_steps: int = 8) -> float:
        """A game loop's fixed steps: add ``elapsed`` s of real time and take as many steps of
        ``dt`` (default: the latest step's) as it covers, never more than ``max_steps`` (time a
        slow frame could not catch up is dropped, so it cannot spiral). Returns the fraction
        of a step left over, in [0, 1), for :meth:`interpolated_positions`."""
        step = self._last_dt if dt is None else float(dt)
        if not step > 0.0:
            raise ValueError(f"advance: dt must be > 0 s, got {step} (give dt on the first call)")
        self._accumulated += max(float(elapsed), 0.0)
        steps = min(int(self._accumulated // step), max_steps)
        for done in range(steps):
            if done == steps - 1:
                self._keep_previous()
            self.step(step)
        self._accumulated -= steps * step
        if self._accumulated >= step:  # more than max_steps were due: drop what is left
            self._accumulated %= step
        return self._accumulated / step

    def _keep_previous(self) -> None:
        store = self._entities.store
        self._flush()
        self._previous = (
            store.position[: store.rows].copy(),
            store.row_entity[: store.rows].copy(),
        )

    def interpolated_positions(self, alpha: float) -> np.ndarray:
        """Positions to draw between the last two steps, float64 (N, 3), rows in
        :attr:`entity_ids` order: (1 - alpha) of the previous step's plus alpha of the last
        one's, for the particles that existed at both (new ones are drawn where they are)."""
        self._flush()
        store = self._entities.store
        rows = store.live_rows()
        now = store.position[rows]
        if self._previous is None:
            return now
        before, owners = self._previous
        same = rows < owners.shape[0]
        same[same] = owners[rows[same]] == store.row_entity[rows[same]]
        now[same] = (1.0 - alpha) * before[rows[same]] + alpha * now[same]
        return now

    def _profile(self, frames: int, dt: float) -> tuple[list[SystemCost], float]:
        """(``view.profile``: see :meth:`motes.ecs.view.View.profile`.)"""
        self.step(dt)  # build, load the kernels, warm the caches
        clear = SystemCost(
            "clear", "clear-forces", "zero the accumulators, then add the constant forces"
        )
        costs = [clear]
        stand_ins: dict[int, Any] = {}
        for system in self.schedule:
            if system.stage == Stage.CLEAR:
                continue
            describe = getattr(system, "describe", None)
            cost = SystemCost(system.stage.label, system.name, describe() if describe else "")
            costs.append(cost)
            if getattr(system, "constant", False):
                cost.description += " (constant: folded into clear)"
                continue
            method = _STAGE_METHOD[system.stage]
            if system.stage == Stage.INTEGRATE and system is not self._integrator:
                method = "advance"
            stand_ins[id(system)] = Timed(system, method, cost)
        evaluator = self._view.evaluator
        models = [stand_ins[id(m)] for m in evaluator.models]
        self._forces = TimedEvaluator(evaluator, models, clear)
        self._integrator = stand_ins[id(self._integrator)]
        self._post_step = [stand_ins[id(s)] for s in self._post_step]
        self._constrain = [stand_ins[id(s)] for s in self._constrain]
        self._record_systems = [stand_ins[id(s)] for s in self._record_systems]
        try:
            started = perf_counter()
            self.run(frames, dt)
            total = (perf_counter() - started) / frames
        finally:
            self._model_dirty = True  # rebuild without the stand-ins before the next step
        for cost in costs:
            cost.seconds /= frames
        return costs, total

    # --- scenes and recordings (provided by the front-ends: motes.ecs.registry.front_end) ------

    def record(
        self,
        path: str,
        every: int = 1,
        keyframe_every: int = 10,
        layers: Iterable[str] = ("points", "springs", "energy", "state"),
        live: bool | str = False,
    ) -> Any:
        """A context manager recording this world to ``path`` (.rrd) while its block steps it::

            with world.record("replays/mine.rrd", every=10):
                world.run(600, 1 / 600)

        Frame 0 (the current state) and every ``every``-th frame after; the exact state on every
        ``keyframe_every``-th recorded frame and the last; ``layers`` as ``motes run --layers``;
        ``live``: True to stream to a spawned viewer too, or a viewer's ``rerun+http://`` URL.
        The recording embeds :meth:`to_scene`'s scene, so ``motes replay`` re-simulates it (see
        :mod:`motes.replay.session`). It yields the :class:`RerunRecorder` system."""
        return front_end("record")(self, path, every, keyframe_every, layers, live)

    def to_scene(self, dt: float | None = None, frames: int | None = None) -> str:
        """The TOML text of a scene of this world's current state and parameters, exact: the
        world :meth:`from_scene_text` builds from it steps bit for bit as this one. ``dt`` (s) and
        ``frames`` fill its ``[world]`` table. Raises an error naming what a scene cannot
        express (user systems, user components, live sparks' lifetimes)."""
        text: str = front_end("to_scene")(self, dt, frames)
        return text

    @classmethod
    def from_scene(cls, source: Any) -> World:
        """The world of a scene file's path (a ``Path`` or a string) or a built-in scene's name."""
        world: World = front_end("from_scene")(source)
        return world

    @classmethod
    def from_scene_text(cls, text: str) -> World:
        """The world of a scene's TOML ``text``, such as :meth:`to_scene` returns."""
        world: World = front_end("from_scene_text")(text)
        return world

    # --- applying changes ----------------------------------------------------------------------

    def _flush(self) -> None:
        """Apply the queued changes (not during a step: then at its end)."""
        edits = self._entities.mass_changed
        if self._stepping or not (self._changes or edits):
            return
        touched = BatchEffects()
        if edits:
            touched.mass_rows.append(np.array(edits, dtype=np.int64))
            edits.clear()
        changes, entities = self._changes, self._entities
        if entities.churn(changes, self.time, touched):  # particles out, particles in, no more
            self._applied(touched)
            return
        despawned = changes.despawned_ids()
        entities.store.ids.marked[despawned] = 0
        if changes.cancels:
            queued = entities.store.ids.pending(despawned)
            self._cancel(despawned[queued])
            entities.despawn(despawned[~queued], touched)
        else:
            entities.despawn(despawned, touched)
        if changes.springs:
            self._drop_springs_to(despawned)
        self._drop_bonds_to(despawned)
        for batch in changes.batches():
            if isinstance(batch, ParticleSpawn):
                entities.spawn(batch, self.time, touched)
            else:
                entity, components = batch
                entities.spawn_other(entity, components, touched)
        for action, entity, component in changes.edits:
            if action == "add_many":
                ids, kind, values = component
                entities.add_many(ids, kind, values, touched)
                continue
            if entities.kind(entity) == GONE:
                continue  # despawned in this batch
            if action == "add":
                entities.add_component(entity, component, touched)
            else:
                entities.remove_component(entity, component, touched)
        springs = merged_springs(changes.springs)
        if springs is not None:
            entities.connect(springs)
        self._applied(touched)

    def _applied(self, touched: BatchEffects) -> None:
        """The end of a batch: empty the queue, compact if holes abound, update the model."""
        entities = self._entities
        self._changes.clear()
        self._version += 1
        if entities.store.wants_compaction():
            entities.compact(touched)
        if entities.springs.wants_compaction():
            entities.compact_springs()
        self._touched(touched)

    def _cancel(self, ids: np.ndarray) -> None:
        """Drop queued spawns of ``ids``, despawned before they were applied."""
        if not ids.size:
            return
        gone = set(ids.tolist())
        kept: list[Any] = []
        for item in self._changes.spawns:
            if isinstance(item, SingleSpawn):
                if item.entity not in gone:
                    kept.append(item)
            elif isinstance(item, ParticleSpawn):
                keep = ~np.isin(item.ids, ids)
                kept.append(subset(item, np.flatnonzero(keep)))
            elif item[0] not in gone:
                kept.append(item)
        self._changes.keep_spawns(kept)
        for springs in self._changes.springs:
            keep = ~np.isin(springs.ids, ids)
            springs.ids, springs.a, springs.b = springs.ids[keep], springs.a[keep], springs.b[keep]
            springs.values = {k: v[keep] for k, v in springs.values.items()}
        self._entities.store.ids.kind[ids] = GONE

    def _drop_springs_to(self, ids: np.ndarray) -> None:
        """Drop queued springs with an end in ``ids``: a despawned particle takes its springs
        along, those asked for before its despawn in the same batch too."""
        if not ids.size:
            return
        for springs in self._changes.springs:
            keep = ~(np.isin(springs.a, ids) | np.isin(springs.b, ids))
            if keep.all():
                continue
            dropped = springs.ids[~keep]
            self._entities.store.ids.kind[dropped] = GONE
            springs.ids, springs.a, springs.b = springs.ids[keep], springs.a[keep], springs.b[keep]
            springs.values = {k: v[keep] for k, v in springs.values.items()}

    def _drop_bonds_to(self, ids: np.ndarray) -> None:
        """Drop queued rods and cables with an end in ``ids`` (as :meth:`_drop_springs_to`)."""
        spawns = self._changes.spawns
        if not ids.size or not self._changes.others:
            return
        gone = set(ids.tolist())
        kept: list[Any] = []
        for item in spawns:
            if isinstance(item, tuple) and any(
                isinstance(c, Rod | Cable) and gone.intersection(c.ends()) for c in item[1]
            ):
                self._entities.store.ids.kind[item[0]] = GONE
                continue
            kept.append(item)
        self._changes.keep_spawns(kept)

    def _compact_now(self) -> None:
        self._version += 1
        touched = BatchEffects()
        self._entities.compact(touched)
        self._touched(touched)

    def _touched(self, touched: BatchEffects) -> None:
        """Tell the model what a batch changed: wire again, or just refresh the rows."""
        if touched.kinds or touched.grew or touched.moved is not None:
            self._layout_dirty = True
        elif not self._layout_dirty:
            rows = touched.rows()
            if rows.size and self._constant:
                self._set_base(rows)

    # --- building the model --------------------------------------------------------------------

    def _ensure_built(self) -> None:
        self._flush()
        if self._model_dirty:
            self._models = {}
            self._integrator = None
            self._model_dirty = False
            self._wire()
        elif self._layout_dirty:
            self._wire()

    def _wire(self) -> None:
        """Make the systems the components want (keeping those already made), the integrator
        for the rows in use, the schedule and the force evaluator."""
        with small_pages():  # the integrator's scratch and the models' arrays (ecs/pages.py)
            self._wire_now()

    def _wire_now(self) -> None:
        self._layout_dirty = False
        store, view = self._entities.store, self._view
        columns = store.columns
        if self._integrator is None or self._integrator_rows != columns.count:
            self._integrator = integrator_class(self.integrator)(columns.count)
            self._integrator_rows = columns.count
        wanted: dict[str, Any] = {}
        for name, cls in systems().items():
            if cls.wanted(view):
                wanted[name] = self._models.get(name) or cls(view)
        self._models = wanted
        for model in wanted.values():
            if hasattr(model, "sync"):
                model.sync(view)
        schedule = Schedule([*wanted.values(), self._integrator])
        for system in self._user_systems:
            schedule.add(system)
        self._schedule = schedule
        for system in self._user_systems:
            if hasattr(system, "rebuild"):
                system.rebuild(view)
        models = schedule.stage(Stage.FORCE)
        self._constant = [m for m in models if getattr(m, "constant", False)]
        if self._base.shape[0] < store.capacity:
            self._base = np.zeros((store.capacity, 3))
        base = None
        if self._constant:
            base = self._base[: columns.count]
            self._set_base(slice(0, columns.count))
        self._forces = Evaluator(
            schedule.stage(Stage.CLEAR), models, columns.count, self._governor, base
        )
        if self._forces.governor is not None:
            self._governor = self._forces.governor
            for system in (*self._forces.models, self._integrator):
                if hasattr(system, "load_kernels"):
                    system.load_kernels()
        integrate = schedule.stage(Stage.INTEGRATE)
        self._post_step = [s for s in integrate if s is not self._integrator]
        self._post_step_keeps_finite = all(
            getattr(s, "keeps_finite", False) for s in self._post_step
        )
        self._constrain = schedule.stage(Stage.CONSTRAIN)
        self._constrain_keeps_finite = all(
            getattr(s, "keeps_finite", False) for s in self._constrain
        )
        self._record_systems = schedule.stage(Stage.RECORD)

    def _set_base(self, rows: np.ndarray | slice) -> None:
        """The constant forces of ``rows``: the first constant model's, plus any others'."""
        constant = self._constant
        write = getattr(constant[0], "write_constant_force", None)
        if write is not None and isinstance(rows, np.ndarray):  # a batch's rows, in place
            write(rows, self._base)
        else:
            self._base[rows] = constant[0].constant_force(rows)
        for model in constant[1:]:
            self._base[rows] += model.constant_force(rows)


def _forget_esper_world(name: str) -> None:
    if name in esper.list_worlds():
        if esper.current_world == name:
            esper.switch_world("default")
        esper.delete_world(name)


_STAGE_METHOD = {
    Stage.FORCE: "accumulate",
    Stage.INTEGRATE: "step",
    Stage.CONSTRAIN: "constrain",
    Stage.RECORD: "observe",
}

__all__ = ["DEFAULT_GRAVITY", "GRAVITATIONAL_CONSTANT", "Force", "Position", "Velocity", "World"]
