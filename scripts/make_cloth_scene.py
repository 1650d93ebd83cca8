"""Write ``ecs/scenes/cloth.toml``: a G x G cloth pinned at its two far corners.

Usage: ``python scripts/make_cloth_scene.py [G]`` (default 12). The scene file is what ships;
this script only saves typing the particles and springs by hand.
"""

from __future__ import annotations

import sys
from pathlib import Path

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


def main(g: int) -> str:
    spacing, mass, k, keep = 0.1, 0.05, 4000.0, 0.9
    rows = []
    for i in range(g):
        for j in range(g):
            pinned = i == 0 and j in (0, g - 1)
            position = f"[{spacing * j:.2f}, {spacing * i:.2f}, 0.0]"
            extra = "mass = inf" if pinned else f"mass = {mass}, damping = {keep}"
            rows.append(f'  {{ name = "c-{i}-{j}", position = {position}, {extra} }},')
    links = []
    for i in range(g):
        for j in range(g):
            for di, dj in ((0, 1), (1, 0)):
                if i + di < g and j + dj < g:
                    a, b = f"c-{i}-{j}", f"c-{i + di}-{j + dj}"
                    links.append(
                        f'  {{ a = "{a}", b = "{b}", stiffness = {k}, rest_length = {spacing} }},'
                    )
    return HEADER.format(g=g, particles="\n".join(rows), springs="\n".join(links))


if __name__ == "__main__":
    size = int(sys.argv[1]) if len(sys.argv) > 1 else 12
    target = Path(__file__).resolve().parent.parent / "ecs" / "scenes" / "cloth.toml"
    target.write_text(main(size))
    print(f"wrote {target}")
