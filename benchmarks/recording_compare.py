"""The recorder of whichever motes is imported, measured as recording_cost.py measures it in one
process: to compare this release's recorder with an older one under the same conditions.

Usage (the older release installed beside, without dependencies, and put first on the path)::

    git archive 3389471 | tar -x -C /tmp/old
    pip install --no-deps --target /tmp/oldsite /tmp/old
    PYTHONPATH=/tmp/oldsite python benchmarks/recording_compare.py 100 3000 5   # before
    python benchmarks/recording_compare.py 100 3000 5                           # now

Arguments: the cloth's grid G, the steps, the repeats. It uses only what both recorders have
(``RerunRecorder(stream, every)``, ``begin``, ``log_frame``, ``close``), so the older one's
defaults apply to it (the exact state on every recorded frame) and this one's to it (every
10th). Printed per ``every`` of 10 and 60: CPU per recorded frame beyond the unrecorded run,
the run's wall time over the unrecorded one, the simulation thread's time in ``log_frame``
(median and mean) and the bytes per recorded frame, medians (min-max) of the repeats.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import rerun as rr
import scenes
from motes_runner import MotesRunner

import motes
from motes.systems.record.recorder import RerunRecorder

DT = 1 / 600


def cloth(grid: int):
    world = MotesRunner(scenes.cloth(grid)).world
    world.step(DT)
    return world


def timed(world, steps: int, every: int | None, path: Path):
    spent: list[float] = []
    recorder = None
    if every:
        stream = rr.RecordingStream("motes-bench")
        stream.save(path)
        recorder = RerunRecorder(stream, every)
        world.add_system(recorder)
        recorder.begin(world.view, "# benchmark cloth", {})
        log_frame = recorder.log_frame

        def timed_log(w) -> None:
            started = time.perf_counter()
            log_frame(w)
            spent.append(time.perf_counter() - started)

        recorder.log_frame = timed_log
    cpu, wall = time.process_time(), time.perf_counter()
    world.run(steps, DT)
    if recorder is not None:
        recorder.close()
        recorder.stream.flush()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if recorder is not None:
        recorder.stream.disconnect()
    return wall, cpu, spent, path.stat().st_size if every else 0


def main() -> None:
    grid, steps, repeats = (int(a) for a in sys.argv[1:4])
    numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS - 1))  # as while recording
    with tempfile.TemporaryDirectory(prefix="motes-bench-") as name:
        compare(grid, steps, repeats, Path(name))


def compare(grid: int, steps: int, repeats: int, folder: Path) -> None:
    """Plain against recorded runs of the cloth, every 10th and 60th step."""
    print(f"motes from {next(iter(motes.__path__))}")
    for every in (10, 60):
        plain, recorded = [], []
        for _ in range(repeats):
            plain.append(timed(cloth(grid), steps, None, folder / "plain.rrd"))
            recorded.append(timed(cloth(grid), steps, every, folder / "recorded.rrd"))
        frames = len(recorded[0][2])
        pairs = list(zip(plain, recorded, strict=True))
        cpu = sorted(1e3 * (r[1] - p[1]) / frames for p, r in pairs)
        ratio = sorted(r[0] / p[0] for p, r in pairs)
        inside = [1e3 * t for r in recorded for t in r[2]]
        print(
            f"cloth {grid} every {every} ({frames} frames): CPU per frame "
            f"{statistics.median(cpu):.2f} ms ({cpu[0]:.2f}-{cpu[-1]:.2f}); wall "
            f"x{statistics.median(ratio):.2f} ({ratio[0]:.2f}-{ratio[-1]:.2f}); simulation "
            f"thread median {statistics.median(inside):.3f}, mean {statistics.fmean(inside):.3f} "
            f"ms; {recorded[-1][3] / (frames + 1) / 1e3:.0f} KB per frame"
        )


if __name__ == "__main__":
    main()
