"""``motes replay FILE... [--from FRAME]``: re-simulate recordings and compare (see
:mod:`motes.replay.replay`); several files (or ``--scheduler``/``--workers``) make a batch
run as tasks (see :mod:`motes.cli.replay_batch`). ``motes replay FILE --to-scene F --out
SCENE.toml`` writes the recorded world at frame F as a scene instead."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from motes.cli.replay_lines import result_line
from motes.cli.status import Exit
from motes.ecs.errors import MotesError
from motes.replay.reader import read_recording
from motes.replay.replay import recorded_scene, replay, world_at


def to_scene_command(files: list[str], frame: int, out: str | None) -> int:
    """``motes replay FILE --to-scene F --out SCENE.toml``: the played world at frame F (a save
    game, :func:`~motes.replay.replay.world_at`) as a scene that runs the recording's remaining
    frames; written whole or not at all."""
    if len(files) != 1 or not out:
        raise MotesError("--to-scene takes one recording and --out SCENE.toml")
    recording = read_recording(files[0], verify=True)
    settings = recorded_scene(recording).settings
    world = world_at(recording, frame)
    text = world.to_scene(dt=settings.dt, frames=max(settings.frames - frame, 0))
    target = Path(out)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        temporary.write_text(text, encoding="utf-8")
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)
    print(f"{target}: the world of {files[0]} at frame {frame}")
    return Exit.OK


def replay_command(args: argparse.Namespace) -> int:
    """``motes replay FILE [--from FRAME]``: 0 identical, 1 different, 2 unreadable, without a
    scene, or ``--from`` before the first keyframe or past the last frame."""
    files = args.file if isinstance(args.file, list) else [args.file]
    if getattr(args, "to_scene", None) is not None:
        return to_scene_command(files, args.to_scene, getattr(args, "out", None))
    if len(files) > 1 or getattr(args, "scheduler", None) or getattr(args, "workers", None):
        from motes.cli.replay_batch import batch_command

        return batch_command(files, args)
    args.file = files[0]
    result = replay(read_recording(args.file, verify=True), args.from_frame)
    print(result_line(args.file, result))
    return Exit.OK if result.identical else Exit.DIFFERS
