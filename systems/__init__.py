"""motes systems: clear, force models, integrators, damping and recording.

Importing this package registers every built-in system with :mod:`ecs.registry`.
"""

from systems import clear, damping, forces, guard, integrators

__all__ = ["clear", "damping", "forces", "guard", "integrators"]
