#!/usr/bin/env python3
"""What the ECS itself costs per step: ``World.step`` against the bare kernels it calls.

    python benchmarks/overhead.py [--size G] [--repeats R]

Prints the time of one ``World.step`` (all stages: structure probe, clear and force stages,
integrator, blow-up guard, record stage) on a one-particle world, where nearly all of it is
overhead, and on the G x G benchmark cloth next to the same kernels called directly on copies of
its arrays (the clear stage, each force model, the semi-implicit Euler update). Best and
median of R rounds, in us. Same process, interleaved, so machine load hits both alike.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence

import scenes
from motes_runner import MotesRunner

from motes.components import Mass, Position, Velocity
from motes.ecs import World
from motes.systems.integrators.kernels import STATE_LIMIT, kick_drift, kick_drift_parallel

DT = 1.0 / 600.0


def bare_kernels(world: World) -> Callable[[], None]:
    """One step of the world's kernels on copies of its arrays, without the ECS around them."""
    forces = world.view.evaluator  # the built force evaluator
    if forces.governor is not None:  # both sides on the same way, no tries between
        forces.governor.pin(forces.governor.threads)
    columns = world.view.columns
    position, velocity = columns.state.position.copy(), columns.state.velocity.copy()
    force, w = columns.force.copy(), columns.inverse_mass_xyz

    def step() -> None:
        forces.clear(force)
        for model in forces.models:
            model.accumulate(position, velocity, force)
        update = kick_drift_parallel if forces.threads else kick_drift
        update(position, velocity, w, force, DT, DT, STATE_LIMIT)

    return step


def timed(calls: dict[str, Callable[[], None]], per_round: int, rounds: int) -> dict[str, list]:
    times: dict[str, list] = {name: [] for name in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            start = time.perf_counter()
            for _ in range(per_round):
                call()
            times[name].append((time.perf_counter() - start) / per_round * 1e6)
    return times


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=32, help="cloth size G (default 32)")
    parser.add_argument("--repeats", type=int, default=15, help="rounds (default 15)")
    args = parser.parse_args(argv)
    single = World(gravity=scenes.GRAVITY)
    single.spawn(Position(0.0, 0.0, 0.0), Velocity(0.0, 0.0, 0.0), Mass(1.0))
    cloth = MotesRunner(scenes.cloth(args.size)).world
    for world in (single, cloth):
        world.run(5, DT)  # compile and build outside the timing
    kernels = bare_kernels(cloth)
    kernels()
    calls = {
        "one particle, World.step": lambda: single.step(DT),
        f"cloth G = {args.size}, World.step": lambda: cloth.step(DT),
        f"cloth G = {args.size}, bare kernels": kernels,
    }
    times = timed(calls, per_round=max(50, 200_000 // cloth.columns.count), rounds=args.repeats)
    for name, values in times.items():
        print(f"{name:32s} best {min(values):8.2f} us   median {statistics.median(values):8.2f} us")
    step, bare = (statistics.median(times[n]) for n in list(calls)[1:])
    print(f"ECS overhead on the cloth (median step - median bare kernels): {step - bare:.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
