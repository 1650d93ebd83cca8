"""A world's tolerance for its adaptive integrator (dopri5), held across model rebuilds.

A world makes a new integrator instance at every rebuild of its model (a component added, a
system added, the integrator renamed), and an instance starts with its class's default
tolerance. This post-step system, added to the world once, sets the tolerance on each new
instance from its ``rebuild`` hook; its step does nothing. A scene's ``[world] tolerance`` and
``motes run --tolerance`` add it (see :func:`motes.scene.build.build_world`).
"""

from __future__ import annotations

from typing import ClassVar

from motes.ecs.columns import Columns
from motes.ecs.contracts import ForceEvaluator, WorldView
from motes.ecs.schedule import Stage


class AdaptiveTolerance:
    """Sets ``tolerance`` (m and m/s, atol = rtol) on the world's integrator when it is adaptive."""

    name = "adaptive-tolerance"
    stage = Stage.INTEGRATE
    order = 100  # after damping; the order is immaterial, as the step does nothing
    keeps_finite: ClassVar[bool] = True

    def __init__(self, tolerance: float) -> None:
        if not tolerance > 0.0:
            raise ValueError(f"tolerance must be > 0, not {tolerance!r}")
        self.tolerance = float(tolerance)

    def rebuild(self, world: WorldView) -> None:
        integrator = world.active_integrator()
        if integrator.adaptive:
            integrator.tolerance = self.tolerance  # type: ignore[attr-defined]

    def advance(self, columns: Columns, dt: float, forces: ForceEvaluator) -> None:
        """Nothing: the tolerance is set at rebuild time."""

    def describe(self) -> str:
        return f"holds the adaptive integrator's tolerance at {self.tolerance:g}"
