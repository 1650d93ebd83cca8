"""The ``motes`` command line: ``run``, ``scenes``, ``check``, ``study``, ``tune``, ``replay``,
``view``.

The only place that parses arguments. Exit statuses are those of
:class:`~motes.ecs.cli.status.Exit`; errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from motes.ecs.cli.live import add_live_options
from motes.ecs.cli.pool_options import add_pool_options
from motes.ecs.cli.status import Exit
from motes.ecs.errors import MotesError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="motes", description="Compose particle worlds, run them, record them to Rerun."
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands.required = True

    run = commands.add_parser("run", help="run a scene file or built-in scene and record it")
    run.add_argument("scene", nargs="?", default=None, help="scene file or built-in name")
    run.add_argument("--out", help="recording to write (default replays/NAME.rrd)")
    run.add_argument("--frames", type=int, help="steps to simulate (overrides the scene)")
    run.add_argument("--dt", type=float, help="time step in s (overrides the scene)")
    run.add_argument("--integrator", help="integrator name (overrides the scene)")
    run.add_argument("--record-every", type=int, help="record frame 0 and every K-th after")
    run.add_argument(
        "--keyframe-every",
        type=int,
        metavar="K",
        help="the exact state on every K-th recorded frame",
    )
    run.add_argument(
        "--layers", type=layer_list, metavar="LIST",
        help="what to record, comma-separated: points,springs,energy,state (state always)",
    )  # fmt: skip
    run.add_argument("--no-record", action="store_true", help="simulate without recording")
    add_live_options(run)
    run.add_argument(
        "--tolerance", type=float, help="dopri5's per-step tolerance, m (overrides the scene)"
    )
    run.add_argument(
        "--explain", action="store_true", help="print the active models and their cost per frame"
    )

    commands.add_parser("scenes", help="list the built-in scenes")

    check = commands.add_parser("check", help="predict the largest stable dt of a scene")
    check.add_argument("scene", nargs="?", default=None, help="scene file or built-in name")
    check.add_argument("--dt", type=float, help="time step in s (overrides the scene)")
    check.add_argument("--integrator", help="integrator name (overrides the scene)")
    check.add_argument("--json", action="store_true", help="print a JSON object instead")

    study = commands.add_parser(
        "study", help="measure speed against accuracy of every integrator (on SCENE, if given)"
    )
    study.add_argument("scene", nargs="?", default=None, help="scene file or built-in name")
    study.add_argument(
        "--quick", action="store_true", help="fewer timesteps and shorter runs (five problems)"
    )
    study.add_argument(
        "--out", default="study", help="directory for study.csv, .md and .png (default study/)"
    )
    study.add_argument("--integrators", nargs="+", help="integrator names (default: all)")
    study.add_argument("--dts", nargs="+", help="time steps in s (default: dt * 2^k, k = 2..-6)")
    study.add_argument("--horizon", type=float, help="simulated seconds (default: run, <= 2 s)")
    add_pool_options(study)

    tune = commands.add_parser(
        "tune", help="find the cheapest integrator and dt within an error tolerance"
    )
    tune.add_argument("scene", help="scene file or built-in name")
    tune.add_argument(
        "--tolerance", type=float, required=True, metavar="METRES", help="largest error allowed"
    )
    tune.add_argument("--horizon", type=float, help="simulated seconds (default: run, <= 2 s)")
    tune.add_argument("--energy", type=float, metavar="RELATIVE", help="largest energy drift")
    tune.add_argument(
        "--max-substeps", type=int, default=1024, help="most steps per recorded frame (1024)"
    )
    tune.add_argument("--integrators", nargs="+", help="integrator names (default: all)")
    tune.add_argument("--json", action="store_true", help="print one JSON object instead")
    add_pool_options(tune)

    replay = commands.add_parser("replay", help="re-simulate a recording and compare every frame")
    replay.add_argument("file", nargs="+", help="recordings made by motes run")
    replay.add_argument("--from", dest="from_frame", type=int, help="restart from this frame")
    add_pool_options(replay)

    view = commands.add_parser("view", help="open a recording in the Rerun viewer")
    view.add_argument("file", help="a .rrd recording")
    view.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1")
    view.add_argument("--port", type=int, default=9876, help="gRPC port for --web")
    view.add_argument("--web-port", type=int, default=9090, help="HTTP port for --web")
    view.add_argument("--print-command", action="store_true", help="print the viewer command only")
    return parser


def layer_list(text: str) -> list[str]:
    """``--layers a,b``: the names, stripped (checked against the scene schema's layers)."""
    return [name.strip() for name in text.split(",") if name.strip()]


def dispatch(args: argparse.Namespace) -> int:
    """Run the subcommand of parsed ``args`` (each module is imported only when used)."""
    if args.command == "run":
        from motes.ecs.cli.run import run_command

        return run_command(args)
    if args.command == "check":
        from motes.ecs.cli.check import check_command

        return check_command(args)
    if args.command == "study":
        from motes.ecs.cli.study import study_command

        return study_command(args)
    if args.command == "tune":
        from motes.ecs.cli.tune import tune_command

        return tune_command(args)
    if args.command == "replay":
        from motes.ecs.cli.replay import replay_command

        return replay_command(args)
    if args.command == "view":
        from motes.ecs.cli.view import view_command

        return view_command(args)
    if args.command == "scenes":
        from motes.ecs.scene.builtin import list_scenes

        for name, description in list_scenes():
            print(f"{name}  {description}")
        return Exit.OK
    raise AssertionError(args.command)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``motes`` and ``python -m motes``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(dispatch(args))
    except MotesError as error:
        print(f"error: {error}", file=sys.stderr)
        return Exit.BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return Exit.SIGINT


def entry_point() -> None:
    """Console-script wrapper: exit with :func:`main`'s status."""
    sys.exit(main())
