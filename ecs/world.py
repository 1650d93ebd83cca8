"""The world: a facade over an esper world that steps its particles on numpy columns.

Entities and components live in esper, where users compose worlds. The per-frame work runs on the
columns of :mod:`motes.ecs.storage`, rebuilt only when the structure changes, through the stages
of :mod:`motes.ecs.schedule`. Which force models run is decided by the components present; the
systems come from :mod:`motes.ecs.registry`, which the core fills from entry points, never by
importing them.
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from time import perf_counter
from typing import Any, TypeVar

import esper
import numpy as np

from motes.components import Force, Mass, Name, Position, Spring, Velocity
from motes.components.base import Parameters, vector3
from motes.ecs.contracts import ForceModel, Integrator
from motes.ecs.esper_access import UNKNOWN, cached_query
from motes.ecs.evaluator import Evaluator
from motes.ecs.governor import ThreadGovernor
from motes.ecs.profile import SystemCost, Timed, TimedEvaluator
from motes.ecs.registry import integrator_class, systems
from motes.ecs.schedule import Schedule, Stage
from motes.ecs.storage import Columns, State, build_columns

DEFAULT_GRAVITY = (0.0, 0.0, -9.807)
"""m/s^2, z up."""
GRAVITATIONAL_CONSTANT = 6.674e-11
"""m^3 kg^-1 s^-2."""
DEFAULT_INTEGRATOR = "semi-implicit-euler"

C = TypeVar("C")
_world_ids = itertools.count(1)


class World:
    """A particle world.

    ``gravity``: uniform acceleration, m/s^2, shape (3,). ``integrator``: a registered name.
    ``gravitational_constant`` (m^3 kg^-1 s^-2) and ``softening`` (m, Plummer) set pairwise gravity
    among particles marked :class:`~motes.components.Gravitating`.

    Compose with :meth:`spawn` and :meth:`connect`, advance with :meth:`step` or :meth:`run`, read
    state through :attr:`positions` / :attr:`velocities` or the components' views.
    """

    def __init__(
        self,
        *,
        gravity: Iterable[float] = DEFAULT_GRAVITY,
        integrator: str = DEFAULT_INTEGRATOR,
        gravitational_constant: float = GRAVITATIONAL_CONSTANT,
        softening: float = 0.0,
    ) -> None:
        self._esper_name = f"motes-world-{next(_world_ids)}"
        self._user_systems: list[Any] = []
        self._schedule = Schedule()
        self._columns: Columns | None = None
        self._integrator: Integrator | None = None
        self._forces: Evaluator | TimedEvaluator | None = None
        self._post_step: list[Any] = []
        self._record_systems: list[Any] = []
        self._post_step_keeps_finite = True
        self._probe: object = None
        self._structure_dirty = True
        self._model_dirty = True
        self._building = False
        self._governor: ThreadGovernor | None = None  # kept across rebuilds (motes.ecs.governor)
        self.gravity = gravity
        self.integrator = integrator
        self.gravitational_constant = gravitational_constant
        self.softening = softening
        self.frame = 0
        """Steps taken since the world was made."""
        self.time = 0.0
        """Simulated time in s: the sum of the dt of every step."""
        self.last_dt = 0.0
        """The dt of the latest step, s."""
        self.state_check: tuple[int, int] | None = None
        """(row, 0 position / 1 velocity) of the first bad value the integrator saw, (-1, -1)."""
        with self._esper():
            pass
        weakref.finalize(self, _forget_esper_world, self._esper_name)

    # --- settings that change the model --------------------------------------------------------

    @property
    def gravity(self) -> np.ndarray:
        """Uniform gravity, m/s^2, float64 (3,), read-only: assign a new vector to change it."""
        return self._gravity

    @gravity.setter
    def gravity(self, value: Iterable[float]) -> None:
        vector = vector3(value, "gravity")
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
        self._gravitational_constant = float(value)
        self._model_dirty = True

    @property
    def softening(self) -> float:
        """Plummer softening length of pairwise gravity, m."""
        return self._softening

    @softening.setter
    def softening(self, value: float) -> None:
        self._softening = float(value)
        self._model_dirty = True

    # --- composing ------------------------------------------------------------------------------

    def spawn(self, *components: Any) -> int:
        """Create an entity with ``components`` and return its id.

        An entity with a :class:`Position` and a :class:`Mass` is a particle; it gets a zero
        :class:`Velocity` and a :class:`Force` accumulator if it has none.
        """
        types = {type(c) for c in components}
        if Position in types and Mass in types:
            if Velocity not in types:
                components = (*components, Velocity())
            if Force not in types:
                components = (*components, Force())
        with self._esper():
            entity = esper.create_entity(*components)
        self._structure_dirty = True
        return entity

    def spawn_particle(
        self,
        position: Iterable[float],
        velocity: Iterable[float] = (0.0, 0.0, 0.0),
        mass: float = 1.0,
        *components: Any,
    ) -> int:
        """Spawn a particle at ``position`` (m) with ``velocity`` (m/s) and ``mass`` (kg)."""
        return self.spawn(
            Position(np.asarray(position, float)),
            Velocity(np.asarray(velocity, float)),
            Mass(mass),
            *components,
        )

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
        if rest_length is None:
            pa = self.component(a, Position).value
            pb = self.component(b, Position).value
            rest_length = float(np.linalg.norm(pa - pb))
        return self.spawn(Spring(a, b, stiffness, rest_length, bungee))

    def connect_grid(
        self, ids: Sequence[int], columns: int, stiffness: float, rest_length: float | None = None
    ) -> list[int]:
        """Join a grid of particles to their right and lower neighbours: a cloth's springs.

        ``ids`` lists the particles row by row, ``columns`` to a row. For each particle in turn
        the spring to its right comes before the one below it, so the springs (2 R C - R - C of
        them, returned) have a fixed, documented order. Stiffness N/m, rest length m (default:
        each spring's current length).
        """
        rows = len(ids) // columns
        if rows * columns != len(ids):
            raise ValueError(f"{len(ids)} particles do not fill rows of {columns}")
        springs = []
        for i in range(rows):
            for j in range(columns):
                here = ids[i * columns + j]
                if j + 1 < columns:
                    springs.append(
                        self.connect(here, ids[i * columns + j + 1], stiffness, rest_length)
                    )
                if i + 1 < rows:
                    springs.append(
                        self.connect(here, ids[(i + 1) * columns + j], stiffness, rest_length)
                    )
        return springs

    def add_component(self, entity: int, component: Any) -> None:
        """Give ``entity`` a component (replacing one of the same type)."""
        with self._esper():
            esper.add_component(entity, component)
        self._structure_dirty = True

    def remove_component(self, entity: int, component_type: type[C]) -> C:
        """Take a component off ``entity`` and return it."""
        with self._esper():
            component = esper.remove_component(entity, component_type)
        self._structure_dirty = True
        return component

    def despawn(self, entity: int) -> None:
        """Delete ``entity`` now (not deferred, unlike esper's default)."""
        with self._esper():
            esper.delete_entity(entity, immediate=True)
        self._structure_dirty = True

    def component(self, entity: int, component_type: type[C]) -> C:
        """The ``component_type`` component of ``entity`` (``KeyError`` if it has none)."""
        with self._esper():
            return esper.component_for_entity(entity, component_type)

    def has(self, entity: int, component_type: type) -> bool:
        """Whether ``entity`` has a component of ``component_type``."""
        with self._esper():
            return esper.has_component(entity, component_type)

    def label(self, entity: int) -> str:
        """How messages name ``entity``: its :class:`Name` quoted, else ``entity N``."""
        with self._esper():
            name = esper.try_component(entity, Name)
        return repr(name.text) if name is not None else f"entity {entity}"

    def query(self, component_type: type[C]) -> list[tuple[int, C]]:
        """(entity, component) pairs for ``component_type``, sorted by entity id."""
        with self._esper():
            return sorted(esper.get_component(component_type), key=lambda pair: pair[0])

    def add_system(self, system: Any) -> None:
        """Schedule a user system (needs ``name``, ``stage``, ``order`` and its stage's method).

        Stage methods: clear ``clear(force)``, force ``accumulate(position, velocity, force)``,
        integrate ``advance(columns, dt, forces)``, record ``observe(world)``. A system with a
        ``rebuild(world)`` method gets it called after each rebuild of the model.
        """
        self._user_systems.append(system)
        self._schedule.add(system)
        self._model_dirty = True

    def remove_system(self, name: str) -> Any:
        """Take a user system out of the schedule."""
        for index, system in enumerate(self._user_systems):
            if system.name == name:
                del self._user_systems[index]
                self._model_dirty = True
                return self._schedule.remove(name)
        raise KeyError(name)

    # --- reading --------------------------------------------------------------------------------

    @property
    def columns(self) -> Columns:
        """The current columns (rebuilt first if the structure changed)."""
        self._ensure_built()
        assert self._columns is not None
        return self._columns

    @property
    def state(self) -> State:
        """Positions and velocities: the live columns, not a copy."""
        return self.columns.state

    @property
    def positions(self) -> np.ndarray:
        """float64, shape (N, 3), m; rows in entity-id order; a live view."""
        return self.columns.state.position

    @property
    def velocities(self) -> np.ndarray:
        """float64, shape (N, 3), m/s; rows in entity-id order; a live view."""
        return self.columns.state.velocity

    @property
    def particles(self) -> np.ndarray:
        """Entity ids of the particles, int64, shape (N,), in row order."""
        return self.columns.entity_ids

    @property
    def schedule(self) -> Schedule:
        """The systems that a step runs, in order."""
        self._ensure_built()
        return self._schedule

    def force_models(self) -> list[ForceModel]:
        """The active force models, in run order."""
        return [s for s in self.schedule.stage(Stage.FORCE) if isinstance(s, ForceModel)]

    def active_integrator(self) -> Integrator:
        """The integrator instance the next step uses."""
        self._ensure_built()
        assert self._integrator is not None
        return self._integrator

    @property
    def evaluator(self) -> Evaluator:
        """The force evaluator of the current model: the clear and force stages on any state."""
        self._ensure_built()
        assert isinstance(self._forces, Evaluator)
        return self._forces

    # --- stepping -------------------------------------------------------------------------------

    def evaluate_forces(self, state: State, out: np.ndarray) -> None:
        """Run the clear and force stages on ``state``, writing the total force (N) into ``out``."""
        self.evaluator(state, out)

    @property
    def force_evaluations(self) -> int:
        """Force-stage evaluations since the model was last built (all stages and integrators)."""
        return self.evaluator.evaluations

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds: clear, force, integrate, record."""
        if self._structure_dirty or self._model_dirty or self._structure_changed():
            self._ensure_built()
        columns, forces, integrator = self._columns, self._forces, self._integrator
        assert columns is not None and forces is not None and integrator is not None
        governor = (
            forces.governor
        )  # times the stages that may run on two threads (motes.ecs.halves)
        started = perf_counter() if governor is not None else 0.0
        if integrator.needs_start_forces and not integrator.forces_at_start(columns, forces):
            forces(columns.state, columns.force)  # the clear and force stages
        check = integrator.step(columns, dt, forces)
        if governor is not None:
            governor.observe(perf_counter() - started)
        for system in self._post_step:
            system.advance(columns, dt, forces)
        # What the integrator found scanning the new state (see Integrator.step), trusted only if
        # no later system could have changed it; None makes the blow-up guard scan it itself.
        self.state_check = check if self._post_step_keeps_finite else None
        self.frame += 1
        self.time += dt
        self.last_dt = dt
        for system in self._record_systems:
            system.observe(self)

    def profile(self, frames: int, dt: float) -> tuple[list[SystemCost], float]:
        """Step ``frames`` times (after one untimed step) timing every system: the cost per step
        (s) of each, in schedule order with the clear stage first, and of the whole step.

        The world really steps, and a model rebuild during the run ends the timing of the
        systems it replaces: profile a copy (a world built the same way) before a real run.
        """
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
            if getattr(system, "constant_force", None) is not None:
                cost.description += " (constant: folded into clear)"
                continue
            method = _STAGE_METHOD[system.stage]
            if system.stage == Stage.INTEGRATE and system is not self._integrator:
                method = "advance"
            stand_ins[id(system)] = Timed(system, method, cost)
        evaluator = self.evaluator
        models = [stand_ins[id(m)] for m in evaluator.models]
        self._forces = TimedEvaluator(evaluator, models, clear)
        self._integrator = stand_ins[id(self._integrator)]
        self._post_step = [stand_ins[id(s)] for s in self._post_step]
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

    @property
    def built_columns(self) -> Columns:
        """The columns as of the last rebuild, without checking for changes: for systems that run
        inside a step (after its check); elsewhere use :attr:`columns`."""
        assert self._columns is not None
        return self._columns

    def run(self, frames: int, dt: float) -> None:
        """Take ``frames`` steps of ``dt`` seconds."""
        for _ in range(frames):
            self.step(dt)

    # --- energy ---------------------------------------------------------------------------------

    def kinetic_energy(self, state: State | None = None) -> float:
        """Sum of m |v|^2 / 2 over movable particles, J."""
        columns = self.columns
        velocity = (state or columns.state).velocity
        finite = columns.inverse_mass > 0
        speed2 = np.einsum("ij,ij->i", velocity, velocity)
        return float(0.5 * np.dot(columns.mass[finite], speed2[finite]))

    def potential_energy(self, state: State | None = None) -> float:
        """Sum of the potential energies of the active force models, J."""
        position = (state or self.columns.state).position
        return float(sum(model.potential_energy(position) for model in self.force_models()))

    # --- rebuilding -----------------------------------------------------------------------------

    def _structure_changed(self) -> bool:
        """Whether esper's entities or components changed since the last rebuild.

        esper hands back the same cached list from ``get_component`` until any structural
        change, so an identity test catches changes made through esper directly too.
        """
        if esper.current_world != self._esper_name:
            cached = cached_query(self._esper_name, Position)  # spares two world switches
            if cached is not UNKNOWN:
                return cached is not self._probe
        with self._esper():
            return esper.get_component(Position) is not self._probe

    def _ensure_built(self) -> None:
        if self._building:  # systems read the world while it is being rebuilt
            return
        if not self._structure_dirty:
            changed = self._structure_changed()
            if not changed and not self._model_dirty:
                return
            self._structure_dirty = changed
        self._building = True
        try:
            if self._structure_dirty:
                self._rebuild_columns()
            self._rebuild_model()
        finally:
            self._building = False

    def _rebuild_columns(self) -> None:
        with self._esper():
            for entity, _ in esper.get_components(Position, Mass):
                for kind in (Velocity, Force):  # particles composed through esper directly
                    if not esper.has_component(entity, kind):
                        esper.add_component(entity, kind())
            particles = [
                (entity, pos, esper.component_for_entity(entity, Velocity),
                 esper.component_for_entity(entity, Force), mass)
                for entity, (pos, mass) in esper.get_components(Position, Mass)
            ]  # fmt: skip
        bad = [(e, m.kg) for e, _, _, _, m in particles if not (m.kg > 0)]
        if bad:
            raise ValueError(f"entity {bad[0][0]}: mass must be > 0 kg or inf, got {bad[0][1]}")
        self._columns = build_columns(particles)
        with self._esper():
            self._probe = esper.get_component(Position)
        self._structure_dirty = False
        self._model_dirty = True

    def _rebuild_model(self) -> None:
        columns = self._columns
        assert columns is not None
        notify = _notifier(self)
        with self._esper():
            for entity in esper.get_entities():
                component: Any
                for component in esper.components_for_entity(entity):
                    if isinstance(component, Parameters):
                        component._bind(notify)
            masses = [esper.component_for_entity(int(e), Mass).kg for e in columns.entity_ids]
        columns.set_masses(masses)
        self._integrator = integrator_class(self.integrator)(columns.count)
        builtin = [cls(self) for cls in systems().values() if cls.wanted(self)]
        self._schedule = Schedule([*builtin, self._integrator])
        for system in self._user_systems:
            self._schedule.add(system)
            if hasattr(system, "rebuild"):
                system.rebuild(self)
        clear = self._schedule.stage(Stage.CLEAR)
        models = [s for s in self._schedule.stage(Stage.FORCE)]
        self._forces = Evaluator(clear, models, columns.count, self._governor)
        if self._forces.governor is not None:
            self._governor = self._forces.governor
            for system in (*self._forces.models, self._integrator):
                if hasattr(system, "prime"):
                    system.prime()
        integrate = self._schedule.stage(Stage.INTEGRATE)
        self._post_step = [s for s in integrate if s is not self._integrator]
        self._post_step_keeps_finite = all(
            getattr(s, "keeps_finite", False) for s in self._post_step
        )
        self._record_systems = self._schedule.stage(Stage.RECORD)
        self._model_dirty = False

    @contextmanager
    def _esper(self) -> Iterator[None]:
        previous = esper.current_world
        if previous == self._esper_name:
            yield
            return
        esper.switch_world(self._esper_name)
        try:
            yield
        finally:
            esper.switch_world(previous)

    def _mark_model_dirty(self) -> None:
        self._model_dirty = True

    def particle_count(self) -> int:
        """Number of particles N."""
        return self.columns.count


def _notifier(world: World) -> Callable[[], None]:
    ref = weakref.ref(world)

    def notify() -> None:
        alive = ref()
        if alive is not None:
            alive._mark_model_dirty()

    return notify


def _forget_esper_world(name: str) -> None:
    if name in esper.list_worlds():
        if esper.current_world == name:
            esper.switch_world("default")
        esper.delete_world(name)


_STAGE_METHOD = {Stage.FORCE: "accumulate", Stage.INTEGRATE: "step", Stage.RECORD: "observe"}

__all__ = ["DEFAULT_GRAVITY", "GRAVITATIONAL_CONSTANT", "World"]
