"""Emitters: entities that spawn particles ("sparks") at a rate, and the bursts they leave.

After Cyclone's fireworks demo: an :class:`Emitter` spawns ``rate`` particles a second at its
position, in a cone around its direction; each lives ``lifetime`` seconds; with a
:class:`Payload`, a spark that expires bursts into ``count`` children. Each spark carries a
:class:`Spark` saying which emitter made it and in which generation (0: a spark, 1: a child),
which is all a restart needs to make it again.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from motes.components.base import Field, Parameters
from motes.components.fields import FLOAT32_MAX, UNIT_TOLERANCE
from motes.components.fields import direction as _direction
from motes.components.particle import MIN_MASS

SPEED = Field(np.float64, shape=(2,), unit="m/s", minimum=0.0, ordered=True)
"""A (min, max) speed range, m/s (one number: min = max)."""
LIFETIME = Field(np.float64, unit="s", positive=True)
SPARK_MASS = Field(np.float64, unit="kg", positive=True, minimum=MIN_MASS, note="1/m finite")
"""A spark's mass, kg: a particle's (:class:`~motes.components.Mass`), but never immovable."""


class Payload(Parameters):
    """A burst when a spark expires: ``count`` (>= 1) children where the spark was, each with the
    spark's velocity plus ``speed`` (m/s, (min, max), uniform) times a direction uniform on the
    sphere, living ``lifetime`` s, of ``mass`` kg."""

    FIELDS: ClassVar[dict[str, Field]] = {
        "count": Field(np.int64, minimum=1),
        "speed": SPEED,
        "lifetime": LIFETIME,
        "mass": SPARK_MASS,
    }
    __slots__ = ()
    count: int
    speed: np.ndarray
    lifetime: float
    mass: float

    def __init__(self, count: int, speed: Any, lifetime: float, mass: float) -> None:
        self._init(count=count, speed=speed, lifetime=lifetime, mass=mass)


class Emitter(Parameters):
    """Spawns ``rate`` particles a second (>= 0) at ``position`` (m), with speeds uniform in
    ``speed`` = (min, max) m/s and directions uniform over the spherical cap of half-angle
    ``spread`` (rad, in [0, pi]) around ``direction`` (any non-zero vector, normalised). Each
    spark has ``mass`` kg, lives ``lifetime`` s, and has ``drag`` (k1, k2) when given.

    From the first step on, a step ending at time t spawns floor(rate t) - floor(rate (t - dt))
    sparks, with age 0. Randomness comes from a counter-based generator keyed by (``seed``, the
    emitter's entity id) and counted by the step, so a run is reproducible bit for bit and a
    restart from any recorded frame equals the unbroken run. An emitter is an entity, not a
    particle.
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "position": Field(np.float64, shape=(3,), unit="m", within=FLOAT32_MAX),
        "direction": Field(np.float64, shape=(3,), default=(0.0, 0.0, 1.0)),
        "rate": Field(np.float64, unit="1/s", minimum=0.0),
        "speed": SPEED,
        "spread": Field(np.float64, unit="rad", minimum=0.0, maximum=math.pi, maximum_name="pi"),
        "lifetime": LIFETIME,
        "mass": SPARK_MASS,
        "drag": Field(np.float64, shape=(2,), default=(0.0, 0.0), minimum=0.0),
        "seed": Field(np.int64, default=0, minimum=0),
    }
    __slots__ = ("payload",)
    position: np.ndarray
    direction: np.ndarray
    rate: float
    speed: np.ndarray
    spread: float
    lifetime: float
    mass: float
    drag: np.ndarray
    seed: int

    def __init__(
        self,
        position: Any,
        rate: float,
        speed: Any,
        spread: float,
        lifetime: float,
        mass: float,
        direction: Any = (0.0, 0.0, 1.0),
        drag: Any = None,
        seed: int = 0,
        payload: Payload | None = None,
    ) -> None:
        aim = _direction(direction, "Emitter.direction")
        norm = float(np.linalg.norm(aim))
        if abs(norm - 1.0) <= UNIT_TOLERANCE:
            norm = 1.0  # a unit vector is kept as given: written out and read back, same bits
        self._init(
            position=position,
            direction=aim / norm,
            rate=rate,
            speed=speed,
            spread=spread,
            lifetime=lifetime,
            mass=mass,
            drag=(0.0, 0.0) if drag is None else drag,
            seed=seed,
        )
        self.payload = payload


class Spark(Parameters):
    """Where a particle came from: the ``emitter`` entity that spawned it and its
    ``generation`` (0: a spark of the emitter, 1: a child of a payload burst)."""

    FIELDS: ClassVar[dict[str, Field]] = {
        "emitter": Field(np.int64),
        "generation": Field(np.int64, default=0),
    }
    __slots__ = ()
    emitter: int
    generation: int

    def __init__(self, emitter: int, generation: int = 0) -> None:
        self._init(emitter=emitter, generation=generation)
