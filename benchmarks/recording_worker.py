"""Where the recorder's worker should run: a thread of the simulating process, or a process?

Usage: ``python benchmarks/recording_worker.py [--grid 100] [--steps 2000] [--every 10 60]``.

A thread shares the GIL with the simulation; a process does not, but needs the state copied
across and a Rerun stream of its own. This measures what each costs the simulation: the G x G
cloth steps ``--steps`` times while a writer draws and logs the same frame (the recorder's
:class:`~motes.systems.record.writer.FrameWriter`, all layers, keyframes every 10) once per
``every`` steps' worth of the simulation's own time, in a thread of this process or in a
process of its own (started before the timing). Reported: the simulation's wall time and its
thread's CPU time, against the simulation alone, median of ``--repeats``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).parent))

DT = 1 / 600


# Removed when the process exits (a frame writer left running fills a disk quickly).
SCRATCH = tempfile.TemporaryDirectory(prefix="motes-bench-")


def writer_setup(grid: int):
    """A cloth world stepped once, a snapshot of it and a writer logging to a temporary file."""
    import rerun as rr
    import scenes
    from motes_runner import MotesRunner

    from motes.systems.record.figure import Figure
    from motes.systems.record.snapshot import Ring
    from motes.systems.record.writer import LAYERS, FrameWriter, Strain

    world = MotesRunner(scenes.cloth(grid)).world
    world.step(DT)
    snapshot = Ring(1).take(world.view)
    snapshot.figure = Figure.of(world.view)
    stream = rr.RecordingStream("motes-bench")
    stream.save(Path(SCRATCH.name) / "worker.rrd")
    return world, snapshot, FrameWriter(stream, frozenset(LAYERS), Strain(0.05))


def write_at(snapshot, writer, period: float, stop, counter) -> None:
    """Draw and log a frame every ``period`` s (the recorder's cadence) until ``stop``."""
    frame = 0
    while not stop.is_set():
        started = time.perf_counter()
        snapshot.frame, snapshot.keyframe = frame, frame % 10 == 0
        writer.write(snapshot)
        frame += 1
        counter.value += 1
        time.sleep(max(0.0, period - (time.perf_counter() - started)))
    writer.flush()


def child(grid: int, period: float, stop, counter, ready) -> None:
    numba.set_num_threads(1)
    _, snapshot, writer = writer_setup(grid)
    for _ in range(3):
        writer.write(snapshot)  # load the kernels before the timing
    ready.set()
    write_at(snapshot, writer, period, stop, counter)


class Count:
    value = 0


def simulate(world, steps: int) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.thread_time()
    world.run(steps, DT)
    return time.perf_counter() - wall, time.thread_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=100)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--every", type=int, nargs="+", default=[10, 60])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    numba.set_num_threads(1)  # what a recorder leaves the simulation of a 2-core machine
    world, snapshot, writer = writer_setup(args.grid)
    for _ in range(3):
        writer.write(snapshot)
    simulate(world, 200)
    alone = [simulate(world, args.steps) for _ in range(args.repeats)]
    base = statistics.median(w for w, _ in alone)
    step = base / args.steps
    print(f"cloth {args.grid} x {args.grid}, {args.steps} steps alone: {base:.3f} s, "
          f"{1e3 * step:.3f} ms a step")  # fmt: skip
    context = multiprocessing.get_context("spawn")
    for every in args.every:
        period = every * step
        for where in ("thread", "process"):
            runs, frames = [], []
            for _ in range(args.repeats):
                if where == "thread":
                    stop, counter = threading.Event(), Count()
                    worker = threading.Thread(
                        target=write_at, args=(snapshot, writer, period, stop, counter)
                    )
                    worker.start()
                else:
                    stop, ready = context.Event(), context.Event()
                    counter = context.Value("i", 0)
                    worker = context.Process(
                        target=child, args=(args.grid, period, stop, counter, ready)
                    )
                    worker.start()
                    ready.wait()
                begun = counter.value
                runs.append(simulate(world, args.steps))
                frames.append(counter.value - begun)
                stop.set()
                worker.join()
            wall = statistics.median(w for w, _ in runs)
            cpu = statistics.median(c for _, c in runs)
            base_cpu = statistics.median(c for _, c in alone)
            print(
                f"  every {every} steps, writer in a {where}: simulation {wall:.3f} s (x"
                f"{wall / base:.2f}), its thread's CPU {cpu:.3f} s (x{cpu / base_cpu:.2f}), "
                f"{statistics.median(frames):.0f} frames logged"
            )


if __name__ == "__main__":
    main()
