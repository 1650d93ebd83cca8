"""``motes check SCENE``: predict the largest stable dt before running (:mod:`motes.ecs.stability`).

Exit status 0 when the scene's dt is within the prediction, 1 when it is above it, 2 bad input.
With spheres it also reports the tunnelling limit (:mod:`motes.systems.constraints.tunnelling`)
and warns on stderr when a sphere can cross another within a step; with rods or cables it warns
when one starts off its length (:mod:`motes.systems.constraints.start`).
``--json`` prints one strict JSON object (null for a non-finite number) whose ``stable`` is the
verdict the exit status gives.
"""

from __future__ import annotations

import argparse
import json
import sys

from motes.cli.run import scene_with_overrides
from motes.cli.status import Exit, one_line
from motes.ecs.stability import estimate, json_number
from motes.scene.build import build_world
from motes.systems.constraints.start import start_violation
from motes.systems.constraints.tunnelling import tunnelling


def check_command(args: argparse.Namespace) -> int:
    args.frames = args.record_every = None
    scene, _ = scene_with_overrides(args)
    world, _ = build_world(scene)
    prediction = estimate(world.view, scene.settings.dt)
    risk = tunnelling(world.view, scene.settings.dt)
    violated = start_violation(world.view)
    if args.json:
        extra: dict[str, object] = {}
        if risk is not None:
            extra["tunnelling_ratio"] = json_number(risk.ratio)
        if violated is not None:
            extra["start_violation_m"] = json_number(violated.excess)
        document = {"scene": scene.name, **prediction.as_dict(), **extra}
        print(json.dumps(document, sort_keys=True, allow_nan=False))  # strict JSON or an error
    else:
        print(one_line(f"{scene.name}: {prediction.sentence()}"))
        for name, omega in sorted(prediction.parts.items()):
            print(f"  {name}: omega <= {omega:.4g} rad/s")
        for name, rate in sorted(prediction.decays.items()):
            print(f"  {name}: lambda <= {rate:.4g} 1/s (velocity decay rate)")
        for note in prediction.notes:
            print(f"  note: {note}")
        if risk is not None:
            print(f"  {risk.sentence()}")
    if risk is not None and risk.ratio >= 1.0:
        warning = f"warning: {scene.source}: {risk.sentence()}; use a smaller dt"
        print(one_line(warning), file=sys.stderr)
    if violated is not None:
        print(one_line(f"warning: {scene.source}: {violated.sentence()}"), file=sys.stderr)
    return Exit.OK if prediction.stable else Exit.DIFFERS
