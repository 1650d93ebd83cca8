"""``motes study [SCENE]``: speed against accuracy of every integrator, on the five reference
problems (no SCENE) or on a scene of the user's (:mod:`motes.study`)."""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
from pathlib import Path

from motes.cli.pool_options import listed, pool_for
from motes.cli.status import Exit
from motes.cli.taskbar import TaskBar
from motes.ecs.errors import MotesError
from motes.scene import builtin
from motes.scene.schema import load_scene
from motes.study import report, scene_report
from motes.study.scene_study import plan_sweep, study_scene
from motes.study.sweep import WINDOW, study


def study_command(args: argparse.Namespace) -> int:
    """Run the study, write its files, print where and what it found; returns 0."""
    if importlib.util.find_spec("matplotlib") is None:  # say so now, not after the whole study
        raise MotesError("motes study: its figure needs matplotlib: pip install 'motes[study]'")
    if args.scene is None:
        return problems_study(args)
    return scene_study(args)


def problems_study(args: argparse.Namespace) -> int:
    """The five reference problems."""
    for option in ("integrators", "dts", "horizon"):
        if getattr(args, option) is not None:
            raise MotesError(f"--{option}: needs a SCENE (the five problems set their own)")
    with pool_for(args) as pool, TaskBar("study") as bar:
        check_output_directory(args.out)  # now, not after minutes of study
        result = study(args.quick, pool, bar)
    paths = report.write_outputs(result, Path(args.out))
    print(f"wrote {', '.join(str(p) for p in paths)} ({result.seconds:.0f} s)")
    low, high = (report.sci(e) for e in WINDOW)
    print(f"measured order of convergence (slope of log error over errors in [{low}, {high}] m):")
    print("\n".join(report.summary(result)))
    return Exit.OK


def scene_study(args: argparse.Namespace) -> int:
    """A scene of the user's (a file or a built-in name)."""
    if args.quick:
        raise MotesError("--quick: only for the five problems; with a SCENE use --dts, --horizon")
    scene = load_scene(builtin.resolve(args.scene))
    sweep = plan_sweep(
        scene,
        args.scene,
        listed(args.integrators, "--integrators"),
        listed(args.dts, "--dts", float),
        args.horizon,
    )
    with pool_for(args) as pool, TaskBar(f"study {scene.name}") as bar:
        check_output_directory(args.out)  # now, not after minutes of study
        result = study_scene(sweep, pool, bar)
    paths = scene_report.write_outputs(result, Path(args.out))
    runs = len(result.rows)
    print(f"wrote {', '.join(str(p) for p in paths)} ({runs} runs, {result.seconds:.1f} s)")
    print("\n".join(scene_report.summary(result)))
    return Exit.OK


def check_output_directory(argument: str) -> None:
    """MotesError unless ``--out`` names a directory the study can write into, or can make; a
    directory made here stays (the study writes into it)."""
    if not argument.strip():
        raise MotesError(f"--out {argument!r}: empty; name a directory")
    out = Path(argument)
    try:
        if out.exists() and not out.is_dir():
            raise MotesError(f"--out {out}: is a file, not a directory")
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as error:
        raise MotesError(f"--out {out}: cannot write there: {error.strerror or error}") from None
