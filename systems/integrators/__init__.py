"""Integrators, chosen by name (see :func:`motes.ecs.registry.integrator_class`).

``explicit-euler`` (Millington's ``Particle::integrate``), ``semi-implicit-euler`` (default),
``velocity-verlet``, ``rk4``, ``implicit-euler`` (Baraff-Witkin). Each module registers its class
on import.
"""

from motes.systems.integrators import (
    explicit_euler,
    implicit_euler,
    rk4,
    semi_implicit_euler,
    velocity_verlet,
)

__all__ = [
    "explicit_euler",
    "implicit_euler",
    "rk4",
    "semi_implicit_euler",
    "velocity_verlet",
]
