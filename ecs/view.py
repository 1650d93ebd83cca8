"""What systems and tools read of a world: :class:`View`, the world's ``view``.

A :class:`~motes.ecs.world.World`'s own names are the game's: compose, step, read the live
particles. Systems get :class:`View` instead, which implements
:class:`~motes.ecs.contracts.WorldView` (the contract a system may rely on: columns, tables,
the model in use, counters that move with changes, and the two changes a system may ask for).
Front-ends, tools and tests reach the same object through ``world.view``; its last section
holds what only they use (the force evaluator, energies, profiling, restarts, what a scene
writer lists).
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar

import esper
import numpy as np

from motes.components import ContactSettings, Name
from motes.components.base import Parameters
from motes.ecs.columns import Columns, State
from motes.ecs.contracts import ForceModel, Integrator, WorldView
from motes.ecs.entities import Entities
from motes.ecs.errors import UnknownEntityError
from motes.ecs.evaluator import Evaluator
from motes.ecs.particle_store import OTHER, PARTICLE
from motes.ecs.profile import SystemCost, TimedEvaluator
from motes.ecs.schedule import Schedule, Stage
from motes.ecs.tables import RowTable, SpringTable

C = TypeVar("C")


class Owner(Protocol):
    """What a view reads of its world (a :class:`~motes.ecs.world.World`, which this module
    cannot name: the world imports it): the world's settings, clock and calls, and the private
    parts the systems' face shows."""

    gravity: np.ndarray
    gravitational_constant: float
    softening: float
    contacts: ContactSettings
    frame: int
    time: float
    _last_dt: float
    _entities: Entities
    _integrator: Integrator | None
    _forces: Evaluator | TimedEvaluator | None
    _state_check: tuple[int, int] | None
    _version: int
    _user_systems: list[Any]

    @property
    def schedule(self) -> Schedule: ...
    def query(self, component_type: type[C]) -> list[tuple[int, C]]: ...
    def particle_count(self) -> int: ...
    def spawn_particles(self, *args: Any, **options: Any) -> np.ndarray: ...
    def despawn_many(self, ids: Any) -> None: ...
    def _flush(self) -> None: ...
    def _ensure_built(self) -> None: ...
    def _compact_now(self) -> None: ...
    def _profile(self, frames: int, dt: float) -> tuple[list[SystemCost], float]: ...


class View:
    """A world as its systems see it (see the module docstring); made by the world, once."""

    def __init__(self, world: Owner) -> None:
        self._world = world
        self._entities = world._entities

    # --- settings and the clock ---------------------------------------------------------------

    @property
    def gravity(self) -> np.ndarray:
        return self._world.gravity

    @property
    def gravitational_constant(self) -> float:
        return self._world.gravitational_constant

    @property
    def softening(self) -> float:
        return self._world.softening

    @property
    def contacts(self) -> ContactSettings:
        return self._world.contacts

    @property
    def frame(self) -> int:
        return self._world.frame

    @property
    def time(self) -> float:
        return self._world.time

    @property
    def last_dt(self) -> float:
        return self._world._last_dt

    # --- particles ------------------------------------------------------------------------------

    @property
    def columns(self) -> Columns:
        self._world._ensure_built()
        return self._entities.store.columns

    @property
    def built_columns(self) -> Columns:
        return self._entities.store.columns

    @property
    def born(self) -> np.ndarray:
        store = self._entities.store
        return store.born[: store.rows]

    @property
    def mass_version(self) -> int:
        return self._entities.store.mass_version

    def rows(self, ids: Any) -> np.ndarray:
        self._world._flush()
        ids = np.asarray(ids, dtype=np.int64)
        store = self._entities.store
        bad = store.ids.kinds(ids.reshape(-1)) != PARTICLE
        if bad.any():
            raise UnknownEntityError(int(ids.reshape(-1)[np.flatnonzero(bad)[0]]), "not a particle")
        return store.ids.index[ids]

    def live_rows(self) -> np.ndarray:
        self._world._flush()
        return self._entities.store.live_rows()

    def particle_count(self) -> int:
        return self._world.particle_count()

    @property
    def next_id(self) -> int:
        return self._entities.store.ids.next_id

    # --- tables and other entities --------------------------------------------------------------

    def table(self, component_type: type[Parameters]) -> RowTable:
        return self._entities.table(component_type)

    @property
    def springs(self) -> SpringTable:
        return self._entities.springs

    def query(self, component_type: type[C]) -> list[tuple[int, C]]:
        return self._world.query(component_type)

    def label(self, entity: int) -> str:
        name = self.name(entity)
        return repr(name) if name is not None else f"entity {entity}"

    # --- the model --------------------------------------------------------------------------------

    @property
    def schedule(self) -> Schedule:
        return self._world.schedule

    def force_models(self) -> list[ForceModel]:
        return [s for s in self.schedule.stage(Stage.FORCE) if isinstance(s, ForceModel)]

    def active_integrator(self) -> Integrator:
        world = self._world
        world._ensure_built()
        assert world._integrator is not None
        return world._integrator

    @property
    def state_check(self) -> tuple[int, int] | None:
        return self._world._state_check

    @property
    def version(self) -> int:
        return self._world._version

    @property
    def constraint_version(self) -> int:
        self._world._flush()
        return self._entities.constraint_version

    # --- the changes a system may ask for -------------------------------------------------------

    def spawn_particles(self, *args: Any, **options: Any) -> np.ndarray:
        return self._world.spawn_particles(*args, **options)

    def despawn_many(self, ids: Any) -> None:
        self._world.despawn_many(ids)

    # --- for front-ends, tools and tests (no system needs these) --------------------------------

    @property
    def evaluator(self) -> Evaluator:
        """The force evaluator of the current model: the clear and force stages on any state
        (``evaluator(state, out)``; ``evaluator.evaluations`` counts its calls since the model
        was last built)."""
        world = self._world
        world._ensure_built()
        assert isinstance(world._forces, Evaluator)
        return world._forces

    def kinetic_energy(self, state: State | None = None) -> float:
        """Sum of m |v|^2 / 2 over movable particles, J (of ``state``, default the world's)."""
        columns = self.columns
        velocity = (state or columns.state).velocity
        finite = columns.inverse_mass > 0
        speed2 = np.einsum("ij,ij->i", velocity, velocity)
        return float(0.5 * np.dot(columns.mass[finite], speed2[finite]))

    def potential_energy(self, state: State | None = None) -> float:
        """Sum of the potential energies of the active force models, J."""
        position = (state or self.columns.state).position
        return float(sum(model.potential_energy(position) for model in self.force_models()))

    def profile(self, frames: int, dt: float) -> tuple[list[SystemCost], float]:
        """Step the world ``frames`` times (after one untimed step) timing every system: the cost
        per step (s) of each, in schedule order with the clear stage first, and of the whole
        step (see :mod:`motes.ecs.profile`).

        The world really steps, and a model rebuild during the run ends the timing of the
        systems it replaces: profile a copy (a world built the same way) before a real run.
        """
        return self._world._profile(frames, dt)

    def compact(self) -> None:
        """Move the live particles to the first rows, in id order (the world also does this by
        itself once fewer than half its rows hold particles)."""
        self._world._flush()
        self._world._compact_now()

    def skip_ids(self, next_id: int) -> None:
        """Make ``next_id`` the next id handed out (for a restart, which must give its entities
        the ids of the run it restarts); the ids passed over can be given once, by
        ``spawn_particles(..., ids=...)``."""
        self._entities.store.ids.skip_to(int(next_id))

    @property
    def user_systems(self) -> tuple[Any, ...]:
        """The systems given to ``World.add_system``, in the order given."""
        return tuple(self._world._user_systems)

    def name(self, entity: int) -> str | None:
        """The text of ``entity``'s :class:`Name`, or None when it has none."""
        entities = self._entities
        name = entities.names.get(int(entity))
        if name is None and entities.kind(int(entity)) == OTHER:
            esper_id = entities.esper_id(int(entity))
            with entities.in_esper():
                found = esper.try_component(esper_id, Name) if esper_id is not None else None
            name = found.text if found is not None else None
        return name

    def parameter_types(self) -> list[type]:
        """The per-particle parameter component types some live particle has (their tables)."""
        self._world._flush()
        return [kind for kind, table in self._entities.tables.items() if table.count]

    def esper_components(self) -> list[tuple[int, tuple[Any, ...]]]:
        """(entity, components) of every entity whose components live in esper (entities that
        are neither particles nor springs, and particles' user components), by id."""
        self._world._flush()
        entities = self._entities
        with entities.in_esper():
            found: list[tuple[int, tuple[Any, ...]]] = [
                (entities.motes_id(e), tuple(esper.components_for_entity(e)))
                for e in entities.esper_entities()
            ]
        return sorted(found, key=lambda pair: pair[0])


def _implements(view: View) -> WorldView:
    """(For the type checker: a :class:`View` is a :class:`WorldView`.)"""
    return view
