"""The ``constrain`` stage: contacts between spheres and with planes, rods and cables.

``grid`` (the broadphase, searched every step), one module per constraint kind (``pairs``,
``planes``, ``links``), ``passes`` (the sweeps over all kinds, on one or two threads),
``solver`` (one step on arrays) and ``system`` (the registered system that gathers the world's
arrays). docs/physics.md describes the method.
"""

from motes.systems.constraints import system

__all__ = ["system"]
