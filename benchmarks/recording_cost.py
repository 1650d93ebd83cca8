"""What recording costs: a 10,000-particle cloth stepped at 600 Hz, recorded at 60 Hz, vs not.

Usage: ``python benchmarks/recording_cost.py [--grid G] [--steps N] [--every K] [--repeats R]``.
Prints the run time with and without recording (median of R, same process), the overhead ratio,
and the recording cost per recorded frame. The issue's budget: at most +20 % at G = 100, K = 10.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import rerun as rr
import scenes
from motes_runner import MotesRunner

from motes.ecs import World
from motes.systems.record.layers import default_blueprint
from motes.systems.record.recorder import RerunRecorder


def cloth(grid: int) -> World:
    """The benchmark cloth of :mod:`scenes` (G x G, k = 500 N/m, top corners pinned), built."""
    world = MotesRunner(scenes.cloth(grid)).world
    world.step(1 / 600)  # compile outside the timing
    return world


def timed_run(grid: int, steps: int, every: int | None, folder: Path) -> float:
    world = cloth(grid)
    recorder = None
    if every is not None:
        stream = rr.RecordingStream("motes-bench")
        stream.save(folder / "bench.rrd", default_blueprint=default_blueprint())
        recorder = RerunRecorder(stream, every)
        world.add_system(recorder)
        recorder.begin(world, "# benchmark cloth", {})
    started = time.perf_counter()
    world.run(steps, 1 / 600)
    if recorder is not None:
        recorder.close()
        recorder.stream.flush()
    elapsed = time.perf_counter() - started
    if recorder is not None:
        recorder.stream.disconnect()
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=100)
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        plain, recorded = [], []
        for _ in range(args.repeats):  # interleaved, so drift in machine load hits both alike
            plain.append(timed_run(args.grid, args.steps, None, Path(folder)))
            recorded.append(timed_run(args.grid, args.steps, args.every, Path(folder)))
    base, rec = statistics.median(plain), statistics.median(recorded)
    frames = args.steps // args.every + 1
    overhead = 100 * (rec / base - 1)
    per_frame_ms = 1e3 * (rec - base) / frames
    print(f"cloth G={args.grid} ({args.grid**2} particles), {args.steps} steps, every {args.every}")
    print(f"  without recording: {base:.3f} s   with: {rec:.3f} s   overhead: {overhead:+.1f} %")
    print(f"  recording cost: {per_frame_ms:.2f} ms per recorded frame ({frames} frames)")


if __name__ == "__main__":
    main()
