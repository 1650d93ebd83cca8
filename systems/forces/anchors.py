"""Anchored springs: f = -k (L - l) u from a particle to a fixed point, d = p - point.

As for free springs, a compressed anchor pushes, a bungee only pulls, and a particle exactly on
its anchor (L = 0) feels no force rather than NaN.

The differential is the spring's (see :mod:`motes.systems.forces.links`), particle block only:
df/dp = -k [u u^T + max(0, 1 - l / L) (I - u u^T)], clamped so it is negative semi-definite.
"""

from __future__ import annotations

import numpy as np

from motes.components import Anchor
from motes.ecs.contracts import Links, WorldView
from motes.ecs.registry import register_system
from motes.systems.forces.base import PerParticleModel, require_non_negative
from motes.systems.forces.links import (
    accumulate_anchors,
    differential_anchors,
    link_arrays,
    link_energy,
)


@register_system
class Anchors(PerParticleModel):
    """All :class:`~motes.components.Anchor` components of a world."""

    name = "anchors"
    component = Anchor
    has_differential = True

    def check(self, entity: int, item: Anchor) -> None:
        if not np.all(np.isfinite(item.point)):
            raise ValueError(
                f"entity {entity}: anchor point must be finite, got {item.point.tolist()}"
            )
        require_non_negative(entity, "anchor", item, ("stiffness", "rest_length"))

    def build(self, world: WorldView, items: list[Anchor]) -> None:
        self.point = np.array([a.point for a in items], dtype=np.float64).reshape(-1, 3)
        self.stiffness, self.rest_length, self.bungee = link_arrays(items)
        self.inverse_mass = world.columns.inverse_mass[self.rows]
        self.labels = [world.label(int(e)) for e in self.entities]

    def links(self) -> Links:
        return Links(self.rows, None, self.point, self.rest_length)

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        accumulate_anchors(
            position, self.rows, self.point, self.stiffness, self.rest_length, self.bungee, force
        )

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        differential_anchors(
            position,
            self.rows,
            self.point,
            self.stiffness,
            self.rest_length,
            self.bungee,
            dx,
            out,
        )

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        # An anchor adds only a diagonal block of norm k: omega^2 = k w for a lone anchor.
        n = inverse_mass.shape[0]
        return np.bincount(self.rows, self.stiffness * inverse_mass[self.rows], minlength=n)

    def potential_energy(self, position: np.ndarray) -> float:
        fixed = np.full(self.rows.shape[0], -1, dtype=np.int64)
        return float(
            link_energy(
                position, self.rows, fixed, self.point, self.stiffness, self.rest_length,
                self.bungee,
            )
        )  # fmt: skip

    def stiffest(self) -> tuple[float, str] | None:
        omega = np.sqrt(self.stiffness * self.inverse_mass)
        s = int(np.argmax(omega))
        return float(omega[s]), f"the anchor of {self.labels[s]} (k = {self.stiffness[s]:g} N/m)"

    def describe(self) -> str:
        return f"{len(self.entities)} anchored springs"
