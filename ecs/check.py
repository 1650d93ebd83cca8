"""``motes check SCENE``: predict the largest stable dt before running (see :mod:`ecs.stability`).

Exit status 0 when the scene's dt is within the prediction, 1 when it is above it, 2 bad input.
"""

from __future__ import annotations

import argparse
import json

from ecs.run import scene_with_overrides
from ecs.scene import build_world
from ecs.stability import estimate


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", nargs="?", default=None, help="scene file or built-in name")
    parser.add_argument("--dt", type=float, help="time step in s (overrides the scene)")
    parser.add_argument("--integrator", help="integrator name (overrides the scene)")
    parser.add_argument("--json", action="store_true", help="print a JSON object instead")


def check_command(args: argparse.Namespace) -> int:
    args.frames = args.record_every = None
    scene, _ = scene_with_overrides(args)
    world, _ = build_world(scene)
    prediction = estimate(world, scene.settings.dt)
    if args.json:
        print(json.dumps({"scene": scene.name, **prediction.as_dict()}, sort_keys=True))
    else:
        print(f"{scene.name}: {prediction.sentence()}")
        for name, omega in sorted(prediction.parts.items()):
            print(f"  {name}: omega <= {omega:.4g} rad/s")
    return 0 if prediction.stable else 1
