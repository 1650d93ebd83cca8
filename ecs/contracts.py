"""What a system implements: the contracts of force models, integrators and post-step systems.

A built-in or third-party package implements these classes and registers them (see
:mod:`motes.ecs.registry`); the world builds the ones whose components are present. Systems see
the world only through :class:`WorldView`, the part of it they may read, so this module and the
whole core import no system and no front-end, not even for type annotations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, TypeVar

import numpy as np

from motes.components import ContactSettings
from motes.components.base import Parameters
from motes.ecs.columns import Columns, State
from motes.ecs.schedule import Schedule, Stage
from motes.ecs.tables import RowTable, SpringTable

C = TypeVar("C")


class WorldView(Protocol):
    """What every system is given of a world: in ``wanted(view)``, ``__init__(view)``,
    ``sync(view)``, ``rebuild(view)`` and ``observe(view)`` (the world's ``view``, a
    :class:`motes.ecs.view.View`). Systems read the world through it and ask for changes only
    by its two calls, which the world applies at the end of the step."""

    # --- settings and the clock

    @property
    def gravity(self) -> np.ndarray:
        """Uniform gravity, m/s^2, float64 (3,), read-only."""
        ...

    @property
    def gravitational_constant(self) -> float:
        """G of pairwise gravity, m^3 kg^-1 s^-2."""
        ...

    @property
    def softening(self) -> float:
        """Plummer softening of pairwise gravity, m."""
        ...

    @property
    def contacts(self) -> ContactSettings:
        """The particle-particle contact settings."""
        ...

    @property
    def frame(self) -> int:
        """Steps taken since the world was made."""
        ...

    @property
    def time(self) -> float:
        """Simulated time, s: the sum of the dt of every step."""
        ...

    @property
    def last_dt(self) -> float:
        """The dt of the latest step, s."""
        ...

    # --- particles

    @property
    def columns(self) -> Columns:
        """Views of the rows in use (holes included), after the pending changes are applied
        (between steps; inside a step the changes wait for its end)."""
        ...

    @property
    def built_columns(self) -> Columns:
        """The columns as the step under way began with them (no pending change applied): for
        systems that run inside a step."""
        ...

    @property
    def born(self) -> np.ndarray:
        """Per row in use, the simulated time (s) at which its particle was spawned."""
        ...

    @property
    def mass_version(self) -> int:
        """A count that moves whenever any particle's mass is written."""
        ...

    def rows(self, ids: Any) -> np.ndarray:
        """The rows of particles ``ids`` (int64, same shape) in :attr:`columns`;
        :class:`~motes.ecs.errors.UnknownEntityError` names an id that is no particle."""
        ...

    def live_rows(self) -> np.ndarray:
        """The rows of the live particles in entity-id order, int64 (N,)."""
        ...

    def particle_count(self) -> int:
        """Number of live particles N."""
        ...

    @property
    def next_id(self) -> int:
        """The id the next entity will get (ids only grow)."""
        ...

    # --- tables and other entities

    def table(self, component_type: type[Parameters]) -> RowTable:
        """The table of a per-particle parameter component type (made empty on first use)."""
        ...

    @property
    def springs(self) -> SpringTable:
        """The springs' table."""
        ...

    def query(self, component_type: type[C]) -> list[tuple[int, C]]:
        """(entity, component) pairs of one component type, sorted by entity id."""
        ...

    def label(self, entity: int) -> str:
        """How messages name ``entity``: its :class:`~motes.components.Name` quoted, else
        ``entity N``."""
        ...

    # --- the model

    @property
    def schedule(self) -> Schedule:
        """The systems a step runs, in order."""
        ...

    def force_models(self) -> list[ForceModel]:
        """The active force models, in run order."""
        ...

    def active_integrator(self) -> Integrator:
        """The integrator the next step uses."""
        ...

    @property
    def state_check(self) -> tuple[int, int] | None:
        """What the last step's integrator saw of the state it wrote (see
        :meth:`Integrator.step`), when no later system could have changed it; else None."""
        ...

    @property
    def version(self) -> int:
        """A count that moves with every applied structural change (spawn, despawn, a component
        added or removed, a mass edit, a compaction): for systems that cache what they derive."""
        ...

    @property
    def constraint_version(self) -> int:
        """A count that moves whenever a plane, rod or cable is added or removed (they cannot be
        edited in place): for systems that cache what they gather of them."""
        ...

    # --- the changes a system may ask for (queued: applied at the end of the step)

    def spawn_particles(self, *args: Any, **options: Any) -> np.ndarray:
        """As :meth:`motes.ecs.World.spawn_particles`."""
        ...

    def despawn_many(self, ids: Any) -> None:
        """As :meth:`motes.ecs.World.despawn_many`."""
        ...


@dataclass(frozen=True)
class Segments:
    """Straight segments a force model draws in a recording: springs, anchors.

    ``start_rows``: int64 (L,), the particle at one end. ``end_rows``: int64 (L,), the particle at
    the other end, or None when every segment ends at a fixed point of ``points`` (float64 (L, 3),
    m). ``rest_length``: float64 (L,), m, from which the drawing computes the strain. Segments are
    listed in entity-id order.
    """

    start_rows: np.ndarray
    end_rows: np.ndarray | None
    points: np.ndarray | None
    rest_length: np.ndarray


class ForceModel:
    """A force law: built from a world's components, evaluated on any state.

    Subclasses set ``name``, decide in ``wanted`` whether a world needs them, build their
    parameter arrays in ``__init__`` and add forces in ``accumulate``. A model reads only the
    state it is given, never the world's, so integrators can evaluate it anywhere.
    """

    name: ClassVar[str]
    stage: ClassVar[Stage] = Stage.FORCE
    order: ClassVar[int] = 0
    """The model's slot within the force stage (run order; ties go by name)."""
    velocity_dependent: ClassVar[bool] = False
    has_differential: ClassVar[bool] = False
    constant: ClassVar[bool] = False
    """True for a force that depends on no state (uniform gravity): the world sums such models'
    :meth:`constant_force` into the evaluator's starting forces, row by row as rows change, and
    never calls ``accumulate``."""

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        """True when ``world`` has what this model acts on (else it is left out of the schedule)."""
        raise NotImplementedError

    def __init__(self, world: WorldView) -> None:
        raise NotImplementedError

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        """Add this model's force (N) at ``position`` (m) and ``velocity`` (m/s) into ``force``.

        All three are float64 arrays of shape (N, 3), rows in entity-id order.
        """
        raise NotImplementedError

    def potential_energy(self, position: np.ndarray) -> float:
        """Potential energy (J) at ``position``; 0 for non-conservative models."""
        return 0.0

    def constant_force(self, rows: np.ndarray | slice) -> np.ndarray:
        """A constant model's force (N, float64 (K, 3)) on ``rows`` (int64 (K,), or a slice).

        A model may also have ``write_constant_force(rows, out)``, writing the same values
        into ``out[rows]`` (float64 (capacity, 3)): the world then uses it for a batch's rows,
        which saves the array in between (a changing frame's fixed cost is mostly calls)."""
        raise NotImplementedError

    def sync(self, world: WorldView) -> None:
        """Called when the world wires its systems again (rows moved or grew, components came or
        went): refresh whatever the model derived from the world. Default: nothing."""

    def describe(self) -> str:
        """A short phrase for ``--explain``: what the model acts on."""
        return self.name

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        """Add (df/dx) dx, the force change (N) for a position change ``dx`` (m), into ``out``.

        Only models with ``has_differential`` provide it; implicit integrators treat the others
        explicitly. All arrays float64 (N, 3).
        """
        raise NotImplementedError

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        """Per-particle Gershgorin row sums of M^-1/2 (-df/dx) M^-1/2, (rad/s)^2, shape (N,).

        Their maximum over particles, summed over models, bounds omega_max^2 from above: the
        basis of ``motes check``. None for models without a stiffness (gravity, drag).
        """
        return None

    def decay_rates(self, velocity: np.ndarray, inverse_mass: np.ndarray) -> np.ndarray | None:
        """Per-particle decay rate (1/s) of the velocity-dependent force at ``velocity`` (m/s,
        (N, 3)): the largest eigenvalue of -M^-1 df/dv, shape (N,). An explicit velocity update
        v += dt a(v) is stable while rate * dt < 2. None for models without velocity dependence.
        """
        return None

    def stiffest(self) -> tuple[float, str] | None:
        """The highest angular frequency (rad/s) this model can drive, and what drives it.

        Used to predict the largest stable dt and to explain a blow-up; None if not oscillatory.
        """
        return None

    def segments(self) -> Segments | None:
        """The straight segments this model draws in a recording, or None (the default)."""
        return None

    def load_kernels(self) -> None:
        """Load every kernel a step may call now, not inside a step. Default: nothing."""


class ForceEvaluator(Protocol):
    """The clear and force stages as a function of any state: what integrators call.

    ``evaluator(state, out)`` writes the total force (N, float64 (N, 3)) at ``state`` into
    ``out``. See :class:`motes.ecs.evaluator.Evaluator`, the implementation.
    """

    @property
    def threads(self) -> bool:
        """Whether this step runs the row halves on two threads (same bits either way)."""
        ...

    @property
    def velocity_dependent(self) -> bool:
        """Whether some active model's force depends on velocity."""
        ...

    def __call__(self, state: State, out: np.ndarray) -> None: ...

    def add_differential(self, state: State, dx: np.ndarray, out: np.ndarray) -> None:
        """Add (df/dx) dx of every model that has a differential into ``out``."""
        ...


class Integrator:
    """A time-stepping method: advances a world's columns by ``dt`` in place.

    ``step`` receives the columns, whose ``force`` already holds the forces at the current state
    (the force stage ran), and the force evaluator, which evaluates forces at any other state.
    """

    name: ClassVar[str]
    stage: ClassVar[Stage] = Stage.INTEGRATE
    order: ClassVar[int] = 0
    """The integrator's slot in the integrate stage: before the post-step systems."""
    convergence_order: ClassVar[int]
    """The global error is O(dt ** convergence_order) on smooth problems."""
    stable_omega_dt: ClassVar[float] = 2.0
    """Largest omega * dt for which the method is stable on an undamped oscillator."""
    explicit_omega_dt: ClassVar[float] = math.inf
    """For an implicit method (``stable_omega_dt`` inf): the limit of omega dt, and of decay rate
    times dt, of the forces it treats explicitly (those without a differential)."""
    stable_decay_dt: ClassVar[float] = 2.0
    """Largest lambda * dt for which the method is stable on a velocity decay v' = -lambda v
    (linear drag): 2 for a step that updates v from the force at the step's start (the Euler
    methods), more for methods that re-evaluate the force within a step."""
    adaptive: ClassVar[bool] = False
    """True if a step divides itself into substeps sized to a tolerance: then no frame dt is
    unstable, and ``stable_omega_dt`` (one substep's limit) is for information only."""
    needs_start_forces: ClassVar[bool] = True
    """False if ``step`` never reads the forces at the step's start: the world then skips the
    force stage, and the ``Force`` accumulators hold whatever the method's stages leave there."""
    summary: ClassVar[str] = ""

    def __init__(self, count: int) -> None:
        """Allocate scratch arrays for ``count`` particles (called again after each rebuild)."""

    def describe(self) -> str:
        return self.summary

    def load_kernels(self) -> None:
        """Load the kernels of both ways of running row halves (see :mod:`motes.ecs.parallel`), so
        that the governor's first switch does not load one inside a step. Default: nothing."""

    def forces_at_start(self, columns: Columns, forces: ForceEvaluator) -> bool:
        """Write the forces at the current state into ``columns.force`` if already known.

        An integrator whose last evaluation was at exactly the state the next step starts from
        (velocity Verlet's end-of-step forces) returns True after writing them, and the world
        skips that step's force stage. It must only do so when the values are identical to what
        the force stage would give. Default: False.
        """
        return False

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int] | None:
        """Advance ``columns.state`` by ``dt`` s in place.

        May return what it saw of the new state while writing it: (row, 0) for the first
        position, (row, 1) for the first velocity that is non-finite or beyond float32, or
        (-1, -1) for none; the blow-up guard then need not scan the state again. None: not checked.
        """
        raise NotImplementedError


class BuiltSystem:
    """What a post-step system and a constraint share: like a force model, each declares in
    ``wanted`` whether a world needs it and is built from the world."""

    name: ClassVar[str]
    stage: ClassVar[Stage]
    order: ClassVar[int] = 0
    keeps_finite: ClassVar[bool] = False
    """True if the system cannot turn a finite state into a non-finite or larger one."""

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        raise NotImplementedError

    def __init__(self, world: WorldView) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name


class PostStep(BuiltSystem):
    """A system of the integrate stage that runs after the integrator (damping, for one).

    ``advance`` changes the columns after the integrator's step of ``dt`` seconds.
    """

    stage: ClassVar[Stage] = Stage.INTEGRATE
    order: ClassVar[int] = 1

    def advance(self, columns: Columns, dt: float, forces: ForceEvaluator) -> None:
        raise NotImplementedError


class Constraint(BuiltSystem):
    """A system of the ``constrain`` stage: it projects the state after the integrate stage.

    ``constrain(columns, start, dt)`` changes ``columns.state`` in place; ``start`` is the state
    the step began from (positions m and velocities m/s, float64 (N, 3), copies the system may
    read but not keep).
    """

    stage: ClassVar[Stage] = Stage.CONSTRAIN

    def constrain(self, columns: Columns, start: State, dt: float) -> None:
        raise NotImplementedError
