"""``motes replay FILE... [--from FRAME]``: re-simulate recordings and compare (see
:mod:`motes.ecs.replay.replay`); several files (or ``--scheduler``/``--workers``) make a batch
run as tasks (see :mod:`motes.ecs.cli.replay_batch`)."""

from __future__ import annotations

import argparse

from motes.ecs.cli.status import Exit
from motes.ecs.replay.reader import RecordingError, read_recording
from motes.ecs.replay.replay import ReplayResult, replay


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


def result_line(path: str, result: ReplayResult) -> str:
    """One line: identical or where it first differs, and what was compared."""
    span = f"frames {result.first_frame}..{result.last_frame}"
    largest = f"largest deviation {result.max_deviation:.3g}"
    summary = f"compared {result.frames_compared} frames ({span}); {largest}"
    if result.identical:
        return f"{path}: identical: {summary}"
    m = result.mismatch
    assert m is not None
    return (
        f"{path}: differs: first at frame {m.frame}, particle {m.name!r} (row {m.row}): "
        f"{m.quantity} off by {m.deviation:.3g}; {summary}"
    )
