"""Cloths: a G x G grid of particles joined to their neighbours by springs, pinned at row 0.

One definition of the grid serves the built-in scene file (``python -m motes.scene.cloth
[G]`` writes ``scenes/cloth.toml``), the worlds the study and the tests build in code, and the
arrays the benchmarks give every engine they compare.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motes.ecs.world import World

SCENE_FILE = Path(__file__).parent / "scenes" / "cloth.toml"


@dataclass(frozen=True)
class Cloth:
    """A ``size`` x ``size`` cloth; particle ``r * size + c`` is in row r, column c.

    ``spacing`` m between neighbours (the springs' rest length), ``mass`` kg each, springs of
    ``stiffness`` N/m. ``pins``: ``"corners"`` makes the two ends of row 0 immovable, ``"top"``
    all of row 0. ``plane``: ``"xz"`` hangs the cloth (x = spacing c, z = -spacing r), ``"xy"``
    lays it flat (x = spacing c, y = spacing r). ``damping``: the fraction of velocity kept per
    second (1: none). ``shear``: diagonal springs too.
    """

    size: int
    spacing: float = 0.1
    mass: float = 1.0
    stiffness: float = 500.0
    pins: str = "corners"
    plane: str = "xz"
    damping: float = 1.0
    shear: bool = False

    @property
    def count(self) -> int:
        return self.size * self.size

    def positions(self) -> np.ndarray:
        """float64 (N, 3), m."""
        rows, columns = np.divmod(np.arange(self.count), self.size)
        position = np.zeros((self.count, 3))
        position[:, 0] = self.spacing * columns
        if self.plane == "xz":
            position[:, 2] = -self.spacing * rows
        else:
            position[:, 1] = self.spacing * rows
        return position

    def pinned(self) -> np.ndarray:
        """bool (N,): the immovable particles."""
        pinned = np.zeros(self.count, dtype=bool)
        if self.pins == "top":
            pinned[: self.size] = True
        else:
            pinned[[0, self.size - 1]] = True
        return pinned

    def masses(self) -> np.ndarray:
        """float64 (N,), kg; ``inf`` for the pinned particles."""
        return np.where(self.pinned(), math.inf, self.mass)

    def springs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spring ends (int64 (S,) particle indices) and rest lengths (float64 (S,), m).

        For each particle in turn: the spring to its right, the one below it, then (``shear``)
        the diagonals down-right and down-left: a fixed order, and so a fixed summation order.
        """
        g = self.size
        steps = [(0, 1, 1.0), (1, 0, 1.0)]
        if self.shear:
            steps += [(1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0))]
        a, b, rest = [], [], []
        for r in range(g):
            for c in range(g):
                for dr, dc, length in steps:
                    if r + dr < g and 0 <= c + dc < g:
                        a.append(r * g + c)
                        b.append((r + dr) * g + c + dc)
                        rest.append(self.spacing * length)
        return np.array(a, np.int64), np.array(b, np.int64), np.array(rest)

    def world(self, integrator: str = "semi-implicit-euler") -> World:
        """A world holding this cloth under default gravity (built with the bulk calls)."""
        world = World(integrator=integrator)
        masses = self.masses()
        damping = None
        if self.damping != 1.0:  # on the movable particles (1: the pins keep their velocity)
            damping = np.where(np.isfinite(masses), self.damping, 1.0)
        ids = world.spawn_particles(self.positions(), masses=masses, dampings=damping)
        a, b, rest = self.springs()
        world.connect_many(ids[a], ids[b], self.stiffness, rest)
        return world


SCENE_CLOTH = Cloth(12, spacing=0.1, mass=0.05, stiffness=4000.0, plane="xy", damping=0.9)
"""The built-in ``cloth`` scene's cloth (its size is the file's)."""

HEADER = """\
# cloth: a {g} x {g} sheet on springs, pinned at two corners, falling and swinging under gravity
particles = [
{particles}
]
springs = [
{springs}
]

[world]
dt = 0.0016666666666666668    # 600 Hz
frames = 1200
integrator = "semi-implicit-euler"
gravity = [0.0, 0.0, -9.807]
record_every = 10             # 60 Hz
"""


def scene_text(size: int = SCENE_CLOTH.size) -> str:
    """The TOML of the built-in ``cloth`` scene for a ``size`` x ``size`` cloth."""
    cloth = Cloth(size, SCENE_CLOTH.spacing, SCENE_CLOTH.mass, SCENE_CLOTH.stiffness, plane="xy")
    pinned = cloth.pinned()
    rows = []
    for index, (x, y, _) in enumerate(cloth.positions().tolist()):
        i, j = divmod(index, size)
        extra = (
            "mass = inf"
            if pinned[index]
            else f"mass = {cloth.mass}, damping = {SCENE_CLOTH.damping}"
        )
        rows.append(f'  {{ name = "c-{i}-{j}", position = [{x:.2f}, {y:.2f}, 0.0], {extra} }},')
    links = []
    for a, b, rest in zip(*(array.tolist() for array in cloth.springs()), strict=True):
        names = [f"c-{k // size}-{k % size}" for k in (a, b)]
        links.append(
            f'  {{ a = "{names[0]}", b = "{names[1]}", stiffness = {cloth.stiffness}, '
            f"rest_length = {rest} }},"
        )
    return HEADER.format(g=size, particles="\n".join(rows), springs="\n".join(links))


if __name__ == "__main__":
    size = int(sys.argv[1]) if len(sys.argv) > 1 else SCENE_CLOTH.size
    SCENE_FILE.write_text(scene_text(size))
    print(f"wrote {SCENE_FILE}")
