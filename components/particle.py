"""Components of a particle: its state (position, velocity) and parameters (mass, damping...)."""

from __future__ import annotations

from motes.components.base import Parameters, StateVector


class Position(StateVector):
    """Position of a particle: ``value`` is float64, shape (3,), metres, z up."""

    __slots__ = ()


class Velocity(StateVector):
    """Velocity of a particle: ``value`` is float64, shape (3,), m/s."""

    __slots__ = ()


class Mass(Parameters):
    """Mass in kg: finite and > 0, or ``math.inf`` for an immovable particle.

    The model stores inverse mass (1/kg); an infinite mass has inverse mass 0, so no force moves it.
    """

    def __init__(self, kg: float) -> None:
        self.kg = float(kg)


class Damping(Parameters):
    """Cyclone-style damping: the fraction of velocity kept per second, in (0, 1].

    After each step the velocity is scaled by ``keep_per_second ** dt`` (1 means no damping).
    """

    def __init__(self, keep_per_second: float) -> None:
        self.keep_per_second = float(keep_per_second)


class Drag(Parameters):
    """Aerodynamic drag f = -(k1 |v| + k2 |v|^2) v/|v|.

    ``k1`` in N s/m (linear, Stokes), ``k2`` in N s^2/m^2 (quadratic, Newton).
    """

    def __init__(self, k1: float = 0.0, k2: float = 0.0) -> None:
        self.k1 = float(k1)
        self.k2 = float(k2)


class Gravitating(Parameters):
    """Marker: the particle takes part in pairwise (Newtonian) gravity with other marked ones."""


class Force(StateVector):
    """The force accumulator of a particle: ``value`` is float64, shape (3,), newtons.

    The world gives every particle one. The clear stage zeroes it and the force stage sums every
    active force model into it, at the state the step starts from; integrators that need forces at
    other states (Verlet, RK4) evaluate them into scratch arrays, not into this one. An integrator
    that never uses the start forces (``pefrl``) skips the force stage and leaves here the forces
    of its last stage.
    """

    __slots__ = ()


class Name:
    """A human name for an entity (scene files give every particle one); used in messages."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = str(text)

    def __repr__(self) -> str:
        return f"Name({self.text!r})"
