"""What checking values costs on the paths that make one component at a time.

Times, in the interpreter it runs in, making parameter and state components one at a time, a
one-at-a-time particle spawn, and a bulk spawn of 100,000 particles, best of ``--repeat`` runs.
Run it under two installs (before and after a change) and compare the ratios: the figures are
per call, in microseconds (bulk: per particle, nanoseconds).

    python benchmarks/validation_cost.py --repeat 5
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from motes.components import Anchor, Drag, Mass, Position, Velocity
from motes.ecs import World


def best(function, repeat: int, count: int) -> float:
    """The fastest of ``repeat`` runs of ``function`` (which does ``count`` calls), s per call."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times) / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    n = 20_000
    row = np.array([1.0, 2.0, 3.0])
    point = np.array([0.0, 0.0, 1.0])

    def spawn_one_at_a_time() -> None:
        world = World()
        for _ in range(n // 10):
            world.spawn(Position(row), Velocity(row), Mass(1.0), Drag(0.1, 0.01))
        world.view.columns  # noqa: B018  (apply the queue)

    def spawn_bulk() -> None:
        World().spawn_particles(np.zeros((100_000, 3)), masses=np.ones(100_000), radii=0.1)

    figures = {
        "Mass(1.0) us": best(lambda: [Mass(1.0) for _ in range(n)], args.repeat, n) * 1e6,
        "Drag(0.1, 0.01) us": best(lambda: [Drag(0.1, 0.01) for _ in range(n)], args.repeat, n)
        * 1e6,
        "Position(row) us": best(lambda: [Position(row) for _ in range(n)], args.repeat, n) * 1e6,
        "Anchor(point, 5.0) us": best(
            lambda: [Anchor(point, 5.0) for _ in range(n)], args.repeat, n
        )
        * 1e6,
        "spawn one particle us": best(spawn_one_at_a_time, args.repeat, n // 10) * 1e6,
        "spawn_particles ns/particle": best(spawn_bulk, args.repeat, 100_000) * 1e9,
    }
    print(json.dumps({k: round(v, 3) for k, v in figures.items()}, indent=1))


if __name__ == "__main__":
    main()
