"""``motes study``: measure speed against accuracy of every integrator (:mod:`motes.ecs.study`)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

from motes.ecs.cli.status import Exit
from motes.ecs.errors import MotesError
from motes.ecs.study.report import sci, summary, write_outputs
from motes.ecs.study.sweep import WINDOW, study


def study_command(args: argparse.Namespace) -> int:
    """Run the study, write its files, print where and the measured orders; returns 0."""
    if importlib.util.find_spec("matplotlib") is None:  # say so now, not after the whole study
        raise MotesError("motes study: its figure needs matplotlib: pip install 'motes[study]'")
    check_output_directory(args.out)  # now, not after minutes of study
    result = study(args.quick, progress=lambda line: print(line, file=sys.stderr))
    paths = write_outputs(result, Path(args.out))
    print(f"wrote {', '.join(str(p) for p in paths)} ({result.seconds:.0f} s)")
    low, high = (sci(e) for e in WINDOW)
    print(f"measured order of convergence (slope of log error over errors in [{low}, {high}] m):")
    print("\n".join(summary(result)))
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
