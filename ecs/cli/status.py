"""The exit statuses of the ``motes`` command: the one table every subcommand returns from."""

from __future__ import annotations

from enum import IntEnum


class Exit(IntEnum):
    """What a ``motes`` command's exit status means."""

    OK = 0
    DIFFERS = 1
    """``replay``: a frame differs; ``check``: dt is above the predicted stable limit."""
    BAD_INPUT = 2
    """A bad scene, option, file or recording: one ``error:`` line on stderr."""
    BLOW_UP = 3
    """The run blew up; the frames recorded before are kept."""
    SIGINT = 130
    SIGTERM = 143


def one_line(text: str) -> str:
    """``text`` safe to print as one line: control characters (a newline, a terminal escape)
    escaped as ``repr`` would, everything printable (accented letters too) kept as it is."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
