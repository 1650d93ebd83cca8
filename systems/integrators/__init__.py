"""Integrators, chosen by name (see :func:`motes.ecs.registry.integrator_class`).

``explicit-euler`` (Millington's ``Particle::integrate``), ``semi-implicit-euler`` (default),
``velocity-verlet``, ``rk4``, ``implicit-euler`` (Baraff-Witkin), the fourth-order symplectic
``forest-ruth`` and ``pefrl``, and the adaptive ``dopri5``. Each module registers its class on
import.
"""

from motes.systems.integrators import (
    dopri5,
    explicit_euler,
    forest_ruth,
    implicit_euler,
    pefrl,
    rk4,
    semi_implicit_euler,
    velocity_verlet,
)

__all__ = [
    "dopri5",
    "explicit_euler",
    "forest_ruth",
    "implicit_euler",
    "pefrl",
    "rk4",
    "semi_implicit_euler",
    "velocity_verlet",
]
