"""motes components: plain data that entities carry. Units are SI, vectors float64 of shape (3,)."""

from motes.components.contacts import Cable, ContactSettings, Plane, Radius, Rod
from motes.components.fluid import Buoyancy
from motes.components.links import Anchor, Spring
from motes.components.particle import (
    Damping,
    Drag,
    Force,
    Gravitating,
    Lifetime,
    Mass,
    Name,
    Position,
    Velocity,
)

__all__ = [
    "Anchor",
    "Buoyancy",
    "Cable",
    "ContactSettings",
    "Damping",
    "Drag",
    "Force",
    "Gravitating",
    "Lifetime",
    "Mass",
    "Name",
    "Plane",
    "Position",
    "Radius",
    "Rod",
    "Spring",
    "Velocity",
]
