"""The world's own settings, which no component holds: their fields, checked here for the API
(``World(...)`` and its setters) and for a scene's ``[world]`` and ``[pairwise_gravity]`` tables
alike, so both refuse the same values for the same reason (:class:`FieldError`'s)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from motes.components.base import vector3
from motes.components.fields import Field

GRAVITY = Field(np.float64, shape=(3,), unit="m/s^2")
"""Uniform gravity: any finite vector, m/s^2."""
GRAVITATIONAL_CONSTANT = Field(np.float64, unit="m^3 kg^-1 s^-2", minimum=0.0)
"""G of pairwise gravity: finite and >= 0 (0 turns it off)."""
SOFTENING = Field(np.float64, unit="m", minimum=0.0)
"""The Plummer softening length of pairwise gravity: finite and >= 0, m."""


def gravity(value: Iterable[float]) -> np.ndarray:
    """``value`` as a checked gravity vector, a fresh float64 (3,) array, m/s^2."""
    vector: np.ndarray = GRAVITY.one(vector3(value, "gravity"), "gravity")
    return vector


def gravitational_constant(value: float) -> float:
    """``value`` as a checked G, m^3 kg^-1 s^-2."""
    return float(GRAVITATIONAL_CONSTANT.one(value, "gravitational_constant"))


def softening(value: float) -> float:
    """``value`` as a checked softening length, m."""
    return float(SOFTENING.one(value, "softening"))
