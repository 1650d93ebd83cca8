"""The benchmark scenes, as plain arrays that every backend builds its own world from.

A :class:`Scene` is engine-neutral: particle rows, spring rows and the world settings. motes, the
esper and numpy baselines and the peers all build from the same arrays, in the same row and spring
order, so their final states can be compared element by element. Units are SI: m, m/s, kg, N/m, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

SPACING = 0.1
"""m, distance between neighbouring cloth and chain particles (also the springs' rest length)."""
STIFFNESS = 500.0
"""N/m, every spring of the cloth and the chain."""
GRAVITY = (0.0, 0.0, -9.807)
"""m/s^2, z up."""
DT = 1.0 / 600.0
"""s, the step of every scene."""
STEPS = 600
"""Steps of a full run of the cloth, free-particle and chain scenes (1 s of simulated time)."""


@dataclass(frozen=True, eq=False)
class Scene:
    """One benchmark scene.

    ``position`` float64 (N, 3) m, ``velocity`` float64 (N, 3) m/s, ``mass`` float64 (N,) kg
    (``math.inf`` is immovable). Springs: ``spring_a``/``spring_b`` int64 (S,) particle rows,
    ``stiffness`` (S,) N/m, ``rest_length`` (S,) m. ``gravity`` (3,) m/s^2. ``gravitating``: every
    particle takes part in pairwise gravity with constant ``gravitational_constant``
    (m^3 kg^-1 s^-2) and Plummer ``softening`` (m). ``dt`` in s; ``steps`` of a full run.
    """

    name: str
    description: str
    position: np.ndarray
    velocity: np.ndarray
    mass: np.ndarray
    spring_a: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    spring_b: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    stiffness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rest_length: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gravity: np.ndarray = field(default_factory=lambda: np.array(GRAVITY))
    gravitating: bool = False
    gravitational_constant: float = 0.0
    softening: float = 0.0
    dt: float = DT
    steps: int = STEPS

    @property
    def count(self) -> int:
        """Number of particles N."""
        return int(self.position.shape[0])

    @property
    def spring_count(self) -> int:
        """Number of springs S."""
        return int(self.spring_a.shape[0])

    def spring_rows(self) -> list[tuple[int, int, float, float]]:
        """Each spring as plain Python (row a, row b, stiffness N/m, rest length m), in order."""
        columns = (self.spring_a, self.spring_b, self.stiffness, self.rest_length)
        return list(zip(*(c.tolist() for c in columns), strict=True))

    @property
    def metric(self) -> str:
        """What the rate counts: ``pairs`` (pairwise gravity) or ``particle-steps``."""
        return "pairs" if self.gravitating else "particle-steps"

    @property
    def work_per_step(self) -> int:
        """Units of :attr:`metric` per step: N(N-1)/2 pair interactions, or N particles."""
        n = self.count
        return n * (n - 1) // 2 if self.gravitating else n

    @property
    def planar(self) -> bool:
        """Whether everything stays in the x-z plane (y = 0), so a 2-D engine can run it."""
        return bool(
            np.all(self.position[:, 1] == 0.0)
            and np.all(self.velocity[:, 1] == 0.0)
            and self.gravity[1] == 0.0
            and not self.gravitating
        )

    @property
    def inverse_mass(self) -> np.ndarray:
        """float64 (N,), 1/kg; 0 for immovable particles."""
        finite = np.isfinite(self.mass)
        return np.divide(1.0, self.mass, out=np.zeros_like(self.mass), where=finite)

    @property
    def weight(self) -> np.ndarray:
        """float64 (N, 3), N: m g for movable particles, 0 for immovable ones (as motes has it)."""
        movable_mass = np.where(np.isfinite(self.mass), self.mass, 0.0)
        return movable_mass[:, None] * self.gravity[None, :]


def cloth(size: int) -> Scene:
    """A hanging ``size`` x ``size`` cloth in the x-z plane, held by its two top corners.

    Unit masses 0.1 m apart (row r, column c at x = 0.1 c, z = -0.1 r), springs of k = 500 N/m and
    rest length 0.1 m between horizontal and vertical neighbours (2 G (G - 1) of them), the two top
    corners of infinite mass, gravity (0, 0, -9.807) m/s^2. Rows are r * size + c.
    """
    rows, cols = np.divmod(np.arange(size * size), size)
    position = np.zeros((size * size, 3))
    position[:, 0] = SPACING * cols
    position[:, 2] = -SPACING * rows
    mass = np.ones(size * size)
    mass[[0, size - 1]] = math.inf
    a: list[int] = []
    b: list[int] = []
    for r in range(size):
        for c in range(size):
            here = r * size + c
            if c + 1 < size:
                a.append(here)
                b.append(here + 1)
            if r + 1 < size:
                a.append(here)
                b.append(here + size)
    springs = len(a)
    assert springs == 2 * size * (size - 1)
    return Scene(
        name=f"cloth-{size}",
        description=f"{size}x{size} hanging cloth, {springs} springs, 2 fixed corners",
        position=position,
        velocity=np.zeros_like(position),
        mass=mass,
        spring_a=np.array(a, dtype=np.int64),
        spring_b=np.array(b, dtype=np.int64),
        stiffness=np.full(springs, STIFFNESS),
        rest_length=np.full(springs, SPACING),
    )


def free_particles(count: int = 100_000, seed: int = 1) -> Scene:
    """``count`` free unit masses under gravity, no springs: random positions in a 100 m cube
    and random velocities (normal, 1 m/s per axis), from a fixed ``seed``."""
    rng = np.random.default_rng(seed)
    position = rng.uniform(-50.0, 50.0, (count, 3))
    velocity = rng.normal(0.0, 1.0, (count, 3))
    return Scene(
        name=f"free-{count // 1000}k",
        description=f"{count} free particles under gravity, no springs",
        position=position,
        velocity=velocity,
        mass=np.ones(count),
    )


def chain(count: int = 1000) -> Scene:
    """A vertical chain of ``count`` unit masses 0.1 m apart hanging from its fixed top particle.

    Springs (k = 500 N/m, rest length 0.1 m) between consecutive particles; the top one has
    infinite mass; gravity (0, 0, -9.807) m/s^2. Row i is at z = -0.1 i.
    """
    position = np.zeros((count, 3))
    position[:, 2] = -SPACING * np.arange(count)
    mass = np.ones(count)
    mass[0] = math.inf
    springs = count - 1
    return Scene(
        name=f"chain-{count}",
        description=f"{count}-particle hanging chain, {springs} springs, top end fixed",
        position=position,
        velocity=np.zeros_like(position),
        mass=mass,
        spring_a=np.arange(springs, dtype=np.int64),
        spring_b=np.arange(1, count, dtype=np.int64),
        stiffness=np.full(springs, STIFFNESS),
        rest_length=np.full(springs, SPACING),
    )


def pairwise(count: int = 4000, seed: int = 2, steps: int = 10) -> Scene:
    """``count`` bodies under their mutual gravity only (no uniform gravity, no springs).

    Uniform in a ball of radius 1 m, at rest, each of mass 1/``count`` kg (1 kg in all), G = 1
    m^3 kg^-1 s^-2, softening 0.05 m, dt = 1/600 s; ``steps`` steps in a full run (each step is
    N(N-1)/2 pair interactions).
    """
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    radius = rng.uniform(0.0, 1.0, count) ** (1.0 / 3.0)
    position = direction * radius[:, None]
    return Scene(
        name=f"pairwise-{count}",
        description=f"pairwise gravity among {count} bodies, G = 1, softening 0.05 m",
        position=position,
        velocity=np.zeros_like(position),
        mass=np.full(count, 1.0 / count),
        gravity=np.zeros(3),
        gravitating=True,
        gravitational_constant=1.0,
        softening=0.05,
        steps=steps,
    )


SCENES = {
    "cloth-32": lambda: cloth(32),
    "cloth-100": lambda: cloth(100),
    "free-100k": lambda: free_particles(100_000),
    "chain-1000": lambda: chain(1000),
    "pairwise-4000": lambda: pairwise(4000),
}
"""Scene name -> builder, in the order the benchmark runs them."""


class UnsupportedError(Exception):
    """A backend cannot run a scene (or is not installed); the message says why."""


class Runner(Protocol):
    """What the benchmark drives: one backend's world built from a :class:`Scene`."""

    name: str

    def reset(self) -> None:
        """Put the state back to the scene's initial positions and velocities."""

    def run(self, steps: int, dt: float) -> None:
        """Take ``steps`` steps of ``dt`` seconds."""

    def positions(self) -> np.ndarray:
        """A copy of the positions, float64 (N, 3), m, rows in scene order."""

    def close(self) -> None:
        """Release what the backend holds (worlds, contexts)."""
