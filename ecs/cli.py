"""The ``motes`` command line: ``run``, ``scenes``, ``check``, ``study``, ``replay``,
``view``.

Exit status: 0 success, 1 a replay that differs, 2 bad input (scene, option or file), 3 a run
that blew up, 130 interrupted. Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ecs.errors import MotesError

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_BLOW_UP = 3
EXIT_INTERRUPTED = 130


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
    run.add_argument("--no-record", action="store_true", help="simulate without recording")
    run.add_argument(
        "--explain", action="store_true", help="print the active models and their cost per frame"
    )

    commands.add_parser("scenes", help="list the built-in scenes")

    from ecs.check import add_arguments as add_check_arguments

    check = commands.add_parser("check", help="predict the largest stable dt of a scene")
    add_check_arguments(check)

    from ecs.study import add_arguments as add_study_arguments

    study = commands.add_parser("study", help="measure speed against accuracy of every integrator")
    add_study_arguments(study)

    replay = commands.add_parser("replay", help="re-simulate a recording and compare every frame")
    replay.add_argument("file", help="a recording made by motes run")
    replay.add_argument("--from", dest="from_frame", type=int, help="restart from this frame")

    view = commands.add_parser("view", help="open a recording in the Rerun viewer")
    view.add_argument("file", help="a .rrd recording")
    view.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1")
    view.add_argument("--port", type=int, default=9876, help="gRPC port for --web")
    view.add_argument("--web-port", type=int, default=9090, help="HTTP port for --web")
    view.add_argument("--print-command", action="store_true", help="print the viewer command only")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``motes`` and ``python -m ecs``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            from ecs.run import run_command

            return run_command(args)
        if args.command == "check":
            from ecs.check import check_command

            return check_command(args)
        if args.command == "study":
            from ecs.study import study_command

            return study_command(args)
        if args.command == "replay":
            from ecs.replay import replay_command

            return replay_command(args)
        if args.command == "view":
            from ecs.view import view_command

            return view_command(args)
        if args.command == "scenes":
            from ecs.builtin import list_scenes

            for name, description in list_scenes():
                print(f"{name}  {description}")
            return EXIT_OK
    except MotesError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    raise AssertionError(args.command)


def entry_point() -> None:
    """Console-script wrapper: exit with :func:`main`'s status."""
    sys.exit(main())
