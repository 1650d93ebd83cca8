"""The tunnelling limit ``motes check`` reports: a sphere that moves more than the smallest radius
sum in one step can pass through another sphere without the solver ever seeing them overlap.

Planes are half-spaces, so nothing tunnels through one (a particle past a plane is pushed back
however deep); only sphere against sphere counts. The speed is the fastest a particle can
reach, estimated from its start: sqrt(|v|^2 + 2 |g| h), h its drop along gravity to the lowest
plane facing up against gravity, or else to the lowest particle (energy stored in springs is
not counted), and never below the initial maximum speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motes.components import Plane, Radius
from motes.ecs.contracts import WorldView


@dataclass(frozen=True)
class Tunnelling:
    """``speed`` m/s (and the particle that reaches it), ``dt`` s, the smallest radius sum m
    and the radii that make it: ``ratio`` = speed dt / radius sum, a risk from 1 on."""

    speed: float
    fastest: str
    dt: float
    radius_sum: float
    radii: tuple[float, float]

    @property
    def ratio(self) -> float:
        return self.speed * self.dt / self.radius_sum

    def sentence(self) -> str:
        verdict = "TUNNELLING POSSIBLE" if self.ratio >= 1.0 else "no tunnelling"
        return (
            f"contacts: up to {self.speed:.4g} m/s ({self.fastest}) x dt = "
            f"{self.speed * self.dt:.4g} m against the smallest radius sum {self.radius_sum:.4g} m "
            f"(spheres of {self.radii[0]:g} m and {self.radii[1]:g} m): ratio {self.ratio:.3g}, "
            f"{verdict}"
        )


def tunnelling(world: WorldView, dt: float) -> Tunnelling | None:
    """The tunnelling estimate of ``world`` at step ``dt`` (s), None with fewer than 2 spheres."""
    table = world.table(Radius)
    sized = table.field("metres") > 0.0
    radii = np.sort(table.field("metres")[sized])
    if radii.shape[0] < 2:
        return None
    columns = world.columns
    movable = np.flatnonzero(columns.inverse_mass > 0.0)
    if not movable.size:
        return None
    x = columns.state.position[movable]
    v = columns.state.velocity[movable]
    gravity = np.asarray(world.gravity, dtype=np.float64)
    g = float(np.linalg.norm(gravity))
    drop = np.zeros(movable.shape[0])
    if g > 0.0:
        up = -gravity / g
        height = x @ up
        floors = [p.offset / (np.asarray(p.normal) @ up) for _, p in world.query(Plane)
                  if np.asarray(p.normal) @ up > 1e-9]  # fmt: skip
        lowest = max(floors) if floors else float(height.min())
        drop = np.maximum(height - lowest, 0.0)
    speed = np.sqrt(np.einsum("ij,ij->i", v, v) + 2.0 * g * drop)
    k = int(np.argmax(speed))
    entity = int(columns.entity_ids[movable[k]])
    pair = (float(radii[0]), float(radii[1]))
    return Tunnelling(float(speed[k]), world.label(entity), float(dt), sum(pair), pair)
