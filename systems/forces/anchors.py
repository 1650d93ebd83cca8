"""Anchored springs: f = -k (L - l) u from a particle to a fixed point, d = p - point.

As for free springs, a compressed anchor pushes, a bungee only pulls, and a particle exactly on
its anchor (L = 0) feels no force rather than NaN.

The differential is the spring's (see :mod:`motes.systems.forces.hooke`), particle block only:
df/dp = -k [u u^T + max(0, 1 - l / L) (I - u u^T)], clamped so it is negative semi-definite.
"""

from __future__ import annotations

import numpy as np

from motes.components import Anchor
from motes.ecs.contracts import Segments
from motes.ecs.registry import register_system
from motes.systems.forces.base import PerParticleModel
from motes.systems.forces.hooke import (
    accumulate_anchors,
    anchor_energy,
    differential_anchors,
)


@register_system
class Anchors(PerParticleModel):
    """All :class:`~motes.components.Anchor` components of a world."""

    name = "anchors"
    component = Anchor
    has_differential = True

    def _arrays(self) -> tuple[np.ndarray, ...]:
        """The table's views as the kernels take them (``anchors``: :mod:`~.hooke`)."""
        t = self.table
        return (
            t.rows,
            t.field("point"),
            t.field("stiffness"),
            t.field("rest_length"),
            t.field("bungee"),
        )

    def segments(self) -> Segments:
        t = self.table
        return Segments(t.rows, None, t.field("point"), t.field("rest_length"))

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        accumulate_anchors(position, self._arrays(), force)

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        differential_anchors(position, self._arrays(), dx, out)

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        # An anchor adds only a diagonal block of norm k: omega^2 = k w for a lone anchor.
        rows, stiffness = self.table.rows, self.table.field("stiffness")
        return np.bincount(rows, stiffness * inverse_mass[rows], minlength=inverse_mass.shape[0])

    def potential_energy(self, position: np.ndarray) -> float:
        return float(anchor_energy(position, self._arrays()))

    def stiffest(self) -> tuple[float, str] | None:
        rows, stiffness = self.table.rows, self.table.field("stiffness")
        omega = np.sqrt(stiffness * self.world.built_columns.inverse_mass[rows])
        s = int(np.argmax(omega))
        label = self.world.label(int(self.table.entities[s]))
        return float(omega[s]), f"the anchor of {label} (k = {stiffness[s]:g} N/m)"

    def describe(self) -> str:
        return f"{self.table.count} anchored springs"
