"""Hooke springs between two particles: f_a = -k (L - l) u, f_b = -f_a.

d = p_a - p_b, L = |d|, u = d / L. A stretched spring (L > l) pulls its ends together, a
compressed one (L < l) pushes them apart: the magnitude keeps its sign (the seed's
``abs(L - l)`` would make a compressed spring pull). A bungee only pulls. At L = 0 the direction
is undefined; the force is taken as zero there rather than NaN.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from components import Spring
from ecs.registry import ForceModel, register_system
from ecs.world import World


@njit(cache=True)
def accumulate_springs(position, end_a, end_b, stiffness, rest_length, bungee, force):
    """Add each spring's force into ``force`` (float64 (N, 3)), springs in entity-id order.

    Serial so the summation order, and so the result, is the same on every run.
    """
    for s in range(end_a.shape[0]):
        i = end_a[s]
        j = end_b[s]
        dx = position[i, 0] - position[j, 0]
        dy = position[i, 1] - position[j, 1]
        dz = position[i, 2] - position[j, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        stretch = length - rest_length[s]
        if length == 0.0 or (bungee[s] and stretch <= 0.0):
            continue
        scale = -stiffness[s] * stretch / length
        force[i, 0] += scale * dx
        force[i, 1] += scale * dy
        force[i, 2] += scale * dz
        force[j, 0] -= scale * dx
        force[j, 1] -= scale * dy
        force[j, 2] -= scale * dz


def spring_energy(
    separation: np.ndarray, stiffness: np.ndarray, rest_length: np.ndarray, bungee: np.ndarray
) -> float:
    """Elastic energy sum k (L - l)^2 / 2, J, of springs with ends ``separation`` (S, 3) apart."""
    stretch = np.linalg.norm(separation, axis=1) - rest_length
    stretch = np.where(bungee & (stretch < 0.0), 0.0, stretch)
    return float(0.5 * np.dot(stiffness, stretch * stretch))


@register_system
class Springs(ForceModel):
    """All :class:`~components.Spring` entities of a world."""

    name = "springs"

    @classmethod
    def wanted(cls, world: World) -> bool:
        return bool(world.query(Spring))

    def __init__(self, world: World) -> None:
        springs = world.query(Spring)
        for entity, spring in springs:
            _check_spring(entity, spring)
        self.entities = np.array([e for e, _ in springs], dtype=np.int64)
        self.labels = [f"spring {world.label(s.a)}-{world.label(s.b)}" for _, s in springs]
        columns = world.columns
        self.end_a = columns.rows([s.a for _, s in springs])
        self.end_b = columns.rows([s.b for _, s in springs])
        self.stiffness = np.array([s.stiffness for _, s in springs], dtype=np.float64)
        self.rest_length = np.array([s.rest_length for _, s in springs], dtype=np.float64)
        self.bungee = np.array([s.bungee for _, s in springs], dtype=np.bool_)
        self.inverse_mass_sum = columns.inverse_mass[self.end_a] + columns.inverse_mass[self.end_b]

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        accumulate_springs(
            position, self.end_a, self.end_b, self.stiffness, self.rest_length, self.bungee, force
        )

    def potential_energy(self, position: np.ndarray) -> float:
        separation = position[self.end_a] - position[self.end_b]
        return spring_energy(separation, self.stiffness, self.rest_length, self.bungee)

    def stiffest(self) -> tuple[float, str] | None:
        # Two free masses on a spring oscillate at omega^2 = k / mu = k (1/m_a + 1/m_b).
        omega = np.sqrt(self.stiffness * self.inverse_mass_sum)
        s = int(np.argmax(omega))
        return float(omega[s]), f"{self.labels[s]} (k = {self.stiffness[s]:g} N/m)"

    def describe(self) -> str:
        bungees = int(np.count_nonzero(self.bungee))
        return f"{len(self.entities)} springs ({bungees} bungee)"


def _check_spring(entity: int, spring: Spring) -> None:
    if spring.a == spring.b:
        raise ValueError(f"spring entity {entity}: joins particle {spring.a} to itself")
    for field in ("stiffness", "rest_length"):
        value = getattr(spring, field)
        if not (np.isfinite(value) and value >= 0.0):
            raise ValueError(
                f"spring entity {entity}: {field} must be finite and >= 0, got {value}"
            )
