"""Components of a particle: its state (position, velocity) and parameters (mass, damping...)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from motes.components.base import Field, FieldError, Parameters, StateVector
from motes.components.fields import FLOAT32_MAX

MIN_MASS = 1.0 / float(np.finfo(np.float64).max)
"""The smallest finite mass, kg (5.6e-309): below it 1 / m overflows float64."""


class Position(StateVector):
    """Position of a particle: ``value`` is float64, shape (3,), metres, z up, each coordinate
    within float32 (what a recording holds)."""

    __slots__ = ()
    FIELD: ClassVar[Field] = Field(np.float64, shape=(3,), unit="m", within=FLOAT32_MAX)


class Velocity(StateVector):
    """Velocity of a particle: ``value`` is float64, shape (3,), m/s, each component within
    float32 (what a recording holds)."""

    __slots__ = ()
    FIELD: ClassVar[Field] = Field(np.float64, (3,), "m/s", default=0.0, within=FLOAT32_MAX)


class Force(StateVector):
    """The force accumulator of a particle: ``value`` is float64, shape (3,), newtons.

    The world gives every particle one. The clear stage zeroes it and the force stage sums every
    active force model into it, at the state the step starts from; integrators that need forces at
    other states (Verlet, RK4) evaluate them into scratch arrays, not into this one. An integrator
    that never uses the start forces (``pefrl``) skips the force stage and leaves here the forces
    of its last stage.
    """

    __slots__ = ()
    FIELD: ClassVar[Field] = Field(np.float64, shape=(3,), unit="N")


class Mass(Parameters):
    """Mass in kg: finite and at least :data:`MIN_MASS`, or ``math.inf`` for an immovable
    particle.

    The world stores inverse mass (1/kg); an infinite mass has inverse mass 0, so no force moves
    it. Every particle has one.
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "kg": Field(
            np.float64, unit="kg", positive=True, allow_inf=True, minimum=MIN_MASS,
            note="1/m finite",
        )
    }  # fmt: skip
    __slots__ = ()
    kg: float

    def __init__(self, kg: float) -> None:
        self._init(kg=kg)


class Damping(Parameters):
    """Cyclone-style damping: the fraction of velocity kept over one second, in (0, 1]
    (dimensionless: a ratio of speeds, not a rate).

    After each step the velocity is scaled by ``keep_per_second ** dt`` (1 means no damping).
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "keep_per_second": Field(np.float64, unit="", positive=True, maximum=1.0)
    }
    __slots__ = ()
    keep_per_second: float

    def __init__(self, keep_per_second: float) -> None:
        self._init(keep_per_second=keep_per_second)


class Drag(Parameters):
    """Aerodynamic drag f = -(k1 |v| + k2 |v|^2) v/|v|.

    ``k1`` in N s/m (linear, Stokes), ``k2`` in N s^2/m^2 (quadratic, Newton).
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "k1": Field(np.float64, unit="N s/m", default=0.0, minimum=0.0),
        "k2": Field(np.float64, unit="N s^2/m^2", default=0.0, minimum=0.0),
    }
    __slots__ = ()
    k1: float
    k2: float

    def __init__(self, k1: float = 0.0, k2: float = 0.0) -> None:
        self._init(k1=k1, k2=k2)


class Gravitating(Parameters):
    """Marker: the particle takes part in pairwise (Newtonian) gravity with other marked ones;
    it must be movable (:func:`check_gravitating`)."""

    FIELDS: ClassVar[dict[str, Field]] = {}
    __slots__ = ()

    def __init__(self) -> None:
        self._init()


IMMOVABLE_GRAVITATING = "an immovable (inf mass) particle cannot gravitate"


def check_gravitating(masses_kg: np.ndarray, gravitating: np.ndarray, what: str) -> None:
    """``FieldError`` naming ``what[i]`` (or ``what`` for one particle) for the first particle
    marked ``gravitating`` (bool (N,)) whose mass (kg (N,)) is inf: its pull would be
    infinite."""
    bad = np.flatnonzero(gravitating & np.isinf(masses_kg))
    if bad.size:
        where = what if masses_kg.shape[0] == 1 else f"{what}[{int(bad[0])}]"
        raise FieldError(where, IMMOVABLE_GRAVITATING)


class Lifetime(Parameters):
    """The particle is despawned at the end of the first step after which its age is at least
    ``seconds`` (s, > 0); its age counts from 0 at the end of the step that spawned it."""

    FIELDS: ClassVar[dict[str, Field]] = {"seconds": Field(np.float64, unit="s", positive=True)}
    __slots__ = ()
    seconds: float

    def __init__(self, seconds: float) -> None:
        self._init(seconds=seconds)


class Name:
    """A human name for an entity (scene files give every particle one); used in messages."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = str(text)

    def __repr__(self) -> str:
        return f"Name({self.text!r})"
