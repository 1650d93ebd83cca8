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

from motes.components.base import Field, Parameters


class Radius(Parameters):
    """The radius of a particle's sphere, m (>= 0). Spheres (radius > 0) collide with each other
    and with planes; a particle without one, or with 0, is a point: it meets planes (and rods and
    cables hold it), not spheres or other points."""

    FIELDS: ClassVar[dict[str, Field]] = {"metres": Field(np.float64, unit="m", minimum=0.0)}
    __slots__ = ()

    def __init__(self, metres: float) -> None:
        self._init(metres=metres)


def _fraction(value: float, what: str) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{what}: must be in [0, 1], got {value}")
    return value


def _friction(value: float, what: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{what}: must be finite and >= 0, got {value}")
    return value


def _point(value: Any, what: str) -> tuple[float, float, float]:
    array = np.array(value, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{what}: must be 3 finite numbers, got {value!r}")
    x, y, z = (float(c) for c in array)
    return (x, y, z)


@dataclass(frozen=True)
class Plane:
    """The half-space n . x >= offset that particles are kept in; an entity of its own.

    ``normal`` (3,) any non-zero length, normalised here; ``offset`` m along the unit normal, so
    a particle of radius r rests at n . x = offset + r. ``restitution`` in [0, 1] and Coulomb
    ``friction`` mu >= 0 of the contacts with it.
    """

    normal: tuple[float, float, float]
    offset: float = 0.0
    restitution: float = 0.0
    friction: float = 0.0

    def __post_init__(self) -> None:
        normal = np.array(_point(self.normal, "plane normal"))
        length = float(np.sqrt(normal @ normal))
        if not length > 0.0:
            raise ValueError(f"plane normal: must be non-zero, got {list(self.normal)}")
        x, y, z = (float(c) for c in normal / length)
        object.__setattr__(self, "normal", (x, y, z))
        offset = float(self.offset)
        if not math.isfinite(offset):
            raise ValueError(f"plane offset: must be finite, got {offset}")
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "restitution", _fraction(self.restitution, "plane restitution"))
        object.__setattr__(self, "friction", _friction(self.friction, "plane friction"))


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
        if (self.b is None) == (self.point is None):
            raise ValueError(f"{self.kind}: give exactly one of b and point")
        object.__setattr__(self, "a", int(self.a))
        if self.b is not None:
            object.__setattr__(self, "b", int(self.b))
            if self.b == self.a:
                raise ValueError(f"{self.kind}: joins particle {self.a} to itself")
        else:
            object.__setattr__(self, "point", _point(self.point, f"{self.kind} point"))
        length = float(self.length)
        if not (math.isfinite(length) and length > 0.0):
            raise ValueError(f"{self.kind} length: must be finite and > 0 m, got {length}")
        object.__setattr__(self, "length", length)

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
        object.__setattr__(self, "restitution", _fraction(self.restitution, "cable restitution"))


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
            threshold = float(threshold)
            if not (math.isfinite(threshold) and threshold >= 0.0):
                raise ValueError(f"restitution_threshold: must be finite and >= 0, got {threshold}")
            object.__setattr__(self, "restitution_threshold", threshold)
        iterations = self.iterations
        if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
            raise ValueError(f"iterations: must be an integer >= 1, got {iterations}")
        object.__setattr__(self, "iterations", int(iterations))

    def threshold(self, dt: float, gravity_norm: float) -> float:
        """The restitution threshold in force for a step of ``dt`` s under |g| (m/s^2), m/s."""
        if self.restitution_threshold is not None:
            return self.restitution_threshold
        return 2.0 * float(gravity_norm) * float(dt)


CONSTRAINT_TYPES = (Plane, Rod, Cable)
"""The components that make an entity a constraint (the world rewires when one comes or goes)."""
