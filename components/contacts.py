"""Contacts and hard constraints: a particle's radius, planes, rods, cables and the world's
contact settings.

``Radius`` is a per-particle parameter (a table column, like ``Drag``). Planes, rods and cables
are entities of their own whose components live in the world's esper world; they are immutable
values: to change one, give its entity a new one (``world.add_component``). The solver that
enforces them is the ``constrain`` stage (:mod:`motes.systems.constraints`); docs/physics.md
describes the method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from motes.components.base import Field, FieldError, Parameters
from motes.components.fields import FLOAT32_MAX, UNIT_TOLERANCE, direction


class Radius(Parameters):
    """The radius of a particle's sphere, m (>= 0, within float32). Spheres (radius > 0) collide
    with each other and with planes; a particle without one, or with 0, is a point: it meets
    planes (and rods and cables hold it), not spheres or other points."""

    FIELDS: ClassVar[dict[str, Field]] = {
        "metres": Field(np.float64, unit="m", minimum=0.0, within=FLOAT32_MAX)
    }
    __slots__ = ()

    def __init__(self, metres: float) -> None:
        self._init(metres=metres)


FRACTION = Field(np.float64, minimum=0.0, maximum=1.0)
"""A restitution: the fraction of the approach speed a contact gives back, in [0, 1]."""
FRICTION = Field(np.float64, minimum=0.0)
"""A Coulomb friction coefficient mu, >= 0."""
POINT = Field(np.float64, shape=(3,), unit="m", within=FLOAT32_MAX)
"""A fixed point in space (a rod's or cable's), m, within float32 (what a recording draws)."""
OFFSET = Field(np.float64, unit="m", within=FLOAT32_MAX)
"""A plane's offset along its unit normal, m."""
LENGTH = Field(np.float64, unit="m", positive=True)
"""A rod's or cable's length, m, > 0."""
THRESHOLD = Field(np.float64, unit="m/s", minimum=0.0)
"""The restitution threshold, m/s, >= 0."""
ITERATIONS = Field(np.int64, minimum=1)
"""Gauss-Seidel sweeps per step, >= 1."""


def _fraction(value: float, what: str) -> float:
    return float(FRACTION.one(value, what))


def _friction(value: float, what: str) -> float:
    return float(FRICTION.one(value, what))


def _point(value: Any, what: str) -> tuple[float, float, float]:
    x, y, z = POINT.one(value, what).tolist()
    return (x, y, z)


def joins_itself(end: str) -> str:
    """Why a spring, rod or cable whose ends are both ``end`` is refused."""
    return f"joins {end} to itself"


def does_nothing(kind: str, to_point: bool) -> str:
    """Why a rod or cable (``kind``) between immovable ends is refused."""
    what = "an immovable particle to a fixed point" if to_point else "two immovable particles"
    return f"the {kind} joins {what}: it can do nothing"


@dataclass(frozen=True)
class Plane:
    """The half-space n . x >= offset that particles are kept in; an entity of its own.

    ``normal`` (3,) any non-zero length, normalised here (one of unit length kept as given, so
    a scene written and read back keeps its bits); ``offset`` m along the unit normal, so
    a particle of radius r rests at n . x = offset + r. ``restitution`` in [0, 1] and Coulomb
    ``friction`` mu >= 0 of the contacts with it.
    """

    normal: tuple[float, float, float]
    offset: float = 0.0
    restitution: float = 0.0
    friction: float = 0.0

    def __post_init__(self) -> None:
        normal = direction(self.normal, "Plane.normal")
        length = float(np.sqrt(normal @ normal))
        if abs(length - 1.0) <= UNIT_TOLERANCE:
            length = 1.0  # a unit normal is kept as given: written out and read back, same bits
        x, y, z = (float(c) for c in normal / length)
        object.__setattr__(self, "normal", (x, y, z))
        object.__setattr__(self, "offset", float(OFFSET.one(self.offset, "Plane.offset")))
        object.__setattr__(self, "restitution", _fraction(self.restitution, "Plane.restitution"))
        object.__setattr__(self, "friction", _friction(self.friction, "Plane.friction"))


@dataclass(frozen=True)
class _Bond:
    """A link from particle ``a`` to particle ``b`` or to the fixed ``point`` (m), ``length`` m.

    Exactly one of ``b`` and ``point`` is given. ``a`` and ``b`` are particle entity ids; the
    world checks that they exist when the bond is spawned, and despawning either end despawns
    the bond.
    """

    a: int
    b: int | None = None
    point: tuple[float, float, float] | None = None
    length: float = field(default=math.nan)
    kind: ClassVar[str] = "bond"

    def __post_init__(self) -> None:
        name = type(self).__name__
        if (self.b is None) == (self.point is None):
            raise FieldError(f"{name}.b", "give exactly one of b and point")
        object.__setattr__(self, "a", int(self.a))
        if self.b is not None:
            object.__setattr__(self, "b", int(self.b))
            if self.b == self.a:
                raise FieldError(f"{name}.b", joins_itself(f"particle {self.a}"))
        else:
            object.__setattr__(self, "point", _point(self.point, f"{name}.point"))
        object.__setattr__(self, "length", float(LENGTH.one(self.length, f"{name}.length")))

    def ends(self) -> tuple[int, ...]:
        """The particle entities it joins."""
        return (self.a,) if self.b is None else (self.a, self.b)


@dataclass(frozen=True)
class Rod(_Bond):
    """A fixed distance ``length`` (m, > 0) between particles ``a`` and ``b``, or between ``a``
    and the fixed ``point``: Cyclone's rod, solved as a hard constraint (SHAKE/RATTLE)."""

    kind: ClassVar[str] = "rod"


@dataclass(frozen=True)
class Cable(_Bond):
    """A maximum distance ``length`` (m, > 0) between ``a`` and ``b`` or ``point``: slack below
    it (it does nothing), taut at it; it rebounds with ``restitution`` (in [0, 1]) when it goes
    taut faster than the restitution threshold."""

    restitution: float = 0.0
    kind: ClassVar[str] = "cable"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "restitution", _fraction(self.restitution, "Cable.restitution"))


@dataclass(frozen=True)
class ContactSettings:
    """The world's particle-particle contact parameters (``world.contacts``; ``[contacts]``).

    ``restitution`` in [0, 1] and Coulomb ``friction`` mu >= 0 of contacts between spheres
    (planes and cables carry their own). ``restitution_threshold`` m/s >= 0: an approach at or
    below it rebounds with 0 (resting contacts do not jitter); None means 2 |g| dt, the speed
    gravity adds in two steps. It is world-wide: planes and cables use it too. ``iterations``:
    Gauss-Seidel sweeps per step (>= 1) of the whole solver (rods, cables, pairs, planes).
    """

    restitution: float = 0.0
    friction: float = 0.0
    restitution_threshold: float | None = None
    iterations: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "restitution", _fraction(self.restitution, "restitution"))
        object.__setattr__(self, "friction", _friction(self.friction, "friction"))
        threshold = self.restitution_threshold
        if threshold is not None:
            threshold = float(THRESHOLD.one(threshold, "restitution_threshold"))
            object.__setattr__(self, "restitution_threshold", threshold)
        object.__setattr__(self, "iterations", int(ITERATIONS.one(self.iterations, "iterations")))

    def threshold(self, dt: float, gravity_norm: float) -> float:
        """The restitution threshold in force for a step of ``dt`` s under |g| (m/s^2), m/s."""
        if self.restitution_threshold is not None:
            return self.restitution_threshold
        return 2.0 * float(gravity_norm) * float(dt)


CONSTRAINT_TYPES = (Plane, Rod, Cable)
"""The components that make an entity a constraint (the world rewires when one comes or goes)."""
