"""Two kinds of component: state (a view into a world column) and parameters (part of the model).

A *state* component (``Position``, ``Velocity``) holds a float64 vector. Until the entity joins a
world's columns it owns a private array; after the world's next rebuild its ``value`` is a view of
the entity's row in the column, so reading or writing it costs nothing and is always current.

A *parameter* component (``Mass``, ``Spring``...) is a plain record. Assigning one of its fields
tells the world that owns it, which rebuilds the model (not the columns) before its next step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def vector3(value: Any, what: str) -> np.ndarray:
    """Return ``value`` as a fresh float64 array of shape (3,), or raise ``ValueError``."""
    array = np.array(value, dtype=np.float64)
    if array.shape != (3,):
        raise ValueError(f"{what}: expected 3 numbers, got shape {array.shape}")
    return array


class StateVector:
    """A 3-vector of changing state: position (m) or velocity (m/s); float64, shape (3,)."""

    __slots__ = ("value",)

    def __init__(self, x: Any = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        source = x if np.ndim(x) == 1 else (x, y, z)
        self.value = vector3(source, type(self).__name__)

    def __repr__(self) -> str:
        x, y, z = (float(c) for c in self.value)
        return f"{type(self).__name__}({x!r}, {y!r}, {z!r})"


class Parameters:
    """Base of model-parameter components: field assignments notify the owning world."""

    _notify: Callable[[], None] | None = None

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        notify = self._notify
        if notify is not None and not name.startswith("_"):
            notify()

    def _bind(self, notify: Callable[[], None] | None) -> None:
        object.__setattr__(self, "_notify", notify)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({fields})"

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        mine = {k: v for k, v in vars(self).items() if not k.startswith("_")}
        theirs = {k: v for k, v in vars(other).items() if not k.startswith("_")}
        return mine.keys() == theirs.keys() and all(
            np.array_equal(mine[k], theirs[k]) for k in mine
        )

    __hash__ = object.__hash__
