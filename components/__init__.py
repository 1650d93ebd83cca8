"""motes components: plain data that entities carry. Units are SI, vectors float64 of shape (3,)."""

from motes.components.contacts import Cable, ContactSettings, Plane, Radius, Rod
from motes.components.emit import Emitter, Payload, Spark
from motes.components.fluid import Buoyancy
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
from motes.components.springs import Anchor, Spring

__all__ = [
    "Anchor",
    "Buoyancy",
    "Cable",
    "ContactSettings",
    "Damping",
    "Drag",
    "Emitter",
    "Force",
    "Gravitating",
    "Lifetime",
    "Mass",
    "Name",
    "Payload",
    "Plane",
    "Position",
    "Radius",
    "Rod",
    "Spark",
    "Spring",
    "Velocity",
]
