"""What ``motes check`` says about a scene's rods and cables before it runs: whether it starts
violated (a rod off its length, a cable stretched beyond it), and by how much.

A violation at the start is corrected by the first step's pre-stabilisation without becoming
velocity (docs/physics.md), so the scene still runs as it should; but it runs from positions
that are not the file's, which is worth a warning. Violations below ``WARN`` of a bond's length
(a file's rounded digits) are not worth one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motes.components import Cable, Rod
from motes.ecs.contracts import WorldView

WARN = 1e-6
"""A bond that starts off its length by more than this fraction of it is reported."""


@dataclass(frozen=True)
class StartViolation:
    """The first bond (by entity id) that starts violated: its ``label``, ``kind`` (rod or
    cable), ``length`` and ``excess`` (m; the distance minus the length), and how many bonds
    start violated in all (``count``)."""

    label: str
    kind: str
    length: float
    excess: float
    count: int

    def sentence(self) -> str:
        longer = "longer" if self.excess > 0 else "shorter"
        others = f" (and {self.count - 1} more)" if self.count > 1 else ""
        return (
            f"{self.kind} {self.label} starts {abs(self.excess):.4g} m {longer} than its length "
            f"{self.length:g} m{others}: the first step moves the particles onto their bonds "
            "without giving them velocity"
        )


def start_violation(world: WorldView) -> StartViolation | None:
    """The scene's first bond that starts off its length by more than :data:`WARN` of it, or
    None (cables only when stretched: a slack cable is no violation)."""
    found = sorted([*world.query(Rod), *world.query(Cable)], key=lambda pair: pair[0])
    if not found:
        return None
    bonds = [bond for _, bond in found]
    a = world.rows(np.array([bond.a for bond in bonds]))
    position = world.columns.state.position
    ends = np.array([bond.point if bond.b is None else (0.0, 0.0, 0.0) for bond in bonds])
    joined = np.array([bond.b is not None for bond in bonds])
    if joined.any():
        ends[joined] = position[world.rows(np.array([b.b for b in bonds if b.b is not None]))]
    length = np.array([bond.length for bond in bonds])
    excess = np.linalg.norm(position[a] - ends, axis=1) - length
    cable = np.array([isinstance(bond, Cable) for bond in bonds])
    bad = (np.abs(excess) > WARN * length) & ~(cable & (excess < 0.0))
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    entity, bond = found[k]
    to = world.label(bond.b) if bond.b is not None else f"the point {bond.point}"
    label = f"{world.label(entity)} ({world.label(bond.a)} to {to})"
    kind = "cable" if cable[k] else "rod"
    return StartViolation(label, kind, float(length[k]), float(excess[k]), int(bad.sum()))
