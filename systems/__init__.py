"""motes' built-in systems: clear, force models, integrators, damping, contacts and
constraints, lifetimes and emitters, the blow-up guard.

This package is the ``builtin`` entry point of the group ``motes.systems``: the core imports it
on first use (see :mod:`motes.ecs.registry`), and importing it registers every built-in system.
The recorder (:mod:`motes.systems.record`) is not registered: a front-end adds it to a world.
"""

from motes.systems import clear, constraints, damping, emit, forces, guard, integrators

__all__ = ["clear", "constraints", "damping", "emit", "forces", "guard", "integrators"]
