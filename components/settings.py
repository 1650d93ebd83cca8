"""The world's own settings, which no component holds: their fields, checked here for the API
(``World(...)`` and its setters) and for a scene's ``[world]`` and ``[pairwise_gravity]`` tables
alike, so both refuse the same values for the same reason (:class:`FieldError`'s)."""

from __future__ import annotations

from typing import Any

import numpy as np

from motes.components.fields import Field, FieldError, quote

GRAVITY = Field(np.float64, shape=(3,), unit="m/s^2")
"""Uniform gravity: any finite vector, m/s^2."""
GRAVITATIONAL_CONSTANT = Field(np.float64, unit="m^3 kg^-1 s^-2", minimum=0.0)
"""G of pairwise gravity: finite and >= 0 (0 turns it off)."""
SOFTENING = Field(np.float64, unit="m", minimum=0.0)
"""The Plummer softening length of pairwise gravity: finite and >= 0, m."""


def gravity(value: Any) -> np.ndarray:
    """``value`` (3 numbers) as a checked gravity vector, a fresh float64 (3,) array, m/s^2."""
    try:
        shape = np.shape(value)
    except ValueError:  # (ragged)
        shape = None
    if shape != (3,):
        raise FieldError("gravity", f"expected 3 numbers, got {quote(value)}")
    vector: np.ndarray = GRAVITY.one(GRAVITY.coerce(value, 1, "gravity")[0], "gravity")
    return vector


def gravitational_constant(value: float) -> float:
    """``value`` as a checked G, m^3 kg^-1 s^-2."""
    return float(GRAVITATIONAL_CONSTANT.one(value, "gravitational_constant"))


def softening(value: float) -> float:
    """``value`` as a checked softening length, m."""
    return float(SOFTENING.one(value, "softening"))
