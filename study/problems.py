"""Reference problems of the speed/accuracy study, each with a known answer.

A problem builds a fresh :class:`~motes.ecs.World` for an integrator, runs it for ``duration``
seconds and reads an observable (float64 (R, 3), m); the study compares it with ``exact(duration)``,
the analytic answer, or, when there is none, with a converged fine-step reference. Every problem is
set at unit scale (lengths of order 1 m), so the absolute position error in m is also a relative
one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motes.components import Anchor, Gravitating, Mass, Position, Radius, Velocity
from motes.ecs.world import World

Observable = Callable[[World], np.ndarray]


@dataclass(frozen=True)
class Problem:
    """A reference problem.

    ``build(integrator)`` makes the world; ``observe(world)`` reads what is compared (m, float64
    (R, 3)); ``exact(t)`` gives its analytic value at ``t`` s, or None when the study must make a
    converged reference. ``first_steps`` is the step count of the coarsest run of the sweep.
    """

    name: str
    description: str
    duration: float
    first_steps: int
    build: Callable[[str], World]
    observe: Observable
    exact: Callable[[float], np.ndarray] | None


def movable_positions(world: World) -> np.ndarray:
    """Positions (m, (R, 3)) of the particles with finite mass, a copy."""
    return world.positions[world.view.columns.inverse_mass > 0].copy()


# --- oscillator ----------------------------------------------------------------------------------

OSCILLATOR_OMEGA = 1.0
"""rad/s: k = 1 N/m, m = 1 kg."""


def oscillator(
    integrator: str, stiffness: float = OSCILLATOR_OMEGA**2, mass: float = 1.0, x0: float = 1.0
) -> World:
    """A particle of ``mass`` kg on a zero-rest-length anchored spring of ``stiffness`` N/m at
    the origin, released from rest at x = ``x0`` m, no gravity: x'' = -(k/m) x."""
    world = World(gravity=(0.0, 0.0, 0.0), integrator=integrator)
    world.spawn(
        Position(x0, 0.0, 0.0),
        Velocity(0.0, 0.0, 0.0),
        Mass(mass),
        Anchor((0.0, 0.0, 0.0), stiffness=stiffness, rest_length=0.0),
    )
    return world


def exact_oscillator(t: float) -> np.ndarray:
    """x0 cos(omega t) along x, m."""
    return np.array([[math.cos(OSCILLATOR_OMEGA * t), 0.0, 0.0]])


# --- projectile ----------------------------------------------------------------------------------

PROJECTILE_G = np.array([0.0, 0.0, -9.807])
"""m/s^2."""
PROJECTILE_P0 = np.array([0.0, 0.0, 1.0])
PROJECTILE_V0 = np.array([1.0, 0.0, 5.0])


def build_projectile(integrator: str) -> World:
    """A 1 kg particle thrown from (0, 0, 1) m at (1, 0, 5) m/s under uniform gravity."""
    world = World(gravity=PROJECTILE_G, integrator=integrator)
    world.spawn(Position(PROJECTILE_P0), Velocity(PROJECTILE_V0), Mass(1.0))
    return world


def exact_projectile(t: float) -> np.ndarray:
    """p0 + v0 t + g t^2 / 2, m."""
    return (PROJECTILE_P0 + PROJECTILE_V0 * t + 0.5 * PROJECTILE_G * t * t)[None, :]


# --- Kepler two-body -----------------------------------------------------------------------------

KEPLER_MASSES = (1.0, 0.25)
"""kg, with G = 1 m^3 kg^-1 s^-2: mu = G (m1 + m2) = 1.25 m^3/s^2."""
KEPLER_SEMI_MAJOR = 1.0
"""m."""
KEPLER_MU = sum(KEPLER_MASSES)


def kepler_period() -> float:
    """T = 2 pi sqrt(a^3 / mu), s."""
    return 2.0 * math.pi * math.sqrt(KEPLER_SEMI_MAJOR**3 / KEPLER_MU)


def build_kepler(integrator: str, eccentricity: float) -> World:
    """Two gravitating bodies (G = 1) in the centre-of-mass frame, starting at pericentre.

    The relative position r = p2 - p1 starts at (a (1 - e), 0, 0) m with the pericentre speed
    sqrt(mu (1 + e) / (a (1 - e))) m/s along +y.
    """
    m1, m2 = KEPLER_MASSES
    a, e = KEPLER_SEMI_MAJOR, eccentricity
    r = np.array([a * (1.0 - e), 0.0, 0.0])
    v = np.array([0.0, math.sqrt(KEPLER_MU * (1.0 + e) / (a * (1.0 - e))), 0.0])
    world = World(gravity=(0.0, 0.0, 0.0), integrator=integrator, gravitational_constant=1.0)
    total = m1 + m2
    world.spawn(Position(-m2 / total * r), Velocity(-m2 / total * v), Mass(m1), Gravitating())
    world.spawn(Position(m1 / total * r), Velocity(m1 / total * v), Mass(m2), Gravitating())
    return world


def relative_position(world: World) -> np.ndarray:
    """p2 - p1, m, shape (1, 3)."""
    return (world.positions[1] - world.positions[0])[None, :]


def eccentric_anomaly(mean_anomaly: float, eccentricity: float) -> float:
    """E solving Kepler's equation E - e sin E = M (rad), by Newton iterations to rounding."""
    e = eccentricity
    anomaly = mean_anomaly if e < 0.8 else math.pi
    for _ in range(50):
        step = (anomaly - e * math.sin(anomaly) - mean_anomaly) / (1.0 - e * math.cos(anomaly))
        anomaly -= step
        if abs(step) < 1e-15:
            break
    return anomaly


def exact_kepler(t: float, eccentricity: float) -> np.ndarray:
    """Relative position (m, (1, 3)) ``t`` s after pericentre: a (cos E - e, sqrt(1-e^2) sin E)."""
    a, e = KEPLER_SEMI_MAJOR, eccentricity
    mean_motion = math.sqrt(KEPLER_MU / a**3)
    mean_anomaly = math.remainder(mean_motion * t, 2.0 * math.pi)
    anomaly = eccentric_anomaly(mean_anomaly, e)
    x = a * (math.cos(anomaly) - e)
    y = a * math.sqrt(1.0 - e * e) * math.sin(anomaly)
    return np.array([[x, y, 0.0]])


KEPLER_ECCENTRICITY = 0.5


# --- chain ---------------------------------------------------------------------------------------

CHAIN_LINKS = 9
"""Movable beads; with the fixed end the chain has 10 particles."""
CHAIN_SPACING = 0.1
"""m, also the rest length of each spring."""
CHAIN_STIFFNESS = 50.0
"""N/m; with 0.1 kg beads the stiffest mode has omega < 2 sqrt(k/m) = 44.7 rad/s."""
CHAIN_BEAD_MASS = 0.1
"""kg."""


def build_chain(integrator: str) -> World:
    """A horizontal chain of 10 particles, the first immovable, released from rest under gravity."""
    world = World(integrator=integrator)
    beads = [world.spawn(Position(0.0, 0.0, 0.0), Mass(math.inf))]
    for i in range(1, CHAIN_LINKS + 1):
        beads.append(world.spawn(Position(i * CHAIN_SPACING, 0.0, 0.0), Mass(CHAIN_BEAD_MASS)))
        world.connect(beads[-2], beads[-1], CHAIN_STIFFNESS, CHAIN_SPACING)
    return world


# --- bounce --------------------------------------------------------------------------------------

BOUNCE_HEIGHT = 1.0
"""m: the drop, from the sphere's bottom to the ground."""
BOUNCE_RESTITUTION = 0.8
BOUNCE_RADIUS = 0.1
"""m."""


def build_bounce(integrator: str, restitution: float = BOUNCE_RESTITUTION) -> World:
    """A 1 kg sphere of radius 0.1 m dropped from rest BOUNCE_HEIGHT above a plane z >= 0 of
    ``restitution`` e, under g = 9.807 m/s^2."""
    world = World(gravity=PROJECTILE_G, integrator=integrator)
    world.plane((0.0, 0.0, 1.0), 0.0, restitution=restitution)
    world.spawn(Position(0.0, 0.0, BOUNCE_RADIUS + BOUNCE_HEIGHT), Mass(1.0), Radius(BOUNCE_RADIUS))
    return world


def first_apex_time(
    height: float = BOUNCE_HEIGHT, restitution: float = BOUNCE_RESTITUTION
) -> float:
    """s: the fall sqrt(2 h / g) and the rise to the first apex, e times as long."""
    return (1.0 + restitution) * math.sqrt(2.0 * height / -PROJECTILE_G[2])


def exact_bounce(t: float) -> np.ndarray:
    """The sphere's centre at its first apex, r + e^2 h above the ground, m (t is that time)."""
    return np.array([[0.0, 0.0, BOUNCE_RADIUS + BOUNCE_RESTITUTION**2 * BOUNCE_HEIGHT]])


# --- rod pendulum --------------------------------------------------------------------------------

PENDULUM_LENGTH = 1.0
"""m."""
PENDULUM_AMPLITUDE = 0.3
"""rad, released from rest."""


def pendulum_period(length: float, amplitude: float, g: float = 9.807) -> float:
    """The exact period of a rigid pendulum, 4 sqrt(l / g) K(sin(amplitude / 2)), s, with the
    complete elliptic integral K = pi / (2 AGM(1, cos(amplitude / 2)))."""
    a, b = 1.0, math.cos(amplitude / 2.0)
    for _ in range(40):
        a, b = (a + b) / 2.0, math.sqrt(a * b)
    return 4.0 * math.sqrt(length / g) * math.pi / (2.0 * a)


def rod_pendulum(
    integrator: str, amplitude: float = PENDULUM_AMPLITUDE, to_particle: bool = False
) -> World:
    """A 1 kg bob on a rod of PENDULUM_LENGTH from the origin, released from rest ``amplitude``
    rad from the vertical in the x-z plane; the rod ends at a fixed point or, with
    ``to_particle``, at an immovable particle there (the bob is the last particle)."""
    world = World(gravity=PROJECTILE_G, integrator=integrator)
    pivot = None
    if to_particle:
        pivot = world.spawn(Position(0.0, 0.0, 0.0), Mass(math.inf))
    length = PENDULUM_LENGTH
    bob = world.spawn(
        Position(length * math.sin(amplitude), 0.0, -length * math.cos(amplitude)), Mass(1.0)
    )
    if pivot is None:
        world.rod(bob, point=(0.0, 0.0, 0.0), length=length)
    else:
        world.rod(bob, pivot, length=length)
    return world


def exact_pendulum(t: float) -> np.ndarray:
    """The bob back where it started, m: ``t`` is a whole number of periods."""
    periods = t / pendulum_period(PENDULUM_LENGTH, PENDULUM_AMPLITUDE)
    assert abs(periods - round(periods)) < 1e-9, "the pendulum is compared at whole periods"
    a = PENDULUM_AMPLITUDE
    return np.array([[PENDULUM_LENGTH * math.sin(a), 0.0, -PENDULUM_LENGTH * math.cos(a)]])


def oscillator_problem(quick: bool) -> Problem:
    """The anchored oscillator over 2 s (quick) or 10 s."""
    return Problem(
        "oscillator",
        "anchored spring, zero rest length, no gravity, omega = 1 rad/s; x0 cos(omega t)",
        2.0 if quick else 10.0,
        8 if quick else 32,
        oscillator,
        movable_positions,
        exact_oscillator,
    )


def projectile_problem(quick: bool) -> Problem:
    """The projectile over 1 s (quick or not)."""
    return Problem(
        "projectile",
        "uniform gravity from (0, 0, 1) m at (1, 0, 5) m/s; p0 + v0 t + g t^2 / 2",
        1.0,
        4,
        build_projectile,
        movable_positions,
        exact_projectile,
    )


def kepler_problem(quick: bool, eccentricity: float) -> Problem:
    """Two-body orbit over a quarter (quick) or half orbit from pericentre.

    Never a whole number of orbits: at exactly one orbit from pericentre the O(dt) error of
    semi-implicit Euler (a half-kick conjugate of Verlet) cancels and it shows order 2.
    """
    orbits = 0.25 if quick else 0.5
    steps_per_orbit = 32 if eccentricity == 0.0 else 64
    name = "kepler-circular" if eccentricity == 0.0 else "kepler-eccentric"
    return Problem(
        name,
        f"two bodies, G = 1, masses {KEPLER_MASSES} kg, a = {KEPLER_SEMI_MAJOR} m, "
        f"e = {eccentricity}, {orbits} orbit from pericentre; Kepler's equation by Newton",
        orbits * kepler_period(),
        round(orbits * steps_per_orbit),
        lambda integrator: build_kepler(integrator, eccentricity),
        relative_position,
        lambda t: exact_kepler(t, eccentricity),
    )


def chain_problem(quick: bool) -> Problem:
    """The hanging chain over 0.5 s (quick) or 1 s, against a converged reference."""
    return Problem(
        "chain",
        f"{CHAIN_LINKS + 1}-particle spring chain (k = {CHAIN_STIFFNESS} N/m, "
        f"{CHAIN_BEAD_MASS} kg beads, one end fixed) released horizontal under gravity; "
        "against a fine-step RK4 reference",
        0.5 if quick else 1.0,
        8 if quick else 16,
        build_chain,
        movable_positions,
        None,
    )


def bounce_problem(quick: bool) -> Problem:
    """A sphere dropped on a plane, observed at its first apex (quick or not)."""
    return Problem(
        "bounce",
        f"sphere dropped {BOUNCE_HEIGHT} m onto a plane of restitution {BOUNCE_RESTITUTION}; "
        "its first apex against e^2 h",
        first_apex_time(),
        16,
        build_bounce,
        movable_positions,
        exact_bounce,
    )


def rod_pendulum_problem(quick: bool) -> Problem:
    """A rod pendulum after one period (quick) or four: the period's error (and the energy's,
    which moves the amplitude) as a position error."""
    periods = 1 if quick else 4
    return Problem(
        "rod-pendulum",
        f"bob on a {PENDULUM_LENGTH} m rod released at {PENDULUM_AMPLITUDE} rad; back at its "
        "start after whole exact (elliptic) periods",
        periods * pendulum_period(PENDULUM_LENGTH, PENDULUM_AMPLITUDE),
        16 * periods,
        rod_pendulum,
        movable_positions,
        exact_pendulum,
    )


def problems(quick: bool) -> list[Problem]:
    """The reference problems, in study order; ``quick`` shortens the runs."""
    return [
        oscillator_problem(quick),
        projectile_problem(quick),
        kepler_problem(quick, 0.0),
        kepler_problem(quick, KEPLER_ECCENTRICITY),
        chain_problem(quick),
        bounce_problem(quick),
        rod_pendulum_problem(quick),
    ]
