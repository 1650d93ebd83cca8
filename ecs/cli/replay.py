"""``motes replay FILE... [--from FRAME]``: re-simulate recordings and compare (see
:mod:`motes.ecs.replay.replay`); several files (or ``--scheduler``/``--workers``) make a batch
run as tasks (see :mod:`motes.ecs.cli.replay_batch`)."""

from __future__ import annotations

import argparse

from motes.ecs.cli.replay_lines import result_line
from motes.ecs.cli.status import Exit
from motes.ecs.replay.reader import RecordingError, read_recording
from motes.ecs.replay.replay import replay


def replay_command(args: argparse.Namespace) -> int:
    """``motes replay FILE [--from FRAME]``: 0 identical, 1 different, 2 unreadable or no scene."""
    files = args.file if isinstance(args.file, list) else [args.file]
    if len(files) > 1 or getattr(args, "scheduler", None) or getattr(args, "workers", None):
        from motes.ecs.cli.replay_batch import batch_command

        return batch_command(files, args)
    args.file = files[0]
    recording = read_recording(args.file)
    if args.from_frame is not None and args.from_frame not in set(recording.frames.tolist()):
        raise RecordingError(f"{args.file}: --from {args.from_frame}: no such recorded frame")
    result = replay(recording, args.from_frame)
    print(result_line(args.file, result))
    return Exit.OK if result.identical else Exit.DIFFERS
