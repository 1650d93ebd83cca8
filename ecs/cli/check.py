"""``motes check SCENE``: predict the largest stable dt before running (:mod:`motes.ecs.stability`).

Exit status 0 when the scene's dt is within the prediction, 1 when it is above it, 2 bad input.
``--json`` prints one strict JSON object (null for a non-finite number) whose ``stable`` is the
verdict the exit status gives.
"""

from __future__ import annotations

import argparse
import json

from motes.ecs.cli.run import scene_with_overrides
from motes.ecs.cli.status import Exit, one_line
from motes.ecs.scene.build import build_world
from motes.ecs.stability import estimate


def check_command(args: argparse.Namespace) -> int:
    args.frames = args.record_every = None
    scene, _ = scene_with_overrides(args)
    world, _ = build_world(scene)
    prediction = estimate(world, scene.settings.dt)
    if args.json:
        document = {"scene": scene.name, **prediction.as_dict()}
        print(json.dumps(document, sort_keys=True, allow_nan=False))  # strict JSON or an error
    else:
        print(one_line(f"{scene.name}: {prediction.sentence()}"))
        for name, omega in sorted(prediction.parts.items()):
            print(f"  {name}: omega <= {omega:.4g} rad/s")
        for name, rate in sorted(prediction.decays.items()):
            print(f"  {name}: lambda <= {rate:.4g} 1/s (velocity decay rate)")
        for note in prediction.notes:
            print(f"  note: {note}")
    return Exit.OK if prediction.stable else Exit.DIFFERS
