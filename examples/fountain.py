"""A fountain you aim with the mouse: motes' fixed-step game loop drawn with pygame.

The world steps at a fixed 60 Hz (``World.advance`` keeps the real time left over), and each
drawn frame blends the last two steps (``World.interpolated_positions``), as in "Fix Your
Timestep". The sparks fly under gravity and air drag, bounce on the ground (a plane they
collide with as points) and expire after two seconds.

    pip install "motes[examples]"
    python examples/fountain.py                 # a window; move the mouse to aim, Esc to quit
    SDL_VIDEODRIVER=dummy python examples/fountain.py --frames 300 --fixed   # no display
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np

from motes.components import Emitter
from motes.ecs import World

SIZE = (960, 640)
SCALE = 40.0
"""Pixels per metre."""
GROUND = 600
"""The screen row of z = 0."""
DT = 1.0 / 60.0


def make_world(rate: float) -> tuple[World, int]:
    """A world with one emitter of ``rate`` sparks a second at the origin, pointing up, and the
    ground z = 0 for them to bounce on."""
    world = World()
    world.plane((0.0, 0.0, 1.0), restitution=0.5, friction=0.3)
    emitter = world.spawn(
        Emitter(
            (0.0, 0.0, 0.0),
            rate=rate,
            speed=(10.0, 14.0),
            spread=0.15,
            lifetime=2.0,
            mass=0.01,
            drag=(0.001, 0.0001),
            seed=1,
        )
    )
    return world, emitter


def aim(world: World, emitter: int, mouse: tuple[int, int]) -> None:
    """Point the emitter from its screen position towards the mouse (in the x-z plane)."""
    x, y = mouse
    dx, dz = (x - SIZE[0] / 2) / SCALE, (GROUND - y) / SCALE
    if dz <= 0.0 and abs(dx) < 1e-9:
        return
    world.component(emitter, Emitter).direction = (dx, 0.0, max(dz, 0.1))


def draw(pixels: np.ndarray, positions: np.ndarray) -> None:
    """Light the pixels of ``positions`` (m, (N, 3)) in a surface's pixel array (W, H)."""
    columns = (SIZE[0] / 2 + SCALE * positions[:, 0]).astype(np.int64)
    rows = (GROUND - SCALE * positions[:, 2]).astype(np.int64)
    seen = (columns >= 0) & (columns < SIZE[0]) & (rows >= 0) & (rows < SIZE[1])
    pixels[columns[seen], rows[seen]] = 0xFFD070


def run(frames: int | None, fixed: bool, rate: float) -> dict[str, Any]:
    """The game loop; returns the frames drawn, the sparks at the end, the median frame time
    (s, simulating and drawing, not waiting), and each frame's time (s) and sparks alive."""
    import pygame

    pygame.init()
    screen = pygame.display.set_mode(SIZE)
    pygame.display.set_caption("motes fountain: move the mouse to aim")
    clock = pygame.time.Clock()
    world, emitter = make_world(rate)
    costs, alive, drawn = [], [], 0
    last = time.perf_counter()
    while frames is None or drawn < frames:
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == 27):
                frames = drawn
            elif event.type == pygame.MOUSEMOTION:
                aim(world, emitter, event.pos)
        now = time.perf_counter()
        elapsed, last = (DT if fixed else now - last), now
        started = time.perf_counter()
        alpha = world.advance(elapsed, dt=DT)
        screen.fill((10, 14, 30))
        pixels = pygame.surfarray.pixels2d(screen)
        draw(pixels, world.interpolated_positions(alpha))
        del pixels  # unlock the surface
        pygame.display.flip()
        costs.append(time.perf_counter() - started)
        alive.append(world.particle_count())
        drawn += 1
        if not fixed:
            clock.tick(60)
    pygame.quit()
    return {
        "frames": drawn,
        "sparks": world.particle_count(),
        "frame_time": float(np.median(costs)),
        "frame_times": costs,
        "alive": alive,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, help="stop after this many drawn frames")
    parser.add_argument("--fixed", action="store_true", help="1/60 s a frame, no waiting")
    parser.add_argument("--rate", type=float, default=600.0, help="sparks a second")
    args = parser.parse_args()
    if args.frames is not None and "SDL_VIDEODRIVER" not in os.environ:
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    result = run(args.frames, args.fixed, args.rate)
    print(f"{result['frames']} frames, {result['sparks']} sparks at the end, "
          f"median frame {1e3 * result['frame_time']:.2f} ms (simulate + draw)")  # fmt: skip


if __name__ == "__main__":
    main()
