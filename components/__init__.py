"""motes components: plain data that entities carry. Units are SI, vectors float64 of shape (3,)."""

from components.fluid import Buoyancy
from components.links import Anchor, Spring
from components.particle import Damping, Drag, Force, Gravitating, Mass, Name, Position, Velocity

__all__ = [
    "Anchor",
    "Buoyancy",
    "Damping",
    "Drag",
    "Force",
    "Gravitating",
    "Mass",
    "Name",
    "Position",
    "Spring",
    "Velocity",
]
