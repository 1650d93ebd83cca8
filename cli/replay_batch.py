"""``motes replay FILE FILE...``: a batch of replays as tasks (:mod:`motes.study.batch`).

One line per file in the order given, then ``N of M reproduce``. Exit 0 when all reproduce, 2
when any is unreadable, else 1 when any differs. ``--from`` applies to every file.
"""

from __future__ import annotations

import argparse

from motes.cli.pool_options import pool_for
from motes.cli.replay_lines import result_line
from motes.cli.status import Exit
from motes.cli.taskbar import TaskBar
from motes.study.batch import replay_all


def batch_command(files: list[str], args: argparse.Namespace) -> int:
    """Replay ``files`` on the pool ``args`` ask for; print; the exit status."""
    with pool_for(args) as pool, TaskBar("replay") as bar:
        outcomes = replay_all(files, args.from_frame, pool, bar)
    for outcome in outcomes:
        if outcome.result is None:
            reason = str(outcome.error).removeprefix(f"{outcome.path}: ")
            print(f"{outcome.path}: unreadable: {reason}")
        else:
            print(result_line(outcome.path, outcome.result))
    good = sum(o.reproduces for o in outcomes)
    print(f"{good} of {len(outcomes)} reproduce")
    if any(o.result is None for o in outcomes):
        return Exit.BAD_INPUT
    return Exit.OK if good == len(outcomes) else Exit.DIFFERS
