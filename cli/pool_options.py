"""The options every sweep command shares: where its tasks run (see :mod:`motes.study.pool`).

``--scheduler ADDRESS`` connects to a running Dask cluster; ``--workers N`` starts a
``LocalCluster`` of N single-threaded worker processes (1: in this process, no cluster; at most
four a core); with neither, one worker process per core. Both together is an error. Both need
Dask, the ``cluster`` extra (``pip install 'motes[cluster]'``): without it, the default runs in
this process and ``--scheduler`` or ``--workers N`` > 1 say which extra to install.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from motes.ecs.errors import MotesError
from motes.study.pool import Pool, open_pool


def add_pool_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--scheduler`` and ``--workers`` to a subcommand's parser."""
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="run the tasks on this Dask scheduler"
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="start N single-threaded worker processes (1: in this process; default: one a core "
        "with the cluster extra installed, else 1)",
    )


def listed(values: list[str] | None, option: str, kind: type = str) -> list[Any] | None:
    """Values given as ``a,b c`` (commas or spaces), converted by ``kind``; None if not given."""
    if values is None:
        return None
    items = [item for value in values for item in value.split(",") if item]
    try:
        return [kind(item) for item in items]
    except ValueError:
        raise MotesError(f"{option}: not a list of numbers: {' '.join(values)}") from None


@contextmanager
def pool_for(args: argparse.Namespace) -> Iterator[Pool]:
    """The pool ``args`` ask for, closed (with any cluster it started) on leaving."""
    with open_pool(args.scheduler, args.workers) as pool:
        yield pool
