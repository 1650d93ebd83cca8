"""``motes replay FILE [--from FRAME]``: re-simulate a recording and compare (see
:mod:`motes.ecs.replay.replay`)."""

from __future__ import annotations

import argparse

from motes.ecs.cli.status import Exit
from motes.ecs.replay.reader import RecordingError, read_recording
from motes.ecs.replay.replay import replay


def replay_command(args: argparse.Namespace) -> int:
    """``motes replay FILE [--from FRAME]``: 0 identical, 1 different, 2 unreadable or no scene."""
    recording = read_recording(args.file)
    if args.from_frame is not None and args.from_frame not in set(recording.frames.tolist()):
        raise RecordingError(f"{args.file}: --from {args.from_frame}: no such recorded frame")
    result = replay(recording, args.from_frame)
    span = f"frames {result.first_frame}..{result.last_frame}"
    largest = f"largest deviation {result.max_deviation:.3g}"
    summary = f"compared {result.frames_compared} frames ({span}); {largest}"
    if result.identical:
        print(f"{args.file}: identical: {summary}")
        return Exit.OK
    m = result.mismatch
    assert m is not None
    print(
        f"{args.file}: differs: first at frame {m.frame}, particle {m.name!r} (row {m.row}): "
        f"{m.quantity} off by {m.deviation:.3g}; {summary}"
    )
    return Exit.DIFFERS
