"""Errors that motes reports to users: each renders as one line without a traceback."""

from __future__ import annotations


def printable(text: str) -> str:
    """``text`` safe to print on one line of a terminal: control characters (a newline, an
    escape sequence) escaped as ``repr`` escapes them; printable characters (accented letters
    too) kept as they are."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class MotesError(Exception):
    """Base class: ``str(error)`` is the whole one-line message."""


class SceneError(MotesError, ValueError):
    """A scene file (or scene data) is invalid: the message names the file, entry and field."""


class BlowUpError(MotesError, FloatingPointError):
    """The state became non-finite, or too large to record as float32.

    ``frame`` is the step at which it was detected (the bad state is that frame's), ``entity`` and
    ``row`` the first offending particle, ``quantity`` ``"position"`` or ``"velocity"``.
    """

    def __init__(self, frame: int, entity: int, row: int, quantity: str, cause: str = "") -> None:
        self.frame = frame
        self.entity = entity
        self.row = row
        self.quantity = quantity
        self.cause = cause
        super().__init__(self.message())

    def message(self, particle: str | None = None) -> str:
        """The one-line message, naming the particle as ``particle`` when given."""
        who = particle if particle is not None else f"entity {self.entity}"
        text = f"blew up at frame {self.frame}: {who} has a non-finite or huge {self.quantity}"
        return f"{text}; {self.cause}" if self.cause else text


class UnknownEntityError(MotesError, KeyError):
    """An entity id that is not (or no longer) in the world: never made, or despawned.

    A ``KeyError`` whose message names the id; the world is left unchanged.
    """

    def __init__(self, entity: int, what: str = "") -> None:
        self.entity = int(entity)
        text = f"entity {self.entity} is not in this world"
        super().__init__(f"{text} ({what})" if what else text)

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])
