"""``motes run``: validate a scene, simulate it, record it to a Rerun file that appears atomically.

Nothing is written before the scene and options are valid. The recording is written to a hidden
temporary file beside the output and renamed over it only when the stream is flushed and closed,
so a failed run never leaves a half-written file nor clobbers an existing one. A run that blows up
or is interrupted (Ctrl-C, SIGTERM) still keeps, at the output path, every frame recorded before
the stop, in a file that passes ``rerun rrd verify``.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rerun as rr

from motes.ecs.cli import live
from motes.ecs.cli.explain import report as explain_report
from motes.ecs.cli.layer_cost import layer_report
from motes.ecs.cli.progress import Progress
from motes.ecs.cli.status import Exit
from motes.ecs.errors import BlowUpError, SceneError
from motes.ecs.scene import builtin
from motes.ecs.scene.build import build_world
from motes.ecs.scene.schema import Scene, load_scene
from motes.ecs.stability import estimate
from motes.ecs.world import World
from motes.systems.record.recorder import RerunRecorder

REPLAYS_DIR = Path("replays")


class Interrupted(Exception):  # noqa: N818  (it is not an error: the user asked to stop)
    """Raised in the simulating thread when SIGTERM arrives (SIGINT raises KeyboardInterrupt)."""


def run_command(args: argparse.Namespace) -> int:
    """Carry out ``motes run`` for parsed ``args``; return the exit status."""
    scene, overrides = scene_with_overrides(args)
    out = None if args.no_record else output_path(args.out, scene)
    watch = live.watch_from(args)
    world, _ = build_world(scene)
    settings = effective_settings(scene, overrides)
    if args.explain:
        probe, _ = build_world(scene)
        print(explain_report(scene.name, probe, scene.settings.dt))
        print(layer_report(probe, scene))
    warning = stability_warning(world, scene)
    if out is None and watch is None:
        return simulate(world, scene, None, None)
    if watch is not None:
        live.start(watch, args.grpc_port)
    try:
        recording: AtomicRecording | live.LiveRecording
        if out is not None:
            recording = AtomicRecording(out, scene, settings, watch.sinks() if watch else None)
        else:
            assert watch is not None
            recording = live.LiveRecording(scene.text + repr(sorted(settings.items())), watch)
        s = scene.settings
        recorder = RerunRecorder(
            recording.stream, s.record_every, s.keyframe_every, s.record_layers,
            live=watch is not None,
        )  # fmt: skip
        world.add_system(recorder)
        recorder.begin(world, scene.text, settings)
        if warning:
            recorder.warn(warning)
        status = simulate(world, scene, recorder, recording)
    except BaseException:
        live.stop(watch)
        raise
    if status in (Exit.SIGINT, Exit.SIGTERM):
        live.stop(watch)  # the user asked to stop: the server too
    else:
        live.finish(watch)  # with --serve: serve the finished run until Ctrl-C
    return status


def stability_warning(world: World, scene: Scene) -> str | None:
    """Warn on stderr (and return the text) when dt is above the predicted stable limit."""
    prediction = estimate(world, scene.settings.dt)
    if prediction.stable:
        return None
    if prediction.dt_max == 0.0:
        advice = f"{prediction.integrator} is unstable on any undamped spring at any dt"
    else:
        advice = f"dt <= {prediction.dt_max:.4g} s would be stable"
    text = (
        f"warning: {scene.source}: dt = {prediction.dt:g} s exceeds the predicted stability "
        f"limit {prediction.dt_max:.4g} s of {prediction.integrator} ({prediction.limiting}, "
        f"omega_max <= {prediction.omega_max:.4g} rad/s): expect the run to blow up; {advice}"
    )
    print(text, file=sys.stderr)
    return text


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


def simulate(
    world: World,
    scene: Scene,
    recorder: RerunRecorder | None,
    recording: AtomicRecording | live.LiveRecording | None,
) -> int:
    """Step ``world`` through the scene's frames; report, keep the recording, return the status."""
    frames, dt = scene.settings.frames, scene.settings.dt
    progress = Progress(frames)
    started = time.perf_counter()
    status, message = Exit.OK, None
    try:
        with sigterm_raises():
            for done in range(1, frames + 1):
                world.step(dt)
                if done % 64 == 0:
                    progress.update(done)
    except BlowUpError as error:
        status, message = Exit.BLOW_UP, f"error: {scene.source}: {error}"
    except (KeyboardInterrupt, Interrupted) as error:
        kind = "SIGTERM" if isinstance(error, Interrupted) else "SIGINT"
        status = Exit.SIGTERM if isinstance(error, Interrupted) else Exit.SIGINT
        message = f"interrupted ({kind}) at frame {world.frame} of {frames}"
    finally:
        progress.finish()
        if recorder is not None and recording is not None:
            with signals_blocked():
                if message is not None:
                    recorder.warn(message, level="ERROR" if status == Exit.BLOW_UP else "WARN")
                recorder.close()
                recording.commit()
    elapsed = time.perf_counter() - started
    logged = recorder.frames_logged if recorder is not None else 0
    if message is not None:
        print(message, file=sys.stderr)
        if recording is not None:
            print(f"kept {logged} recorded frames in {recording.out}", file=sys.stderr)
        return status
    rate = frames / elapsed if elapsed > 0 else float("inf")
    print(
        f"{scene.name}: {frames} frames of {world.particle_count()} particles in {elapsed:.2f} s "
        f"({rate:.0f} frames/s)"
        + (f"; recorded {logged} frames to {recording.out or 'the viewer'}" if recording else "")
    )
    return Exit.OK


def output_path(argument: str | None, scene: Scene) -> Path:
    """The recording path: ``--out`` or ``replays/NAME.rrd``; checked before anything runs."""
    out = Path(argument) if argument else REPLAYS_DIR / f"{scene.name}.rrd"
    if out.is_dir():
        raise SceneError(f"--out {out}: is a directory")
    if out.suffix != ".rrd":
        raise SceneError(f"--out {out}: a Rerun recording must end in .rrd")
    if argument is None:
        out.parent.mkdir(parents=True, exist_ok=True)
    elif not out.parent.is_dir():
        raise SceneError(f"--out {out}: directory {out.parent} does not exist")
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


@contextmanager
def sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into :class:`Interrupted` in this (main) thread while the block runs."""

    def handler(signum: int, frame: Any) -> None:
        raise Interrupted()

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def signals_blocked() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the recording is being finished, so it is never cut short."""
    blocked = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class AtomicRecording:
    """A Rerun file stream written to a temporary file and renamed to ``out`` on :meth:`commit`."""

    def __init__(
        self, out: Path, scene: Scene, settings: dict[str, Any], sinks: list[Any] | None = None
    ) -> None:
        self.out = out
        self.temporary = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        key = scene.text + repr(sorted(settings.items()))
        recording_id = uuid.uuid5(uuid.NAMESPACE_URL, "motes:" + key)
        self.stream = rr.RecordingStream("motes", recording_id=recording_id, send_properties=False)
        self.stream.set_log_time_enabled(False)
        if sinks:  # also watched live (motes.ecs.cli.live)
            self.stream.set_sinks(rr.FileSink(str(self.temporary)), *sinks)
        else:
            self.stream.save(self.temporary)  # the recorder sends the blueprint
        self.committed = False

    def commit(self) -> None:
        """Flush and close the stream, then move the file into place."""
        if self.committed:
            return
        self.stream.flush()
        self.stream.disconnect()
        os.replace(self.temporary, self.out)
        self.committed = True
