"""What the constrain stage achieved over a run: the largest link residual, the deepest overlap
and how many steps ended above the residual tolerance of rods and cables (a component stopped
at its iteration cap, or the contacts solved after the links moved their ends). ``motes run``
prints it at the end of the run, ``--explain`` over the frames it measures: a stretched rope
or a sinking pile is reported, never silent.

These are diagnostics, not state: nothing the results depend on reads them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from motes.systems.constraints.bond_solve import TOLERANCE
from motes.systems.constraints.solver import Diagnostics


@dataclass
class Achieved:
    """Running extremes of :class:`~motes.systems.constraints.solver.Diagnostics` over the steps
    solved so far: ``link_residual`` (largest |length - l| / l of a rod or taut cable at the end
    of a step), ``overlap`` (deepest overlap, m, at the end of a step), ``above`` (steps that
    ended above :data:`TOLERANCE`), ``capped_steps`` (those in which some component stopped at
    its cap), ``steps`` solved; ``links`` and ``contacts``
    say whether any step had rods or cables, spheres or planes."""

    steps: int = 0
    link_residual: float = 0.0
    overlap: float = 0.0
    above: int = 0
    capped_steps: int = 0
    links: bool = False
    contacts: bool = False

    def add(self, last: Diagnostics, links: bool, contacts: bool) -> None:
        """Take in one step's diagnostics (a few comparisons: cheap on every step)."""
        self.steps += 1
        self.links = self.links or links
        self.contacts = self.contacts or contacts
        if last.link_residual > self.link_residual:
            self.link_residual = last.link_residual
        if last.max_penetration > self.overlap:
            self.overlap = last.max_penetration
        if last.capped_components:
            self.capped_steps += 1
        if last.capped_components or last.link_residual > TOLERANCE:
            self.above += 1

    def sentence(self) -> str:
        """One clause, e.g. 'largest link residual 9.6e-10 of a length, deepest overlap
        0.0012 m, 0 of 600 steps above the residual 1e-09 (0 at the cap)'."""
        parts = []
        if self.links:
            parts.append(f"largest link residual {self.link_residual:.2g} of a length")
        if self.contacts:
            parts.append(f"deepest overlap {self.overlap:.3g} m")
        if self.links:
            parts.append(
                f"{self.above} of {self.steps} steps above the residual {TOLERANCE:g} "
                f"({self.capped_steps} at the cap)"
            )
        return ", ".join(parts)


def achieved(systems: Any) -> list[tuple[str, Achieved]]:
    """The ``(name, Achieved)`` of each of ``systems`` (e.g. a schedule's constrain stage) that
    keeps one and has solved a step."""
    found = [(s.name, getattr(s, "achieved", None)) for s in systems]
    return [(name, a) for name, a in found if isinstance(a, Achieved) and a.steps > 0]
