"""Buoyancy: a particle floating in a liquid whose surface is the plane z = liquid_height."""

from __future__ import annotations

from motes.components.base import Parameters


class Buoyancy(Parameters):
    """Archimedes' force on a particle of ``volume`` (m^3) and half-height ``max_depth`` (m, > 0).

    The liquid fills z < ``liquid_height`` (m) with ``liquid_density`` (kg/m^3). The submerged
    fraction q goes linearly from 0 (z >= h + s) to 1 (z <= h - s), and the force is
    (0, 0, rho V g q) with g = |gravity| of the world: buoyancy is the liquid's weight, so a world
    without gravity has none.
    """

    def __init__(
        self,
        volume: float,
        max_depth: float,
        liquid_height: float = 0.0,
        liquid_density: float = 1000.0,
    ) -> None:
        self.volume = float(volume)
        self.max_depth = float(max_depth)
        self.liquid_height = float(liquid_height)
        self.liquid_density = float(liquid_density)
