"""Property-based tests (hypothesis) on random particle networks.

- Internal forces (springs, bungees, softened pairwise gravity) conserve momentum to rounding.
- The symplectic integrators keep the energy of stable spring networks bounded, without trend.
- No finite scene stepped within the predicted stability limit produces a non-finite state.

Step sizes come from a Gershgorin bound on the highest frequency: for the stiffness matrix K of
springs (each spring's block has norm <= k while it is at least half its rest length) and anchors,
omega_max^2 <= max_i sum_j ||K_ij|| / m_i <= max_i (sum over i's springs of 2 k + sum over its
anchors of k) / m_i, plus the buoyancy heave rho V g / (2 s m_i) and the softened-gravity core
G M / eps^3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motes.components import Anchor, Buoyancy, Gravitating, Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.registry import integrator_class, integrators

ALL = sorted(integrators())
SYMPLECTIC = ["semi-implicit-euler", "velocity-verlet"]
G_EARTH = 9.807

SETTINGS = settings(
    max_examples=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    derandomize=True,  # the same examples on every run: CI failures reproduce
    database=None,  # and nothing is written into the repository
)


@dataclass
class Network:
    """A random scene: particles, springs and optionally anchors, buoyancy and pairwise gravity."""

    mass: list[float]
    position: list[tuple[float, float, float]]
    velocity: list[tuple[float, float, float]]
    springs: list[tuple[int, int, float, float, bool]]  # a, b, k, rest, bungee
    anchors: list[tuple[int, tuple[float, float, float], float, float, bool]] = field(
        default_factory=list
    )  # row, point, k, rest, bungee
    buoys: list[tuple[int, float, float, float]] = field(default_factory=list)  # row, V, s, h
    gravity_g: float = 0.0  # pairwise G, 0 for none
    softening: float = 0.0

    def omega_bound(self, liquid_g: float = 0.0) -> float:
        """Gershgorin bound on the highest angular frequency, rad/s (see the module docstring)."""
        n = len(self.mass)
        row = np.zeros(n)
        for a, b, k, _, _ in self.springs:
            row[a] += 2.0 * k
            row[b] += 2.0 * k
        for i, _, k, _, _ in self.anchors:
            row[i] += k
        for i, volume, s, _ in self.buoys:
            row[i] += 1000.0 * volume * liquid_g / (2.0 * s)
        inverse = np.array([0.0 if math.isinf(m) else 1.0 / m for m in self.mass])
        omega2 = float(np.max(row * inverse))
        if self.gravity_g > 0.0:
            finite = [m for m in self.mass if math.isfinite(m)]
            omega2 += self.gravity_g * sum(finite) / self.softening**3
        return math.sqrt(omega2)

    def build(self, integrator: str, gravity=(0.0, 0.0, 0.0)) -> World:
        world = World(
            gravity=gravity,
            integrator=integrator,
            gravitational_constant=self.gravity_g,
            softening=self.softening,
        )
        ids = []
        for i, (m, p, v) in enumerate(zip(self.mass, self.position, self.velocity, strict=True)):
            components = [Position(*p), Velocity(*v), Mass(m)]
            if self.gravity_g > 0.0:
                components.append(Gravitating())
            ids.append(world.spawn(*components))
            assert i == len(ids) - 1
        for a, b, k, rest, bungee in self.springs:
            world.connect(ids[a], ids[b], stiffness=k, rest_length=rest, bungee=bungee)
        for i, point, k, rest, bungee in self.anchors:
            world.add_component(ids[i], Anchor(point, k, rest, bungee))
        for i, volume, s, h in self.buoys:
            world.add_component(ids[i], Buoyancy(volume, s, h, 1000.0))
        assert world.entity_ids.tolist() == ids  # rows are in spawn order
        return world


def vec(low: float, high: float):
    f = st.floats(low, high, allow_nan=False, allow_infinity=False)
    return st.tuples(f, f, f)


@st.composite
def free_networks(draw):
    """2-12 particles, masses 0.1-10 kg, random springs and bungees, optional softened gravity."""
    n = draw(st.integers(2, 12))
    mass = draw(st.lists(st.floats(0.1, 10.0), min_size=n, max_size=n))
    position = draw(st.lists(vec(-2.0, 2.0), min_size=n, max_size=n))
    velocity = draw(st.lists(vec(-1.0, 1.0), min_size=n, max_size=n))
    pair = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda p: p[0] != p[1])
    spring = st.tuples(pair, st.floats(0.1, 100.0), st.floats(0.0, 2.0), st.booleans())
    springs = [
        (a, b, k, rest, bungee)
        for (a, b), k, rest, bungee in draw(st.lists(spring, min_size=1, max_size=2 * n))
    ]
    network = Network(mass, position, velocity, springs)
    if draw(st.booleans()):
        network.gravity_g = draw(st.floats(0.01, 1.0))
        network.softening = draw(st.floats(0.05, 1.0))
    return network


def momentum(world: World) -> np.ndarray:
    return (world.view.columns.mass[:, None] * world.velocities).sum(axis=0)


@pytest.mark.parametrize("integrator", ALL)
@SETTINGS
@given(network=free_networks())
def test_internal_forces_conserve_momentum(integrator, network):
    world = network.build(integrator)
    mass = world.view.columns.mass[:, None]
    dt = 0.2 / network.omega_bound()
    p0 = momentum(world)
    # Rounding scale: each step rounds every m v (to eps of sum m |v|) and every momentum change
    # (to eps of sum m |dv|); 50 steps of that is ~1e-14 of this scale, and 1e-12 leaves room
    # for cancellation inside the force sums. A force applied to one end only, or a pair force
    # with unequal magnitudes, gives an error of order the impulse itself.
    scale = np.abs(mass * world.velocities).sum()
    impulse = 0.0
    for _ in range(50):
        before = world.velocities.copy()
        world.step(dt)
        impulse += np.abs(mass * (world.velocities - before)).sum()
        scale = max(scale, np.abs(mass * world.velocities).sum())
    assert np.all(np.isfinite(world.positions))
    change = np.abs(momentum(world) - p0).max()
    assert change < 1e-12 * (scale + impulse), (change, scale, impulse)


@st.composite
def resting_networks(draw):
    """Spring networks at rest length (l = current length >= 0.3 m), kicked with kinetic energy
    E0 = f * min_s k_s l_s^2 / 8, f in [0.001, 0.05], no net momentum.

    Each spring's energy k (L - l)^2 / 2 <= E0 keeps L >= l / 2 (f <= 1 would do), where every
    spring block of K has norm <= k, the Gershgorin bound's assumption. Strains stay below
    sqrt(f) / 2 = 0.11: at larger strains the springs' geometric nonlinearity moves energy
    between fast and slow modes (chaotically, over hundreds of steps), and since each mode's
    error scales with its own omega dt, the error's envelope wanders by 2-3x with no trend at
    all, which a quarter-against-quarter comparison cannot tell from drift."""
    n = draw(st.integers(2, 12))
    mass = draw(st.lists(st.floats(0.1, 10.0), min_size=n, max_size=n))
    position = np.array(draw(st.lists(vec(-2.0, 2.0), min_size=n, max_size=n)))
    pair = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda p: p[0] != p[1])
    raw = draw(st.lists(st.tuples(pair, st.floats(0.1, 100.0)), min_size=1, max_size=2 * n))
    springs = []
    for (a, b), k in raw:
        rest = float(np.linalg.norm(position[a] - position[b]))
        if rest >= 0.3:
            springs.append((a, b, k, rest, False))
    if not springs:
        a, b = 0, 1
        position[b] = position[a] + np.array([0.5, 0.0, 0.0])
        springs.append((a, b, 10.0, float(np.linalg.norm(position[a] - position[b])), False))
    direction = np.array(draw(st.lists(vec(-1.0, 1.0), min_size=n, max_size=n)))
    m = np.array(mass)[:, None]
    direction -= (m * direction).sum(axis=0) / m.sum()  # no drift of the centre of mass
    kinetic = 0.5 * float((m * direction**2).sum())
    if kinetic < 1e-6:
        direction[0, 0] += 1.0
        direction -= (m * direction).sum(axis=0) / m.sum()
        kinetic = 0.5 * float((m * direction**2).sum())
    fraction = draw(st.floats(0.001, 0.05))
    target = fraction * min(k * rest * rest for _, _, k, rest, _ in springs) / 8.0
    velocity = direction * math.sqrt(target / kinetic)
    return Network(
        mass,
        [tuple(p) for p in position.tolist()],
        [tuple(v) for v in velocity.tolist()],
        springs,
    )


def energy_error_bound(integrator: str, z: float) -> float:
    """Largest relative energy error of the integrator on an oscillator of omega dt = z.

    Semi-implicit Euler conserves x^2 + v^2 - z x v (x scaled by omega): on that ellipse the
    energy ranges over a factor (2 + z) / (2 - z), a relative error up to 2 z / (2 - z). Verlet
    conserves v^2 + (1 - z^2 / 4) x^2: error up to (z^2 / 4) / (1 - z^2 / 4). A network's energy
    is a sum over modes, each with its own omega dt <= z, so the same bound holds for the total.
    """
    if integrator == "semi-implicit-euler":
        return 2.0 * z / (2.0 - z)
    return (z * z / 4.0) / (1.0 - z * z / 4.0)


@pytest.mark.slow
@pytest.mark.parametrize("integrator", SYMPLECTIC)
@SETTINGS
@given(network=resting_networks())
def test_symplectic_energy_stays_bounded_without_trend(integrator, network):
    omega_max = network.omega_bound()
    dt = 0.2 * 2.0 / omega_max  # omega_max dt = 0.4: a fifth of the limit
    world = network.build(integrator)
    e0 = world.view.kinetic_energy() + world.view.potential_energy()
    steps = 2000
    error = np.empty(steps)
    for n in range(steps):
        world.step(dt)
        error[n] = abs(world.view.kinetic_energy() + world.view.potential_energy() - e0) / e0
    # Bound: the linear theory's worst case at z = 0.4 (0.5 for semi-implicit Euler, 0.042 for
    # Verlet; two equal masses on one spring reach 0.8 of it, as the bound is tight for them),
    # with 25 % for the springs' geometric nonlinearity. Explicit Euler grows by (1 + z^2)^n and
    # blows up; semi-implicit Euler posing as Verlet breaks the Verlet bound (its error is 12x
    # larger), and so does a Verlet whose second kick reuses the first force.
    bound = 1.25 * energy_error_bound(integrator, omega_max * dt)
    assert error.max() < bound, (error.max(), bound)
    # No trend: the last quarter's worst error is not much worse than the first quarter's (a
    # drift of even 1e-4 per step would add 0.15 over the middle half). The floor keeps
    # fluctuations far below the bound from counting as a trend.
    quarter = steps // 4
    first, last = error[:quarter].max(), error[-quarter:].max()
    assert last < 1.5 * first + 0.01 * bound, (first, last)


@st.composite
def anchored_networks(draw):
    """Networks with anchors (some bungees), buoyant particles, some immovable particles."""
    network = draw(free_networks())
    n = len(network.mass)
    network.gravity_g = network.softening = 0.0
    network.mass = [
        math.inf if immovable else m
        for m, immovable in zip(
            network.mass, draw(st.lists(st.booleans(), min_size=n, max_size=n)), strict=True
        )
    ]
    if all(math.isinf(m) for m in network.mass):
        network.mass[0] = 1.0
    rows = st.integers(0, n - 1)
    anchor = st.tuples(rows, vec(-2.0, 2.0), st.floats(0.1, 100.0), st.floats(0.0, 2.0))
    for row, point, k, rest in draw(st.lists(anchor, min_size=1, max_size=n)):
        network.anchors.append((row, point, k, rest, draw(st.booleans())))
    buoy = st.tuples(rows, st.floats(1e-4, 1e-2), st.floats(0.05, 0.5), st.floats(-2.0, 2.0))
    chosen = {}
    for row, volume, s, h in draw(st.lists(buoy, max_size=n)):
        chosen[row] = (row, volume, s, h)  # one Buoyancy per particle
    network.buoys = list(chosen.values())
    return network


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ALL)
@SETTINGS
@given(network=anchored_networks())
def test_no_finite_scene_within_the_limit_becomes_non_finite(integrator, network):
    # 0 when nothing movable is attached to anything: then nothing oscillates and any dt will do.
    omega = network.omega_bound(liquid_g=G_EARTH) or 1.0
    limit = integrator_class(integrator).stable_omega_dt
    if limit == 0.0:
        z = 0.05  # explicit Euler is never stable; 500 steps grow it by (1 + z^2)^250 = 1.9
    elif math.isinf(limit):
        z = 20.0  # implicit: ten times the symplectic limit
    else:
        z = 0.9 * limit
    world = network.build(integrator, gravity=(0.0, 0.0, -G_EARTH))
    world.run(500, z / omega)  # the blow-up guard would raise on a non-finite state
    assert np.all(np.isfinite(world.positions)) and np.all(np.isfinite(world.velocities))
