"""What the journal costs a recording (issue 21, item 5).

Three comparisons, each journaled run against the same run with the journal detached
(``motes.ecs.journal.stop`` right after the recording begins), interleaved, ``--repeats`` times,
wall time of the stepping loop:

- ``fountain``: a fountain of 5,000 sparks a second (1 s lifetimes, 60 Hz: about 83 spawns and
  83 despawns a frame, 5,000 live), recorded every frame. The emitter's spawns happen inside
  the steps: nothing is journaled, the hooks only look. Target: <= 1.1x.
- ``game``: the same fountain and a game spawning 100 particles a frame from outside (0.5 s
  lifetimes), recorded every frame. Every frame has an entry. Target: <= 1.2x.
- ``idle``: an unrecorded bridge-sized world (no changes) stepped with a journal attached and
  without: a step without changes pays nothing measurable.

    python benchmarks/journal_cost.py --repeats 3

Timings on a shared machine mean little: the load average is printed beside them; compare the
ratios, timed in the same run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from motes.components import Emitter
from motes.ecs import World, journal

DT = 1 / 60


def fountain() -> World:
    world = World()
    world.spawn(Emitter((0.0, 0.0, 0.0), rate=5000.0, speed=(3.0, 5.0), spread=0.4,
                        lifetime=1.0, mass=0.01, seed=1))  # fmt: skip
    world.run(60, DT)  # at its steady state: as many sparks born as die
    return world


def recorded(folder: Path, frames: int, game: bool, journaled: bool) -> float:
    """Seconds to step the fountain ``frames`` times while recording it."""
    world = fountain()
    rng = np.random.default_rng(2)
    with world.record(folder / "run.rrd", every=1) as recorder:
        if not journaled:
            journal.stop(world, recorder.journal)  # type: ignore[attr-defined]
            recorder.journal = None  # type: ignore[attr-defined]
        started = time.perf_counter()
        for _ in range(frames):
            if game:
                world.spawn_particles(rng.uniform(-1, 1, (100, 3)), rng.normal(size=(100, 3)),
                                      0.1, lifetimes=0.5)  # fmt: skip
            world.step(DT)
        elapsed = time.perf_counter() - started
    return elapsed


def idle(frames: int, journaled: bool) -> float:
    world = World.from_scene("bridge")
    world.run(10, 1 / 600)
    if journaled:
        journal.start(world)
    started = time.perf_counter()
    world.run(frames, 1 / 600)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="motes-journal-cost-"))
    ratios: dict[str, list[float]] = {"fountain": [], "game": [], "idle": []}
    try:
        recorded(folder, 5, True, True)  # compile and warm up
        for _ in range(args.repeats):
            for name, game in (("fountain", False), ("game", True)):
                on = recorded(folder, args.frames, game, True)
                off = recorded(folder, args.frames, game, False)
                ratios[name].append(on / off)
            on, off = idle(20 * args.frames, True), idle(20 * args.frames, False)
            ratios["idle"].append(on / off)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    load = os.getloadavg()
    for name, values in ratios.items():
        shown = ", ".join(f"{v:.3f}" for v in values)
        print(f"{name}: journaled / not {statistics.median(values):.3f}x (runs: {shown})")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
