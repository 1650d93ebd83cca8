"""Springs: between two particles (its own entity) or from a particle to a fixed point (anchor)."""

from __future__ import annotations

from typing import Any

from motes.components.base import Parameters, vector3


class Spring(Parameters):
    """A Hooke spring between particle entities ``a`` and ``b``; an entity of its own.

    ``stiffness`` k in N/m (>= 0), ``rest_length`` l in m (>= 0). The force on ``a`` is
    f_a = -k (L - l) u with L = |p_a - p_b| and u = (p_a - p_b) / L; ``b`` gets -f_a, so a
    stretched spring pulls its ends together and a compressed one pushes them apart. A ``bungee``
    spring only pulls: it exerts nothing while L <= l.
    """

    def __init__(
        self, a: int, b: int, stiffness: float, rest_length: float, bungee: bool = False
    ) -> None:
        self.a = int(a)
        self.b = int(b)
        self.stiffness = float(stiffness)
        self.rest_length = float(rest_length)
        self.bungee = bool(bungee)


class Anchor(Parameters):
    """A spring from its particle to the fixed ``point`` (float64, shape (3,), m).

    Same law and units as :class:`Spring`, with d = p - point; ``bungee`` pulls only when stretched.
    """

    def __init__(
        self, point: Any, stiffness: float, rest_length: float, bungee: bool = False
    ) -> None:
        self.point = vector3(point, "Anchor.point")
        self.stiffness = float(stiffness)
        self.rest_length = float(rest_length)
        self.bungee = bool(bungee)
