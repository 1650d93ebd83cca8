"""The ``motes`` command line: ``run``, ``scenes``, ``check``, ``study``, ``tune``, ``replay``,
``view``.

The only place that parses arguments. Exit statuses are those of
:class:`~motes.cli.status.Exit`; errors are one line on stderr, never a traceback.
Rerun's native code logs to stderr on its own (a damaged file read by ``replay`` gave lines of
``ERROR re_log_encoding ...`` before the one line of the error); every command but ``view``
turns those logs off before Rerun loads, unless ``RUST_LOG`` says otherwise.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
from collections.abc import Sequence
from typing import NoReturn

from motes.cli import signals
from motes.cli.pool_options import add_pool_options
from motes.cli.signals import Interrupted, blocked, signal_name
from motes.cli.status import Exit, one_line
from motes.ecs.errors import MotesError

SIZE_UNITS = {"": 1, "k": 10**3, "m": 10**6, "g": 10**9, "t": 10**12}


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``error: motes run: ...; see motes run --help``, status 2
    (argparse's own prints the whole usage block first)."""

    def error(self, message: str) -> NoReturn:
        line = one_line(f"error: {self.prog}: {message} (see {self.prog} --help)")
        self.exit(Exit.BAD_INPUT, line + "\n")


def byte_size(text: str) -> int:
    """``--max-bytes``: a byte count, with an optional k, M, G or T (powers of 1000); 0: none."""
    match = re.fullmatch(r"\s*(\d{1,15})\s*([kKmMgGtT]?)[bB]?\s*", text)
    if match is None:
        raise argparse.ArgumentTypeError(f"not a size like 500M or 2G: {text!r}")
    return int(match[1]) * SIZE_UNITS[match[2].lower()]


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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
    run.add_argument(
        "--live", action="store_true", help="stream to the native viewer while running (spawned)"
    )
    run.add_argument("--connect", metavar="URL", help="stream to a running viewer's gRPC URL")
    run.add_argument(
        "--serve", action="store_true", help="serve the web viewer on 127.0.0.1 while running"
    )
    run.add_argument("--grpc-port", type=int, default=9876, help="gRPC port of --live/--serve")
    run.add_argument("--web-port", type=int, default=9090, help="HTTP port of --serve")
    run.add_argument(
        "--tolerance", type=float, help="dopri5's per-step tolerance, m (overrides the scene)"
    )
    run.add_argument(
        "--explain",
        action="store_true",
        help="print the active models, their cost per frame and the recording's expected size",
    )
    run.add_argument(
        "--max-bytes",
        type=byte_size,
        default="2G",  # run.DEFAULT_MAX_BYTES (not imported here: it loads Rerun)
        help="refuse, or stop, a recording larger than this (default 2G; 0: no limit)",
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
        "--out",
        default="studies",
        help="directory for study.csv, .md and .png (default studies/)",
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
    replay.add_argument(
        "--to-scene",
        dest="to_scene",
        type=int,
        metavar="FRAME",
        help="write the world at FRAME as a scene (--out), instead of comparing",
    )
    replay.add_argument("--out", help="the scene file --to-scene writes")  # fmt: skip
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
        with blocked():  # threads Rerun and numba start as they load inherit a blocked mask
            from motes.cli.run import run_command

        return run_command(args)
    if args.command == "check":
        from motes.cli.check import check_command

        return check_command(args)
    if args.command == "study":
        from motes.cli.study import study_command

        return study_command(args)
    if args.command == "tune":
        from motes.cli.tune import tune_command

        return tune_command(args)
    if args.command == "replay":
        from motes.cli.replay import replay_command

        return replay_command(args)
    if args.command == "view":
        from motes.cli.view import view_command

        return view_command(args)
    if args.command == "scenes":
        from motes.scene.builtin import list_scenes

        for name, description in list_scenes():
            print(f"{name}  {description}")
        return Exit.OK
    raise AssertionError(args.command)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``motes`` and ``python -m motes``; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # --help, or a bad argument (one line printed)
        return exit_.code if isinstance(exit_.code, int) else Exit.BAD_INPUT
    if args.command != "view":  # the viewer's own logs are for its user
        quiet_native_logs()
    try:
        return int(dispatch(args))
    except MotesError as error:
        print(one_line(f"error: {error}"), file=sys.stderr)
        return Exit.BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted (SIGINT)", file=sys.stderr)
        return Exit.SIGINT
    except Interrupted as interrupted:
        print(f"interrupted ({signal_name(interrupted.signum)})", file=sys.stderr)
        return Exit.SIGINT if interrupted.signum == signal.SIGINT else Exit.SIGTERM
    except OSError as error:  # the file system refused (each command names its own paths first)
        where = f"{error.filename}: " if error.filename is not None else ""
        print(one_line(f"error: {where}{error.strerror or error}"), file=sys.stderr)
        return Exit.BAD_INPUT


def quiet_native_logs() -> None:
    """Turn off the logs of Rerun's native code, unless the user set ``RUST_LOG``: they are read
    once, when Rerun loads, so this works only before (``dispatch`` imports it later)."""
    os.environ.setdefault("RUST_LOG", "off")


def entry_point() -> None:
    """Console-script wrapper: exit with :func:`main`'s status. motes owns this process, so
    signal handlers a command sets stay until it exits (:mod:`motes.cli.signals`)."""
    signals.owns_process = True
    status = main()
    signals.ignore_from_now()  # the status is decided: a signal while Python exits changes nothing
    sys.exit(status)
