"""The exit statuses of the ``motes`` command: the one table every subcommand returns from."""

from __future__ import annotations

from enum import IntEnum

from motes.ecs.errors import printable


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
    """``text`` as one line safe for a terminal (:func:`motes.ecs.errors.printable`): every
    message the command prints goes through it, whatever names and paths it quotes."""
    return printable(text)
