"""What a force model and an integrator are, and the registries that name them.

``systems/`` registers the built-in ones when it is imported; the world looks them up here by
name, so the core of ``ecs/`` never imports ``systems/``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from ecs.governor import ThreadGovernor
from ecs.halves import PARALLEL_MIN_PARTICLES, copy_halves, threads_pay, zero_halves
from ecs.schedule import Stage

if TYPE_CHECKING:
    from ecs.storage import Columns, State
    from ecs.world import World


class ForceModel:
    """A force law: built from a world's components, evaluated on any state.

    Subclasses set ``name`` and ``requires`` (component types whose presence activates the model),
    build their parameter arrays in ``__init__`` and add forces in ``accumulate``. A model reads
    only the state it is given, never the world's, so integrators can evaluate it anywhere.
    """

    name: ClassVar[str]
    stage: ClassVar[Stage] = Stage.FORCE
    order: ClassVar[int] = 0
    velocity_dependent: ClassVar[bool] = False

    @classmethod
    def wanted(cls, world: World) -> bool:
        """True when ``world`` has what this model acts on (else it is left out of the schedule)."""
        raise NotImplementedError

    def __init__(self, world: World) -> None:
        raise NotImplementedError

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        """Add this model's force (N) at ``position`` (m) and ``velocity`` (m/s) into ``force``.

        All three are float64 arrays of shape (N, 3), rows in entity-id order.
        """
        raise NotImplementedError

    def potential_energy(self, position: np.ndarray) -> float:
        """Potential energy (J) at ``position``; 0 for non-conservative models."""
        return 0.0

    def describe(self) -> str:
        """A short phrase for ``--explain``: what the model acts on."""
        return self.name

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        """Add (df/dx) dx, the force change (N) for a position change ``dx`` (m), into ``out``.

        Only models with ``has_differential`` provide it; implicit integrators treat the others
        explicitly. All arrays float64 (N, 3).
        """
        raise NotImplementedError

    has_differential: ClassVar[bool] = False

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        """Per-particle Gershgorin row sums of M^-1/2 (-df/dx) M^-1/2, (rad/s)^2, shape (N,).

        Their maximum over particles, summed over models, bounds omega_max^2 from above: the
        basis of ``motes check``. None for models without a stiffness (gravity, drag).
        """
        return None

    def stiffest(self) -> tuple[float, str] | None:
        """The highest angular frequency (rad/s) this model can drive, and what drives it.

        Used to predict the largest stable dt and to explain a blow-up; None if not oscillatory.
        """
        return None


class Forces:
    """The clear and force stages as a function of any state: what integrators call.

    ``forces(state, out)`` clears ``out`` (float64 (N, 3), N) and sums every active model at
    ``state``. ``evaluations`` counts calls, the force stage's own included.
    """

    def __init__(
        self,
        clear_systems: list[Any],
        models: list[Any],
        count: int,
        governor: ThreadGovernor | None = None,
    ) -> None:
        self.clear_systems = clear_systems
        self.all_models = models
        # Models whose force never changes (uniform gravity) are summed once, at build, into
        # ``base``; the clear stage then starts from it instead of zero: one pass over the
        # accumulator instead of two, the whole cost of a step for free particles.
        constant = [m for m in models if getattr(m, "constant_force", None) is not None]
        self.models = [m for m in models if getattr(m, "constant_force", None) is None]
        self.base = None
        for model in constant:
            self.base = (
                model.constant_force.copy()
                if self.base is None
                else self.base + model.constant_force
            )
        only_zeroing = all(getattr(s, "zeroes_forces", False) for s in clear_systems)
        self.start_from_base = self.base is not None and only_zeroing
        split = count >= PARALLEL_MIN_PARTICLES or any(
            getattr(m, "row_halves", False) for m in models
        )
        self.row_halves = split and threads_pay()
        """Whether the per-row passes of a step may run in halves on two threads (see
        :mod:`ecs.halves`); then ``governor`` chooses, window by window, whether they do. A
        world hands its governor on from one rebuild to the next, so what it learnt and a pin
        last."""
        self.governor = (governor or ThreadGovernor()) if self.row_halves else None
        for model in models:
            if getattr(model, "row_halves", False):
                model.governor = self.governor
        self.only_zeroing = only_zeroing
        self.evaluations = 0

    def __call__(self, state: State, out: np.ndarray) -> None:
        self.evaluations += 1
        self.clear(out)
        for model in self.models:
            model.accumulate(state.position, state.velocity, out)

    @property
    def threads(self) -> bool:
        """Whether this step runs the row halves on two threads; integrators read it to choose
        their update loop. Either way gives the same bits."""
        return self.governor is not None and self.governor.threads

    def clear(self, out: np.ndarray) -> None:
        """The clear stage: ``out`` = the constant forces (zero without any)."""
        threads = self.threads
        if self.start_from_base:
            if threads:
                copy_halves(self.base, out)
            else:
                np.copyto(out, self.base)
            return
        if threads and self.only_zeroing:
            zero_halves(out)
        else:
            for system in self.clear_systems:
                system.clear(out)
        if self.base is not None:
            out += self.base

    def add_differential(self, state: State, dx: np.ndarray, out: np.ndarray) -> None:
        """Add (df/dx) dx of every model that has a differential into ``out``."""
        for model in self.models:
            if getattr(model, "has_differential", False):
                model.add_differential(state.position, dx, out)

    @property
    def velocity_dependent(self) -> bool:
        """Whether some active model's force depends on velocity."""
        return any(getattr(m, "velocity_dependent", False) for m in self.all_models)


class Integrator:
    """A time-stepping method: advances a world's columns by ``dt`` in place.

    ``step`` receives the columns, whose ``force`` already holds the forces at the current state
    (the force stage ran), and ``forces``, which evaluates forces at any other state.
    ``evaluations_per_step`` counts force-stage evaluations, that one included.
    """

    name: ClassVar[str]
    stage: ClassVar[Stage] = Stage.INTEGRATE
    order: ClassVar[int] = 0
    evaluations_per_step: ClassVar[int] = 1
    stable_omega_dt: ClassVar[float] = 2.0
    """Largest omega * dt for which the method is stable on an undamped oscillator."""
    summary: ClassVar[str] = ""

    def __init__(self, count: int) -> None:
        """Allocate scratch arrays for ``count`` particles (called again after each rebuild)."""

    def describe(self) -> str:
        return self.summary

    def prime(self) -> None:
        """Load the kernels of both ways of running row halves (see :mod:`ecs.halves`), so that
        the governor's first switch does not load one inside a step. Default: nothing."""

    def forces_at_start(self, columns: Columns, forces: Forces) -> bool:
        """Write the forces at the current state into ``columns.force`` if already known.

        An integrator whose last evaluation was at exactly the state the next step starts from
        (velocity Verlet's end-of-step forces) returns True after writing them, and the world
        skips that step's force stage. It must only do so when the values are identical to what
        the force stage would give. Default: False.
        """
        return False

    def step(self, columns: Columns, dt: float, forces: Forces) -> tuple[int, int] | None:
        """Advance ``columns.state`` by ``dt`` s in place.

        May return what it saw of the new state while writing it: (row, 0) for the first
        position, (row, 1) for the first velocity that is non-finite or beyond float32, or
        (-1, -1) for none; the blow-up guard then need not scan the state again. None: not checked.
        """
        raise NotImplementedError


class PostStep:
    """A system of the integrate stage that runs after the integrator (damping, for one).

    Like a force model it declares ``wanted`` and is built from the world; ``advance`` changes the
    columns after the integrator's step of ``dt`` seconds.
    """

    name: ClassVar[str]
    stage: ClassVar[Stage] = Stage.INTEGRATE
    order: ClassVar[int] = 1
    keeps_finite: ClassVar[bool] = False
    """True if the system cannot turn a finite state into a non-finite or larger one."""

    @classmethod
    def wanted(cls, world: World) -> bool:
        raise NotImplementedError

    def __init__(self, world: World) -> None:
        raise NotImplementedError

    def advance(self, columns: Columns, dt: float, forces: Forces) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name


AutoSystem = type[ForceModel] | type[PostStep]

SYSTEMS: dict[str, AutoSystem] = {}
"""Systems a world schedules by itself when ``wanted`` says its components are present."""

INTEGRATORS: dict[str, type[Integrator]] = {}

S = TypeVar("S", bound=AutoSystem)
I = TypeVar("I", bound=type[Integrator])  # noqa: E741


def register_system(cls: S) -> S:
    """Class decorator: every world schedules ``cls`` when ``cls.wanted(world)`` is true."""
    SYSTEMS[cls.name] = cls
    return cls


def register_integrator(cls: I) -> I:
    """Class decorator: make an integrator selectable by ``cls.name``."""
    INTEGRATORS[cls.name] = cls
    return cls


def integrator_class(name: str) -> type[Integrator]:
    """The integrator registered as ``name``; ``ValueError`` listing the known ones otherwise."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        known = ", ".join(sorted(INTEGRATORS))
        raise ValueError(f"unknown integrator {name!r} (known: {known})") from None
