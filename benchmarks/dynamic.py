"""What a changing world costs: the fountain with churn against the same world unchanged.

The world: N live sparks of 10 g with drag (k1, k2) = (0.001, 0.0001) N s/m, N s^2/m^2, under
uniform gravity, semi-implicit Euler, dt = 1/60 s, default threads. Each frame of the churning
world despawns its K oldest sparks and spawns K new ones (arrays prepared before timing), then
steps; the still world only steps. Blocks of frames of each run interleaved, CPU time per frame
(``time.process_time``, all threads) and wall time, median over blocks.

A last case puts 500 pendulums on rods and a ground plane beside the churning sparks (what
the contact system gathers must not be gathered again for every changing frame).

Also: bulk spawn rate, building a 1,000,000-particle world and its first step, memory per
bulk-spawned particle (RSS), and a parameter edit (``spring.stiffness = ...``) on a
20,000-spring cloth before the next step.

    python benchmarks/dynamic.py                      # the issue's table
    python benchmarks/dynamic.py --live 10000 --churn 100 --blocks 9
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motes.components import Drag, Mass, Position, Spring, Velocity
from motes.ecs import World
from motes.scene.cloth import Cloth

DT = 1.0 / 60.0
DRAG = (0.001, 0.0001)
MASS = 0.01


@dataclass
class Fountain:
    """A world of ``live`` sparks and the arrays for ``frames`` frames of ``churn`` new ones."""

    world: World
    queue: list[np.ndarray]  # ids, oldest first, one array per generation
    positions: np.ndarray
    velocities: np.ndarray
    cursor: int = 0

    @classmethod
    def make(cls, live: int, churn: int, frames: int, seed: int = 1, rods: int = 0) -> Fountain:
        """With ``rods``: as many pendulums (1 kg on a 1 m rod to a fixed point) and a ground
        plane beside the sparks, which collide with it as points."""
        rng = np.random.default_rng(seed)
        world = World()
        if rods:
            world.plane((0.0, 0.0, 1.0), offset=-50.0)
            bobs = world.spawn_particles(np.column_stack([np.arange(rods), np.zeros((rods, 2))]))
            for i, bob in enumerate(bobs.tolist()):
                world.rod(bob, point=(float(i), 1.0, 0.0))
        chunk = max(churn, 1)
        queue = []
        for start in range(0, live, chunk):
            n = min(chunk, live - start)
            queue.append(world.spawn_particles(
                rng.normal(0.0, 1.0, (n, 3)), rng.normal(0.0, 5.0, (n, 3)), MASS, drags=DRAG
            ))  # fmt: skip
        count = churn * frames
        positions = rng.normal(0.0, 1.0, (count, 3))
        velocities = rng.normal(0.0, 5.0, (count, 3)) + np.array([0.0, 0.0, 10.0])
        world.step(DT)
        return cls(world, queue, positions, velocities)

    def frame_bulk(self, churn: int) -> None:
        world = self.world
        if churn:
            world.despawn_many(self.queue.pop(0))
            i = self.cursor
            self.cursor += churn
            ids = world.spawn_particles(
                self.positions[i : i + churn], self.velocities[i : i + churn], MASS, drags=DRAG
            )
            self.queue.append(ids)
        world.step(DT)

    def frame_single(self, churn: int) -> None:
        world = self.world
        if churn:
            for entity in self.queue.pop(0).tolist():
                world.despawn(entity)
            i = self.cursor
            self.cursor += churn
            made = [
                world.spawn(Position(p), Velocity(v), Mass(MASS), Drag(*DRAG))
                for p, v in zip(self.positions[i : i + churn], self.velocities[i : i + churn],
                                strict=True)
            ]  # fmt: skip
            self.queue.append(np.array(made))
        world.step(DT)


def timed(frame: Callable[[], None], frames: int) -> tuple[float, float]:
    """CPU and wall seconds per frame over ``frames`` frames."""
    cpu, wall = time.process_time(), time.perf_counter()
    for _ in range(frames):
        frame()
    return (time.process_time() - cpu) / frames, (time.perf_counter() - wall) / frames


def churn_ratio(
    live: int, churn: int, blocks: int, frames: int, single: bool, rods: int = 0
) -> dict[str, float]:
    """Median CPU and wall time per frame, churning and still, and their ratio."""
    total = blocks * frames + frames
    moving = Fountain.make(live, churn, total, rods=rods)
    still = Fountain.make(live, 0, 1, rods=rods)
    step = moving.frame_single if single else moving.frame_bulk
    timed(lambda: step(churn), frames)  # warm up: compile, fill the free list
    timed(lambda: still.frame_bulk(0), frames)
    results: dict[str, list[float]] = {"cpu": [], "wall": [], "still_cpu": [], "still_wall": []}
    gc.disable()
    try:
        for _ in range(blocks):
            cpu, wall = timed(lambda: step(churn), frames)
            still_cpu, still_wall = timed(lambda: still.frame_bulk(0), frames)
            for key, value in zip(results, (cpu, wall, still_cpu, still_wall), strict=True):
                results[key].append(value)
    finally:
        gc.enable()
    out = {key: statistics.median(values) for key, values in results.items()}
    spread = [c / s for c, s in zip(results["cpu"], results["still_cpu"], strict=True)]
    out["ratio"] = out["cpu"] / out["still_cpu"]
    out["ratio_min"], out["ratio_max"] = min(spread), max(spread)
    out["per_change_us"] = 1e6 * (out["cpu"] - out["still_cpu"]) / max(2 * churn, 1)
    return out


def cost_per_change(live: int, blocks: int, frames: int) -> tuple[float, float]:
    """The engine's fixed cost a frame and cost per change (s), fitted to the extra CPU time
    of 10, 100 and 1,000 spawns + despawns a frame (bulk) at ``live`` sparks."""
    churns = (10, 100, 1000)
    extra = [churn_ratio(live, c, blocks, frames, False) for c in churns]
    changes = np.array([2.0 * c for c in churns])
    cost = np.array([r["cpu"] - r["still_cpu"] for r in extra])
    slope, fixed = np.polyfit(changes, cost, 1)
    return float(fixed), float(slope)


def rss_bytes() -> int:
    with open(f"/proc/{os.getpid()}/statm") as stream:
        return int(stream.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def bulk_spawn(count: int) -> dict[str, float]:
    """Spawn ``count`` particles in one call, then take the first step (build included)."""
    positions = np.random.default_rng(3).normal(0.0, 1.0, (count, 3))
    gc.collect()
    before = rss_bytes()
    started = time.perf_counter()
    world = World()
    world.spawn_particles(positions, masses=1.0)
    world.particle_count()  # applied
    spawned = time.perf_counter()
    world.step(DT)
    stepped = time.perf_counter()
    after = rss_bytes()
    return {
        "spawn_rate": count / (spawned - started),
        "build_and_first_step": stepped - started,
        "bytes_per_particle": (after - before) / count,
    }


def parameter_edit(grid: int = 100, repeats: int = 200) -> float:
    """Seconds to edit one spring's stiffness and apply it before the next step (median)."""
    world = Cloth(grid).world()
    world.step(1 / 600)
    spring = world.component(int(world.view.springs.entities[grid]), Spring)
    times = []
    for k in range(repeats):
        started = time.perf_counter()
        spring.stiffness = 500.0 + k
        world.schedule  # noqa: B018  (whatever the next step would apply first)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=7, help="interleaved blocks (median)")
    parser.add_argument("--frames", type=int, default=60, help="frames per block")
    parser.add_argument("--quick", action="store_true", help="one table row per case, fewer blocks")
    args = parser.parse_args()
    blocks = 3 if args.quick else args.blocks
    print(f"motes dynamic-world benchmark: {blocks} blocks of {args.frames} frames, dt = 1/60 s")
    columns = ("churn ms", "still ms", "ratio", "spread", "us/change")
    widths = (9, 9, 7, 13, 10)
    print(f"{'case':<58} " + " ".join(f"{c:>{w}}" for c, w in zip(columns, widths, strict=True)))
    cases = [(10_000, 100, False, 0), (10_000, 100, True, 0), (50_000, 100, False, 0)]
    if not args.quick:
        cases += [(1_000, 1, False, 0), (10_000, 1, False, 0), (1_000, 100, False, 0)]
        cases += [(10_000, 100, False, 500)]
    for live, churn, single, rods in cases:
        r = churn_ratio(live, churn, blocks, args.frames, single, rods)
        way = "one at a time" if single else "bulk"
        beside = f", {rods} rods + a plane" if rods else ""
        label = f"{live:,} live{beside}, {churn} + {churn} a frame, {way}"
        spread = f"{r['ratio_min']:.2f}-{r['ratio_max']:.2f}"
        print(f"{label:<58} {1e3 * r['cpu']:9.3f} {1e3 * r['still_cpu']:9.3f} "
              f"{r['ratio']:6.2f}x {spread:>13} {r['per_change_us']:10.2f}")  # fmt: skip
    fixed, slope = cost_per_change(10_000, blocks, args.frames)
    print(f"engine cost of a changing frame (fit over 10, 100, 1,000 + as many a frame, 10,000 "
          f"live): {1e6 * fixed:.0f} us a frame + {1e6 * slope:.2f} us a change")  # fmt: skip
    bulk = bulk_spawn(1_000_000)
    print(f"bulk spawn rate, 1,000,000 particles: {bulk['spawn_rate'] / 1e6:.1f} M particles/s")
    print(f"build a 1,000,000-particle world and take its first step: "
          f"{bulk['build_and_first_step']:.3f} s")  # fmt: skip
    print(f"memory per bulk-spawned particle (RSS): {bulk['bytes_per_particle']:.0f} B")
    print(f"parameter edit before the next step, 19,800-spring cloth: "
          f"{1e6 * parameter_edit():.1f} us")  # fmt: skip


if __name__ == "__main__":
    main()
