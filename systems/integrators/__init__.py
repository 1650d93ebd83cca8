"""Integrators, chosen by name: ``INTEGRATORS[name]`` (see :mod:`ecs.registry`).

``explicit-euler`` (the seed's Update), ``semi-implicit-euler`` (default), ``velocity-verlet``,
``rk4``, ``implicit-euler`` (Baraff-Witkin). Each module registers its class on import.
"""

from ecs.registry import INTEGRATORS, integrator_class
from systems.integrators import (
    explicit_euler,
    implicit_euler,
    rk4,
    semi_implicit_euler,
    velocity_verlet,
)

__all__ = [
    "INTEGRATORS",
    "explicit_euler",
    "implicit_euler",
    "integrator_class",
    "rk4",
    "semi_implicit_euler",
    "velocity_verlet",
]
