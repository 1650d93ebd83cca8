"""``motes replay FILE... [--from FRAME]``: re-simulate recordings and compare (see
:mod:`motes.replay.replay`); several files (or ``--scheduler``/``--workers``) make a batch
run as tasks (see :mod:`motes.cli.replay_batch`)."""

from __future__ import annotations

import argparse

from motes.cli.replay_lines import result_line
from motes.cli.status import Exit
from motes.replay.reader import read_recording
from motes.replay.replay import replay


def replay_command(args: argparse.Namespace) -> int:
    """``motes replay FILE [--from FRAME]``: 0 identical, 1 different, 2 unreadable, without a
    scene, or ``--from`` before the first keyframe or past the last frame."""
    files = args.file if isinstance(args.file, list) else [args.file]
    if len(files) > 1 or getattr(args, "scheduler", None) or getattr(args, "workers", None):
        from motes.cli.replay_batch import batch_command

        return batch_command(files, args)
    args.file = files[0]
    result = replay(read_recording(args.file, verify=True), args.from_frame)
    print(result_line(args.file, result))
    return Exit.OK if result.identical else Exit.DIFFERS
