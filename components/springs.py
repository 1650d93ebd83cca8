"""Springs: between two particles (its own entity) or from a particle to a fixed point (anchor)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from motes.components.base import Field, Parameters
from motes.components.contacts import POINT


class Spring(Parameters):
    """A Hooke spring between particle entities ``a`` and ``b``; an entity of its own.

    ``stiffness`` k in N/m (>= 0), ``rest_length`` l in m (>= 0). The force on ``a`` is
    f_a = -k (L - l) u with L = |p_a - p_b| and u = (p_a - p_b) / L; ``b`` gets -f_a, so a
    stretched spring pulls its ends together and a compressed one pushes them apart. A ``bungee``
    spring only pulls: it exerts nothing while L <= l. Its ends cannot be changed once it exists.
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "a": Field(np.int64),
        "b": Field(np.int64),
        "stiffness": Field(np.float64, unit="N/m", minimum=0.0),
        "rest_length": Field(np.float64, unit="m", minimum=0.0),
        "bungee": Field(np.bool_, default=False),
    }
    __slots__ = ()
    a: int
    b: int
    stiffness: float
    rest_length: float
    bungee: bool

    def __init__(
        self, a: int, b: int, stiffness: float, rest_length: float, bungee: bool = False
    ) -> None:
        self._init(a=a, b=b, stiffness=stiffness, rest_length=rest_length, bungee=bungee)


class Anchor(Parameters):
    """A spring from its particle to the fixed ``point`` (float64, shape (3,), m, within float32).

    Same law and units as :class:`Spring`, with d = p - point; ``bungee`` pulls only when stretched.
    """

    FIELDS: ClassVar[dict[str, Field]] = {
        "point": POINT,
        "stiffness": Field(np.float64, unit="N/m", minimum=0.0),
        "rest_length": Field(np.float64, unit="m", default=0.0, minimum=0.0),
        "bungee": Field(np.bool_, default=False),
    }
    __slots__ = ()
    point: np.ndarray
    stiffness: float
    rest_length: float
    bungee: bool

    def __init__(
        self, point: Any, stiffness: float, rest_length: float = 0.0, bungee: bool = False
    ) -> None:
        self._init(point=point, stiffness=stiffness, rest_length=rest_length, bungee=bungee)
