"""``motes tune SCENE --tolerance METRES``: the cheapest integrator and dt within an error
tolerance (:mod:`motes.study.tune`).

Exit 0 with a choice; 1 when nothing in the search meets the tolerance or the reference did not
converge (the reason on stderr, one line); 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

from motes.cli.pool_options import listed, pool_for
from motes.cli.status import Exit
from motes.cli.taskbar import TaskBar
from motes.scene import builtin
from motes.scene.schema import load_scene
from motes.study.tune import plan_tune, tune
from motes.study.tune_report import as_json, text


def tune_command(args: argparse.Namespace) -> int:
    """Search, print the answer (text or ``--json``); the exit status."""
    scene = load_scene(builtin.resolve(args.scene))
    setup = plan_tune(
        scene,
        args.scene,
        args.tolerance,
        args.horizon,
        args.energy,
        args.max_substeps,
        listed(args.integrators, "--integrators"),
    )
    with pool_for(args) as pool, TaskBar(f"tune {scene.name}") as bar:
        result = tune(setup, pool, bar)
    if args.json:
        print(json.dumps(as_json(result), sort_keys=True))
    else:
        print("\n".join(text(result)))
    if result.failure is not None:
        print(f"motes tune: {scene.source}: {result.failure}", file=sys.stderr)
        return Exit.DIFFERS
    return Exit.OK
