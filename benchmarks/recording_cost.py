"""What recording costs: the G x G cloth (benchmarks/scenes.py) stepped at 600 Hz, recorded vs not.

Usage::

    python benchmarks/recording_cost.py [--grid 100] [--steps 3000] [--every 10 60]
        [--keyframe-every 10] [--repeats 3] [--run-steps 30000] [--small-grid 32] [--quick]

In one process, for each K of ``--every``, runs without and with a recorder (frame 0 and every
K-th step, the exact state on every ``--keyframe-every``-th recorded frame) interleaved, and
reports per recorded frame: the CPU time of all threads beyond the unrecorded run's, the wall
time the simulation thread spends in the recorder (what a game loop feels), the bytes written,
and the run's wall time over the unrecorded one. Then the same through ``motes run`` as a user
runs it (a scene file written by ``world.to_scene()``, ``--record-every 60`` against
``--no-record``, start-up measured with ``--frames 0`` and subtracted; with numba's default
thread count, as a user runs it, and with one thread), the same in-process
figures for a ``--small-grid`` cloth (1,024 particles), and the fixed cost per recorded frame of
the 10-particle built-in bridge. Medians over the repeats, with the spread (min-max).

In one process both runs use the kernels' thread count a recorder leaves the simulation (one
fewer than the cores), so that the comparison is of the recording alone; ``motes run`` runs as
a user's would, with the default.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import rerun as rr
import scenes
from motes_runner import MotesRunner

from motes.ecs import World, WorldView
from motes.scene.build import build_world
from motes.scene.builtin import scene_path
from motes.scene.schema import load_scene
from motes.systems.record.recorder import RerunRecorder

DT = 1 / 600


@dataclass
class Run:
    """One run: wall and CPU time (s), and for a recorded one the recorded frames, the wall time
    (s) the simulation thread spent in the recorder per frame and the file's bytes."""

    wall: float
    cpu: float
    frames: int = 0
    in_recorder: list[float] = field(default_factory=list)
    nbytes: int = 0


def cloth(grid: int) -> World:
    world = MotesRunner(scenes.cloth(grid)).world
    world.step(DT)  # compile and build outside the timing
    return world


def timed(world: World, steps: int, every: int | None, keyframes: int, path: Path) -> Run:
    recorder = None
    spent: list[float] = []
    if every is not None:
        stream = rr.RecordingStream("motes-bench")
        stream.save(path)
        recorder = RerunRecorder(stream, every, keyframes)
        world.add_system(recorder)
        recorder.begin(world.view, None, {})
        log_frame = recorder.log_frame

        def timed_log(w: WorldView) -> None:
            started = time.perf_counter()
            log_frame(w)
            spent.append(time.perf_counter() - started)

        recorder.log_frame = timed_log  # type: ignore[method-assign]
    cpu, wall = time.process_time(), time.perf_counter()
    world.run(steps, DT)
    if recorder is not None:
        recorder.close()
        recorder.stream.flush()
    run = Run(time.perf_counter() - wall, time.process_time() - cpu)
    if recorder is not None:
        recorder.stream.disconnect()
        run.frames, run.in_recorder, run.nbytes = len(spent), spent, path.stat().st_size
    return run


def in_process(make, steps: int, every: int, keyframes: int, repeats: int, folder: Path) -> dict:
    """Interleaved plain and recorded runs of fresh worlds; the per-frame figures."""
    plain, recorded = [], []
    for _ in range(repeats):
        plain.append(timed(make(), steps, None, keyframes, folder / "plain.rrd"))
        recorded.append(timed(make(), steps, every, keyframes, folder / "rec.rrd"))
    frames = recorded[0].frames
    cpu = [1e3 * (r.cpu - p.cpu) / frames for p, r in zip(plain, recorded, strict=True)]
    ratio = [r.wall / p.wall for p, r in zip(plain, recorded, strict=True)]
    inside = [1e3 * t for r in recorded for t in r.in_recorder]
    return {
        "every": every,
        "recorded_frames": frames,
        "cpu_ms": spread(cpu),
        "wall_ratio": spread(ratio),
        "sim_thread_ms_median": statistics.median(inside),
        "sim_thread_ms_mean": statistics.fmean(inside),
        "sim_thread_ms_p90": statistics.quantiles(inside, n=10)[-1],
        "kb_per_frame": recorded[-1].nbytes / (frames + 1) / 1e3,
        "plain_wall_s": spread([p.wall for p in plain]),
    }


def spread(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def through_motes_run(
    grid: int, steps: int, every: int, repeats: int, folder: Path, threads: int | None = None
) -> dict:
    """``motes run`` of the cloth's scene file: (recorded - start-up) / (plain - start-up),
    with numba's default thread count or ``threads``."""
    env = dict(os.environ) | ({"NUMBA_NUM_THREADS": str(threads)} if threads else {})
    scene = folder / f"cloth-{grid}.toml"
    scene.write_text(MotesRunner(scenes.cloth(grid)).world.to_scene(dt=DT, frames=steps))
    base = [sys.executable, "-m", "motes", "run", str(scene)]
    recorded = [*base, "--record-every", str(every), "--out", str(folder / "run.rrd")]
    plain = [*base, "--no-record"]

    def seconds(command: list[str], frames: int) -> float:
        started = time.perf_counter()
        subprocess.run(
            [*command, "--frames", str(frames)], check=True, capture_output=True, env=env
        )
        return time.perf_counter() - started

    seconds(plain, 10)  # load numba's cache once
    rows = []
    for _ in range(repeats):
        row = {}
        for name, command in (("plain", plain), ("recorded", recorded)):
            row[name] = seconds(command, steps) - seconds(command, 0)
        rows.append(row)
    ratio = [r["recorded"] / r["plain"] for r in rows]
    shown = threads or "default"
    return {
        "every": every,
        "steps": steps,
        "threads": shown,
        "wall_ratio": spread(ratio),
        "runs": rows,
    }


def bridge_cost(repeats: int, folder: Path) -> dict:
    """The built-in bridge (10 particles), 1,000 steps recorded every 2nd: 501 frames."""
    scene = load_scene(scene_path("bridge"))

    def make() -> World:
        world, _ = build_world(scene)
        world.step(scene.settings.dt)
        return world

    plain, recorded = [], []
    for _ in range(repeats):
        plain.append(timed(make(), 1000, None, 10, folder / "p.rrd"))
        recorded.append(timed(make(), 1000, 2, 10, folder / "b.rrd"))
    per = [1e3 * (r.wall - p.wall) / r.frames for p, r in zip(plain, recorded, strict=True)]
    cpu = [1e3 * (r.cpu - p.cpu) / r.frames for p, r in zip(plain, recorded, strict=True)]
    return {"recorded_frames": recorded[0].frames, "wall_ms": spread(per), "cpu_ms": spread(cpu)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=100)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--every", type=int, nargs="+", default=[10, 60])
    parser.add_argument("--keyframe-every", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--run-steps", type=int, default=30000)
    parser.add_argument("--small-grid", type=int, default=32)
    parser.add_argument("--quick", action="store_true", help="in-process cloth only")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    load = Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?"
    results: dict = {
        "machine": f"{platform.machine()}, {numba.config.NUMBA_NUM_THREADS} cores, load {load}",
        "python": platform.python_version(),
        "rerun": rr.__version__,
        "args": {k: v for k, v in vars(args).items() if k != "json"},
    }
    numba.set_num_threads(max(1, numba.config.NUMBA_NUM_THREADS - 1))  # as while recording
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        for key, grid in (("cloth", args.grid), ("small", args.small_grid)):
            if key == "small" and args.quick:
                continue
            results[key] = [
                in_process(
                    lambda g=grid: cloth(g),
                    args.steps,
                    k,
                    args.keyframe_every,
                    args.repeats,
                    folder,
                )
                for k in args.every
            ]
        if not args.quick:
            results["motes_run"] = [
                through_motes_run(args.grid, args.run_steps, 60, args.repeats, folder, threads)
                for threads in (None, 1)
            ]
            results["bridge"] = bridge_cost(args.repeats, folder)
    print(report(results, args))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=asdict))


def report(results: dict, args: argparse.Namespace) -> str:
    """The figures as lines of markdown."""

    def span(s: dict, unit: str = "", digits: int = 2) -> str:
        return f"{s['median']:.{digits}f}{unit} ({s['min']:.{digits}f}-{s['max']:.{digits}f})"

    lines = [
        f"machine: {results['machine']}; Python {results['python']}, rerun-sdk {results['rerun']}"
    ]
    for key, grid in (("cloth", args.grid), ("small", args.small_grid)):
        if key not in results:
            continue
        lines += [
            "",
            f"cloth {grid} x {grid} ({grid * grid} particles, {2 * grid * (grid - 1)} springs), "
            f"{args.steps} steps at 600 Hz, keyframes every {args.keyframe_every}; median "
            f"(min-max) of {args.repeats}",
            "| record every | CPU per recorded frame | wall / unrecorded | simulation thread per "
            "frame: median, mean, p90 | bytes per frame |",
            "|---|---|---|---|---|",
        ]
        for row in results[key]:
            frames = f"{row['every']} ({row['recorded_frames']} frames)"
            inside = (
                f"{row['sim_thread_ms_median']:.3f}, {row['sim_thread_ms_mean']:.3f}, "
                f"{row['sim_thread_ms_p90']:.3f} ms"
            )
            lines.append(
                f"| {frames} | {span(row['cpu_ms'], ' ms')} | {span(row['wall_ratio'], 'x')} | "
                f"{inside} | {row['kb_per_frame']:.0f} KB |"
            )
    for run in results.get("motes_run", []):
        runs = ", ".join(f"{r['plain']:.2f} / {r['recorded']:.2f}" for r in run["runs"])
        lines += [
            "",
            f"motes run, cloth {args.grid} x {args.grid}, {run['steps']} steps, record every "
            f"{run['every']} (10 Hz), numba threads {run['threads']}, start-up subtracted: "
            f"wall / --no-record {span(run['wall_ratio'], 'x')}; runs without / with (s): {runs}",
        ]
    if "bridge" in results:
        bridge = results["bridge"]
        lines += [
            "",
            f"bridge (10 particles), {bridge['recorded_frames']} recorded frames: "
            f"{span(bridge['wall_ms'], ' ms', 3)} wall, {span(bridge['cpu_ms'], ' ms', 3)} CPU "
            "per recorded frame",
        ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
