"""Where the Rerun viewer binary that rerun-sdk installs is (``motes view``, ``--serve``, and the
check a replay makes of a file with ``rerun rrd verify``)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from motes.ecs.errors import MotesError


def rerun_executable() -> str:
    """The Rerun viewer binary installed with rerun-sdk.

    The ``rerun`` script on PATH is a Python wrapper that runs the binary as a child; exec'ing
    the binary itself lets signals reach the viewer (see :func:`motes.cli.view.view_command`).
    """
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).parent / "rerun"
        if binary.is_file():
            return str(binary)
    except ImportError:
        pass
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file():
        return str(beside)
    found = shutil.which("rerun")
    if found is None:
        raise MotesError("rerun: the Rerun viewer command is not installed (pip install rerun-sdk)")
    return found


__all__ = ["rerun_executable"]
