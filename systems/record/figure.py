"""What a recorded frame is drawn from besides the state: the segments, the masses, gravity, fixed
between two structural changes of the world, copied so the worker never reads the live world.

The force models whose potential energy the recorder's kernels compute themselves (Hooke springs
and anchors, uniform gravity) are recognised by type; any other model's energy is computed on
the simulation thread when the frame is taken (:meth:`Figure.other_energy`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motes.components import Anchor, Gravitating
from motes.ecs.contracts import ForceModel, Segments, WorldView
from motes.systems.forces.anchors import Anchors
from motes.systems.forces.springs import Springs
from motes.systems.forces.uniform_gravity import UniformGravity

HOOKE = (Springs, Anchors)
"""Models whose segments are Hooke springs: their energy is the kernel's k (|d| - l)^2 / 2."""


@dataclass(frozen=True)
class SegmentSet:
    """Straight segments to draw: from ``start`` rows to ``end`` rows, or to ``point`` (L, 3) m
    where ``end`` is negative; ``rest`` (m), ``stiffness`` (N/m, 0 where the model's energy is
    not the kernel's) and ``bungee`` (bool), all (L,), in the models' order, entity-id order
    within a model."""

    start: np.ndarray
    end: np.ndarray
    point: np.ndarray
    rest: np.ndarray
    stiffness: np.ndarray
    bungee: np.ndarray

    @property
    def inverse_rest(self) -> np.ndarray:
        """1 / rest length (1/m), from at least 1e-9 m: strain = stretch * this."""
        inverse = getattr(self, "_inverse", None)
        if inverse is None:
            inverse = 1.0 / np.maximum(self.rest, 1e-9)
            object.__setattr__(self, "_inverse", inverse)
        return inverse

    @property
    def count(self) -> int:
        return int(self.start.shape[0])

    def arrays(self) -> tuple[np.ndarray, ...]:
        """What :func:`~motes.systems.record.kernels.draw_segments` takes, in its order."""
        return (
            self.start, self.end, self.point, self.rest, self.inverse_rest, self.stiffness,
            self.bungee,
        )  # fmt: skip

    @classmethod
    def joined(cls, parts: list[tuple[Segments, np.ndarray, np.ndarray]]) -> SegmentSet:
        """One set of several models' segments, each with its stiffness and bungee flags."""
        if not parts:
            none = np.zeros(0, dtype=np.int64)
            return cls(none, none, np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, bool))
        start = np.concatenate([segments.start_rows for segments, _, _ in parts])
        ends: list[np.ndarray] = []
        points: list[np.ndarray] = []
        for segments, _, _ in parts:
            n = segments.start_rows.shape[0]
            if segments.end_rows is None:
                ends.append(np.full(n, -1, np.int64))
                points.append(segments.points if segments.points is not None else np.zeros((n, 3)))
            else:
                ends.append(segments.end_rows)
                points.append(np.zeros((n, 3)))
        return cls(
            start.astype(np.int64), np.concatenate(ends).astype(np.int64),
            np.ascontiguousarray(np.concatenate(points), dtype=np.float64),
            np.concatenate([segments.rest_length for segments, _, _ in parts]).astype(np.float64),
            np.concatenate([k for _, k, _ in parts]).astype(np.float64),
            np.concatenate([b for _, _, b in parts]).astype(np.bool_),
        )  # fmt: skip


@dataclass(frozen=True)
class Figure:
    """The parts of a frame's drawing that change only with the world's structure.

    ``springs``: segments between two particles; ``anchors``: segments to fixed points; ``mass``
    (kg, float64 (rows,)) and ``order`` (the live rows in entity-id order, int64 (N,)) of the
    rows as they were; ``gravity`` (m/s^2, (3,), zeros without the uniform-gravity model);
    ``others``: the force models whose energy the kernels do not compute; ``bodies``: the rows
    of the gravitating particles in entity-id order, int64 (B,) (what trails follow).
    """

    springs: SegmentSet
    anchors: SegmentSet
    mass: np.ndarray
    order: np.ndarray
    gravity: np.ndarray
    others: tuple[ForceModel, ...]
    bodies: np.ndarray

    @classmethod
    def of(cls, world: WorldView) -> Figure:
        """Gather (copies of) what ``world`` draws now."""
        pairs: list[tuple[Segments, np.ndarray, np.ndarray]] = []
        fixed: list[tuple[Segments, np.ndarray, np.ndarray]] = []
        others: list[ForceModel] = []
        gravity = np.zeros(3)
        for model in world.force_models():
            segments = model.segments()
            if type(model) is UniformGravity:
                gravity = np.array(model.gravity, dtype=np.float64)
            elif type(model) not in HOOKE:
                others.append(model)
            if segments is None:
                continue
            stiffness, bungee = _hooke(model, segments)
            (pairs if segments.end_rows is not None else fixed).append(
                (segments, stiffness, bungee)
            )
        columns = world.columns
        rows = world.table(Gravitating).rows
        bodies = rows[np.argsort(columns.entity_ids[rows], kind="stable")].astype(np.int64)
        return cls(
            SegmentSet.joined(pairs), SegmentSet.joined(fixed), columns.mass.copy(),
            world.live_rows().copy(), gravity, tuple(others), bodies,
        )  # fmt: skip

    def other_energy(self, position: np.ndarray) -> float:
        """Potential energy (J) of the models the kernels leave out, at ``position`` (rows)."""
        return float(sum(model.potential_energy(position) for model in self.others))


def _hooke(model: ForceModel, segments: Segments) -> tuple[np.ndarray, np.ndarray]:
    """Per segment, the stiffness (N/m) and bungee flag the kernel's energy uses: the model's own
    for Hooke models, zero stiffness (no energy: the model computes its own) for others."""
    count = segments.start_rows.shape[0]
    if isinstance(model, Springs) and type(model) in HOOKE:
        springs = model.table
        alive = springs.alive
        return springs.field("stiffness")[alive].copy(), springs.field("bungee")[alive].copy()
    if isinstance(model, Anchors) and type(model) in HOOKE:
        anchors = model.table
        return anchors.field("stiffness").copy(), anchors.field("bungee").copy()
    return np.zeros(count), np.zeros(count, dtype=np.bool_)


def structure_key(world: WorldView) -> tuple[int, ...]:
    """What a :class:`Figure` depends on: the spring and anchor tables' structure and parameter
    versions, the rows in use, the masses' version and the live particle count."""
    springs, anchors = world.springs, world.table(Anchor)
    return (
        springs.version, springs.edits, anchors.version, anchors.edits, world.columns.count,
        world.mass_version, world.particle_count(),
    )  # fmt: skip
