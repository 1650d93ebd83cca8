"""Buoyancy: a particle floating in a liquid whose surface is the plane z = liquid_height."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from motes.components.base import Field, Parameters
from motes.components.fields import FLOAT32_MAX

MAX_VOLUME = 4.0 / 3.0 * math.pi * FLOAT32_MAX**3
"""The largest buoy volume, m^3 (1.6e116), whose sphere a recording's float32 radius can draw."""


class Buoyancy(Parameters):
    """Archimedes' force on a particle of ``volume`` (m^3, >= 0, at most :data:`MAX_VOLUME`)
    and half-height ``max_depth`` (m, > 0).

    The liquid fills z < ``liquid_height`` (m) with ``liquid_density`` (kg/m^3). The submerged
    fraction q goes linearly from 0 (z >= h + s) to 1 (z <= h - s), and the force is
    (0, 0, rho V g q) with g = |gravity| of the world: buoyancy is the liquid's weight, so a world
    without gravity has none.
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "volume": Field(np.float64, unit="m^3", minimum=0.0, within=MAX_VOLUME),
        "max_depth": Field(np.float64, unit="m", positive=True),
        "liquid_height": Field(np.float64, unit="m", default=0.0, within=FLOAT32_MAX),
        "liquid_density": Field(np.float64, unit="kg/m^3", default=1000.0, minimum=0.0),
    }
    __slots__ = ()
    volume: float
    max_depth: float
    liquid_height: float
    liquid_density: float

    def __init__(
        self,
        volume: float,
        max_depth: float,
        liquid_height: float = 0.0,
        liquid_density: float = 1000.0,
    ) -> None:
        self._init(
            volume=volume,
            max_depth=max_depth,
            liquid_height=liquid_height,
            liquid_density=liquid_density,
        )
