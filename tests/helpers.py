"""Small world builders shared by the physics tests."""

from __future__ import annotations

import math

import numpy as np

from components import Anchor, Mass, Position, Velocity
from ecs import World

INTEGRATOR_ORDERS = {
    "explicit-euler": 1,
    "semi-implicit-euler": 1,
    "velocity-verlet": 2,
    "rk4": 4,
}


def oscillator(integrator: str, k: float = 1.0, m: float = 1.0, x0: float = 1.0) -> World:
    """A particle on an anchored zero-rest-length spring along x, no gravity: x'' = -(k/m) x."""
    world = World(gravity=(0.0, 0.0, 0.0), integrator=integrator)
    world.spawn(
        Position(x0, 0.0, 0.0),
        Velocity(0.0, 0.0, 0.0),
        Mass(m),
        Anchor((0.0, 0.0, 0.0), stiffness=k, rest_length=0.0),
    )
    return world


def oscillator_energy(world: World) -> float:
    return world.kinetic_energy() + world.potential_energy()


def run_for(world: World, seconds: float, dt: float) -> None:
    """Step exactly round(seconds / dt) times."""
    world.run(round(seconds / dt), dt)


def exact_oscillator_x(t: float, omega: float, x0: float = 1.0, v0: float = 0.0) -> float:
    return x0 * math.cos(omega * t) + (v0 / omega) * math.sin(omega * t)


def observed_order(errors: list[float], ratio: float = 2.0) -> np.ndarray:
    """log_ratio(e_i / e_{i+1}) for errors at steps divided by ``ratio`` each time."""
    e = np.asarray(errors)
    return np.log(e[:-1] / e[1:]) / np.log(ratio)
