"""``motes run``: validate a scene, simulate it, record it to a Rerun file that appears atomically.

Nothing is written before the scene and options are valid. The recording is written to a hidden
temporary file beside the output and renamed over it only when the stream is flushed and closed,
so a failed run never leaves a half-written file nor clobbers an existing one. A run that blows up
or is interrupted still keeps, at the output path, every frame recorded before the stop.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import rerun as rr

from ecs import builtin
from ecs.errors import BlowUpError, SceneError
from ecs.scene import Scene, build_world, load_scene
from systems.record import RerunRecorder

REPLAYS_DIR = Path("replays")


def run_command(args: argparse.Namespace) -> int:
    """Carry out ``motes run`` for parsed ``args``; return the exit status."""
    scene = load_scene(builtin.resolve(args.scene))
    overrides = {
        "frames": args.frames,
        "dt": args.dt,
        "integrator": args.integrator,
        "record_every": args.record_every,
    }
    scene = scene.with_settings(**overrides)
    out = None if args.no_record else output_path(args.out, scene)
    world, _ = build_world(scene)
    settings = effective_settings(scene, {k: v for k, v in overrides.items() if v is not None})
    recording = None if out is None else AtomicRecording(out, scene, settings)
    if recording is not None:
        recorder = RerunRecorder(recording.stream, scene.settings.record_every)
        world.add_system(recorder)
        recorder.begin(world, scene.text, settings)
    started = time.perf_counter()
    try:
        world.run(scene.settings.frames, scene.settings.dt)
    except BlowUpError as error:
        print(f"error: {scene.source}: {error}", file=sys.stderr)
        if recording is not None:
            recording.commit()
            print(f"kept {recorder.frames_logged} recorded frames in {out}", file=sys.stderr)
        return 3
    except BaseException:
        if recording is not None:
            recording.commit()
        raise
    elapsed = time.perf_counter() - started
    if recording is not None:
        recording.commit()
    frames = scene.settings.frames
    rate = frames / elapsed if elapsed > 0 else float("inf")
    where = f"; recorded {recorder.frames_logged} frames to {out}" if recording else ""
    count = world.particle_count()
    print(f"{scene.name}: {frames} frames of {count} particles in {elapsed:.2f} s", end="")
    print(f" ({rate:.0f} frames/s){where}")
    return 0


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
        "gravity": list(s.gravity),
        "overrides": overrides,
    }


class AtomicRecording:
    """A Rerun file stream written to a temporary file and renamed to ``out`` on :meth:`commit`."""

    def __init__(self, out: Path, scene: Scene, settings: dict[str, Any]) -> None:
        self.out = out
        self.temporary = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        key = scene.text + repr(sorted(settings.items()))
        recording_id = uuid.uuid5(uuid.NAMESPACE_URL, "motes:" + key)
        self.stream = rr.RecordingStream("motes", recording_id=recording_id, send_properties=False)
        self.stream.set_log_time_enabled(False)
        self.stream.save(self.temporary)
        self.committed = False

    def commit(self) -> None:
        """Flush and close the stream, then move the file into place."""
        if self.committed:
            return
        self.stream.flush()
        self.stream.disconnect()
        os.replace(self.temporary, self.out)
        self.committed = True
