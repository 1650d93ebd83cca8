"""Piles: spheres on a jittered lattice in a box of planes, settling under gravity.

One definition serves the built-in scene ``box`` (``python -m motes.scene.pile`` writes
``scenes/box.toml``), the worlds the tests build in code and the benchmark's contact scene.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from motes.components import ContactSettings
from motes.ecs.world import World

SCENE_FILE = Path(__file__).parent / "scenes" / "box.toml"
WALLS = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0))
"""The box's planes: the floor z >= 0, then the walls x >= -h, x <= h, y >= -h, y <= h."""


def lattice(
    side: int, layers: int, radius: float = 0.05, gap: float = 0.01, seed: int = 1
) -> np.ndarray:
    """Centres (m, float64 (side^2 layers, 3)) of a side x side x layers lattice of spacing
    2 r + gap, centred on the z axis, its lowest layer r + gap / 2 above z = 0, z slowest (so
    ids follow height), each jittered uniformly by up to gap / 2.5 per axis (seeded)."""
    rng = np.random.default_rng(seed)
    spacing = 2.0 * radius + gap
    index = np.stack(
        np.meshgrid(np.arange(side), np.arange(side), np.arange(layers), indexing="ij"), -1
    ).reshape(-1, 3)
    index = index[np.lexsort((index[:, 0], index[:, 1], index[:, 2]))]
    centre = (side - 1) / 2.0
    x = np.column_stack(
        [
            (index[:, 0] - centre) * spacing,
            (index[:, 1] - centre) * spacing,
            radius + gap / 2.0 + index[:, 2] * spacing,
        ]
    )
    return x + rng.uniform(-gap / 2.5, gap / 2.5, x.shape)


def half_width(side: int, radius: float = 0.05, gap: float = 0.01) -> float:
    """Half the inner width of the box around a lattice of ``side`` (m): a gap to spare."""
    return side * (2.0 * radius + gap) / 2.0 + gap


def box_world(
    side: int,
    layers: int,
    *,
    radius: float = 0.05,
    friction: float = 0.0,
    restitution: float = 0.0,
    contacts: ContactSettings | None = None,
    integrator: str = "semi-implicit-euler",
) -> World:
    """``side`` x ``side`` x ``layers`` spheres of 1 kg and ``radius`` in a box of five planes of
    ``friction`` and ``restitution``; ``contacts`` the pairs' settings."""
    world = World(integrator=integrator, contacts=contacts)
    half = half_width(side, radius)
    for normal, offset in zip(WALLS, (0.0, -half, -half, -half, -half), strict=True):
        world.plane(normal, offset, restitution=restitution, friction=friction)
    world.spawn_particles(lattice(side, layers, radius), None, 1.0, radii=radius)
    return world


BOX_SIDE, BOX_LAYERS, BOX_RADIUS = 5, 5, 0.05
"""The built-in scene's lattice and radius (m)."""


def scene_text() -> str:
    """The built-in scene ``box``: 125 spheres settling in a box, with friction and restitution."""
    side, layers, radius = BOX_SIDE, BOX_LAYERS, BOX_RADIUS
    half = half_width(side, radius)
    lines = [
        f"# box: a pile of {side * side * layers} spheres (r = {radius} m) settling in a box of "
        "five planes",
    ]
    lines.append("particles = [")
    for k, (x, y, z) in enumerate(lattice(side, layers, radius)):
        lines.append(
            f'  {{ name = "s-{k}", position = [{x:.5f}, {y:.5f}, {z:.5f}], mass = 0.5, '
            f"radius = {radius} }},"
        )
    lines += [
        "]",
        "",
        "[world]",
        "dt = 0.0025",
        "frames = 1200",
        'integrator = "semi-implicit-euler"',
        "gravity = [0.0, 0.0, -9.807]",
        "record_every = 4",
        "",
        "[contacts]",
        "restitution = 0.2",
        "friction = 0.3",
        "",
    ]
    names = ["floor", "wall-x-", "wall-x+", "wall-y-", "wall-y+"]
    for name, normal, offset in zip(names, WALLS, (0.0, -half, -half, -half, -half), strict=True):
        lines += [
            "[[planes]]",
            f'name = "{name}"',
            f"normal = [{normal[0]}, {normal[1]}, {normal[2]}]",
            f"offset = {offset:.4f}",
            "restitution = 0.2",
            "friction = 0.3",
            "",
        ]
    return "\n".join(lines[:-1]) + "\n"


if __name__ == "__main__":
    SCENE_FILE.write_text(scene_text(), encoding="utf-8")
    sys.exit(0)
