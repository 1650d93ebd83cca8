"""Model only what a scene requires: a model costs what its components ask for, no more.

Usage: ``python benchmarks/model_cost.py [--repeats R] [--steps N]``. In one run, interleaved,
median of R: a 10,000-particle cloth against the same cloth plus one buoy (the buoyancy model
then runs, on one particle); 10,000 free particles against the same with 10 of them
``Gravitating`` (45 pairs, not the 50 million of all 10,000). Each extension should cost no more
than the base's own run-to-run spread.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import scenes
from motes_runner import MotesRunner

from motes.components import Buoyancy, Gravitating, Mass, Position, Velocity
from motes.ecs import World


def cloth(grid: int, with_unused: bool) -> World:
    world = MotesRunner(scenes.cloth(grid)).world
    if with_unused:
        # One far-away buoy in a pond of its own: the buoyancy model runs, on 1 particle.
        world.spawn(Position(100.0, 0.0, 0.0), Mass(1.0), Buoyancy(0.002, 0.1, 0.0, 1000.0))
    world.step(1 / 600)
    return world


def free(count: int, gravitating: int) -> World:
    rng = np.random.default_rng(1)
    world = World(gravitational_constant=1e-3, softening=0.1)
    for index in range(count):
        extra = (Gravitating(),) if index < gravitating else ()
        world.spawn(Position(rng.normal(size=3)), Velocity(), Mass(1.0), *extra)
    world.step(1 / 600)
    return world


def seconds_per_step(world: World, steps: int) -> float:
    started = time.perf_counter()
    world.run(steps, 1 / 600)
    return (time.perf_counter() - started) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description="cost of unused and sparse models")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    pairs = {
        "cloth G=100": (cloth(100, False), cloth(100, True), "+ 1 buoy (buoyancy model on 1)"),
        "free 10,000": (free(10_000, 0), free(10_000, 10), "+ 10 gravitating (45 pairs)"),
    }
    for name, (base, extended, what) in pairs.items():
        a, b = [], []
        for _ in range(args.repeats):
            a.append(seconds_per_step(base, args.steps))
            b.append(seconds_per_step(extended, args.steps))
        ma, mb = statistics.median(a), statistics.median(b)
        spread = (max(a) - min(a)) / ma
        print(
            f"{name}: {1e6 * ma:8.1f} us/step; {what}: {1e6 * mb:8.1f} us/step "
            f"({100 * (mb / ma - 1):+.1f} %; run-to-run spread of the base {100 * spread:.1f} %)"
        )
        print(f"  schedule: {', '.join(s.name for s in extended.schedule)}")


if __name__ == "__main__":
    main()
