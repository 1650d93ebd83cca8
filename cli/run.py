"""``motes run``: validate a scene, simulate it, record it to a Rerun file that appears atomically.

Nothing is written before the scene and options are valid. The recording is written to a hidden
temporary file beside the output and moved into place only once the stream is closed and checked
complete (:mod:`motes.cli.output`). The rule for runs that do not complete:

- A run that blows up (exit 3), is interrupted (SIGINT 130, SIGTERM 143) or stops at
  ``--max-bytes`` (exit 2) never replaces an existing file. With nothing at the output path its
  partial recording (every frame recorded before the stop, a file that passes
  ``rerun rrd verify``) goes to the output path; with a file there it goes beside it as
  ``NAME.partial.rrd`` (replacing an older partial), and the one-line message says where.
- A write error (a full disk: exit 2) keeps nothing: the temporary file is removed, the output
  untouched, and the message names the path and the cause.

Any number of SIGINT / SIGTERM at any moment leave either the previous file untouched or a
complete new file (:mod:`motes.cli.signals`): while the recording is open a signal only asks
the loop to stop; a signal after the last frame leaves the completed recording in place and
exits 130 / 143.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motes.cli import live, signals
from motes.cli.explain import achieved_clause
from motes.cli.explain import report as explain_report
from motes.cli.layer_cost import layer_report
from motes.cli.output import AtomicRecording, OutputError, describe_bytes
from motes.cli.progress import Progress
from motes.cli.status import Exit, one_line
from motes.ecs.errors import BlowUpError, SceneError
from motes.ecs.stability import estimate
from motes.ecs.world import World
from motes.scene import builtin
from motes.scene.build import build_world
from motes.scene.schema import Scene, load_scene
from motes.systems.guard import check_initial_state
from motes.systems.record.layers import static_geometry_problem
from motes.systems.record.layout import MAX_SIM_TIME_S
from motes.systems.record.recorder import STATIC_BYTES, RerunRecorder, estimated_frame_bytes

REPLAYS_DIR = Path("replays")
DEFAULT_MAX_BYTES = 2_000_000_000
"""``--max-bytes`` default: 2 GB, more than any built-in scene records (a few hundred kB to a
few MB) and about what the Rerun viewer holds comfortably in memory."""


@dataclass
class Stop:
    """Why a run stopped before its last frame, or after it: status and the one-line message."""

    status: Exit
    message: str


def run_command(args: argparse.Namespace) -> int:
    """Carry out ``motes run`` for parsed ``args``; return the exit status."""
    with signals.interruptible():  # until the recording opens: see motes.cli.signals
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    scene, overrides = scene_with_overrides(args)
    out = None if args.no_record else output_path(args.out, scene)
    watch = live.watch_from(args)
    world, _ = build_world(scene)
    check_initial_state(world.view, scene.source)
    if out is not None or watch is not None:
        check_recordable(world, scene)
    settings = effective_settings(scene, overrides)
    if args.explain:
        probe, _ = build_world(scene)
        print(explain_report(scene.name, probe, scene.settings.dt))
        print(layer_report(probe, scene))
    limit = getattr(args, "max_bytes", DEFAULT_MAX_BYTES)
    if out is not None:
        check_size(world, scene, limit, args.explain)
    warning = stability_warning(world, scene)
    with signals.StopRequests() as stops:
        if out is None and watch is None:
            return simulate(world, scene, stops)
        if watch is not None:
            live.start(watch, args.grpc_port)
        try:
            status = record_and_simulate(world, scene, settings, stops, out, watch, warning, limit)
        except BaseException:
            live.stop(watch)
            raise
    if status in (Exit.SIGINT, Exit.SIGTERM):
        live.stop(watch)  # the user asked to stop: the server too
    else:
        live.finish(watch)  # with --serve: serve the finished run until Ctrl-C
    return status


def record_and_simulate(
    world: World,
    scene: Scene,
    settings: dict[str, Any],
    stops: signals.StopRequests,
    out: Path | None,
    watch: live.Watch | None,
    warning: str | None,
    limit: int,
) -> int:
    """Open the recording (the file at ``out``, and the viewer of ``watch``), then simulate."""
    key = scene.text + repr(sorted(settings.items()))
    recording: AtomicRecording | live.LiveRecording
    if out is not None:
        recording = AtomicRecording(out, key, watch.sinks() if watch else None)
    else:
        assert watch is not None
        recording = live.LiveRecording(key, watch)
    try:
        s = scene.settings
        recorder = RerunRecorder(
            recording.stream, s.record_every, s.keyframe_every, s.record_layers,
            live=watch is not None,
        )  # fmt: skip
        world.add_system(recorder)
        with signals.blocked():  # the recorder's worker inherits the blocked mask
            recorder.begin(world.view, scene.text, settings)
        if warning:
            recorder.warn(warning)
    except BaseException:
        recording.abandon()
        raise
    return simulate(world, scene, stops, recorder, recording, limit)


def scene_with_overrides(args: argparse.Namespace) -> tuple[Scene, dict[str, Any]]:
    """The scene named by ``args.scene`` with the command line's settings applied."""
    scene = load_scene(builtin.resolve(args.scene))
    overrides = {
        "frames": args.frames,
        "dt": args.dt,
        "integrator": args.integrator,
        "record_every": args.record_every,
        "tolerance": getattr(args, "tolerance", None),
        "keyframe_every": getattr(args, "keyframe_every", None),
        "record_layers": getattr(args, "layers", None),
    }
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return scene.with_settings(**overrides), overrides


def check_recordable(world: World, scene: Scene) -> None:
    """SceneError unless everything the recording will hold fits it: the simulated time on the
    ``sim_time`` timeline (int64 nanoseconds) and the static geometry in float32."""
    s = scene.settings
    span = s.dt * s.frames
    if not span <= MAX_SIM_TIME_S:
        raise SceneError(
            f"{scene.source}: [world]: dt: the run spans dt x frames = {span:.3g} s, beyond the "
            f"{MAX_SIM_TIME_S:.3g} s a recording's sim_time holds (int64 ns); "
            "use a smaller dt, fewer frames or --no-record"
        )
    problem = static_geometry_problem(world.view)
    if problem is not None:
        raise SceneError(f"{scene.source}: {problem}")


def check_size(world: World, scene: Scene, limit: int, explain: bool) -> None:
    """Refuse, before anything runs, a recording expected to exceed ``limit`` bytes (0: none);
    with ``--explain`` print the expected size."""
    s = scene.settings
    recorded = s.frames // s.record_every + 1
    per_frame = estimated_frame_bytes(world.view, s.record_layers, s.keyframe_every)
    total = STATIC_BYTES + len(scene.text.encode()) + per_frame * recorded
    expected = f"about {describe_bytes(total)} ({describe_bytes(per_frame)} a frame x {recorded} "
    expected += "recorded frames)"
    if explain:
        print(f"recording: {expected}")
    if limit and total > limit:
        raise SceneError(
            f"--max-bytes {describe_bytes(limit)}: the recording of {scene.name} would take "
            f"{expected}; pass a larger --max-bytes (0: no limit), --record-every K or --no-record"
        )


def stability_warning(world: World, scene: Scene) -> str | None:
    """Warn on stderr (and return the text) when dt is above the predicted stable limit."""
    prediction = estimate(world.view, scene.settings.dt)
    if prediction.stable:
        return None
    text = f"warning: {scene.source}: {prediction.warning()}"
    print(one_line(text), file=sys.stderr)
    return text


def simulate(
    world: World,
    scene: Scene,
    stops: signals.StopRequests,
    recorder: RerunRecorder | None = None,
    recording: AtomicRecording | live.LiveRecording | None = None,
    limit: int = 0,
) -> int:
    """Step ``world`` through the scene's frames, stopping early on a blow-up, a signal, a write
    error or ``limit`` bytes; finish the recording; report in one line; return the status."""
    frames, dt = scene.settings.frames, scene.settings.dt
    progress = Progress(frames)
    started = time.perf_counter()
    stop = None
    try:
        for done in range(1, frames + 1):
            stop = stop_request(world, scene, stops, recording, limit)
            if stop is not None:
                break
            world.step(dt)
            if done % 64 == 0:
                progress.update(done)
    except BlowUpError as error:
        stop = Stop(Exit.BLOW_UP, f"error: {scene.source}: {error}")
    except BaseException:
        if recording is not None:
            recording.abandon()
        raise
    finally:
        progress.finish()
    elapsed = time.perf_counter() - started
    completed = stop is None and world.frame == frames
    where, out, logged = None, None, 0
    if recorder is not None and recording is not None:
        where = finish_recording(recorder, recording, stop, completed)
        out, logged = recording.out, recorder.frames_logged
    if stop is None and stops.requested:  # a signal after the last frame: the run is complete
        name = signals.signal_name(stops.first or signal.SIGINT)
        stop = Stop(interrupted_status(stops), f"interrupted ({name}) after the last frame")
    return report(world, scene, stop, logged, where, out, completed, elapsed)


def stop_request(
    world: World,
    scene: Scene,
    stops: signals.StopRequests,
    recording: AtomicRecording | live.LiveRecording | None,
    limit: int,
) -> Stop | None:
    """Why the run should stop before its next step, or None (checked every step: cheap)."""
    if stops.requested:
        name = signals.signal_name(stops.first or signal.SIGINT)
        frames = scene.settings.frames
        message = f"interrupted ({name}) at frame {world.frame} of {frames}"
        return Stop(interrupted_status(stops), message)
    if recording is None:
        return None
    if recording.error is not None:
        return Stop(Exit.BAD_INPUT, "write error")  # finish() raises the OutputError
    if limit and recording.written > limit:
        return Stop(
            Exit.BAD_INPUT,
            f"error: {recording.out}: the recording reached --max-bytes {describe_bytes(limit)} "
            f"at frame {world.frame} of {scene.settings.frames}",
        )
    return None


def interrupted_status(stops: signals.StopRequests) -> Exit:
    return Exit.SIGTERM if stops.first == signal.SIGTERM else Exit.SIGINT


def finish_recording(
    recorder: RerunRecorder,
    recording: AtomicRecording | live.LiveRecording,
    stop: Stop | None,
    completed: bool,
) -> Path | None:
    """Log the stop in the recording, close it and move it into place; return where it went
    (None: to a viewer only)."""
    try:
        if stop is not None:
            recorder.warn(stop.message, level="ERROR" if stop.status == Exit.BLOW_UP else "WARN")
        recorder.close()
    except BaseException:
        recording.abandon()
        raise
    return recording.finish(completed)


def report(
    world: World,
    scene: Scene,
    stop: Stop | None,
    logged: int,
    where: Path | None,
    out: Path | None,
    completed: bool,
    elapsed: float,
) -> int:
    """Print the run's one line (stdout on success, stderr otherwise); return the status."""
    if where is None:
        kept = f"; recorded {logged} frames to the viewer" if logged else ""
    elif completed:
        kept = f"; recorded {logged} frames to {where}"
    else:
        kept = f"; kept {logged} recorded frames in {where}"
        if out is not None and where != out:
            kept += f" ({out} is untouched)"
    if stop is not None:
        print(one_line(stop.message + kept), file=sys.stderr)
        return stop.status
    frames = scene.settings.frames
    rate = frames / elapsed if elapsed > 0 else float("inf")
    head = f"{scene.name}: {frames} frames of {world.particle_count()} particles in {elapsed:.2f} s"
    print(one_line(f"{head} ({rate:.0f} frames/s){achieved_clause(world)}{kept}"))
    return Exit.OK


def output_path(argument: str | None, scene: Scene) -> Path:
    """The recording path: ``--out`` or ``replays/NAME.rrd``; checked before anything runs."""
    if argument is not None and not argument.strip():
        raise SceneError(f"--out {argument!r}: empty; name a .rrd file")
    out = Path(argument) if argument else REPLAYS_DIR / f"{scene.name}.rrd"
    if out.suffix != ".rrd":
        raise SceneError(f"--out {out}: a Rerun recording must end in .rrd")
    try:
        if out.is_dir():
            raise SceneError(f"--out {out}: is a directory")
        if argument is None:
            out.parent.mkdir(parents=True, exist_ok=True)
        elif not out.parent.is_dir():
            raise SceneError(f"--out {out}: directory {out.parent} does not exist")
    except OSError as error:
        raise OutputError(f"--out {out}: {error.strerror or error}") from None
    return out


def effective_settings(scene: Scene, overrides: dict[str, Any]) -> dict[str, Any]:
    """What a replay needs besides the scene text: the settings used and the overrides given."""
    s = scene.settings
    return {
        "scene": scene.name,
        "source": scene.source,
        "dt": s.dt,
        "frames": s.frames,
        "integrator": s.integrator,
        "record_every": s.record_every,
        "tolerance": s.tolerance,
        "keyframe_every": s.keyframe_every,
        "record_layers": list(s.record_layers),
        "gravity": list(s.gravity),
        "overrides": overrides,
    }
