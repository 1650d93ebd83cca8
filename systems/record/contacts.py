"""What a recording draws of the ``constrain`` stage: planes, rods and cables, and two scalars.

Planes are thin translucent boxes around the particles' extent (a plane is infinite; the box is
what a viewer can show), rods grey lines, the fixed points they or cables hold to grey dots,
cables lines that are green while slack and orange
while taut; ``/contacts/count`` and ``/contacts/max_penetration`` (m) come from the solver's
latest step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from motes.components import Plane
from motes.components.fields import FLOAT32_MAX
from motes.ecs.contracts import WorldView
from motes.ecs.schedule import Stage
from motes.systems.constraints.solver import Bonds
from motes.systems.constraints.system import Constraints
from motes.systems.record import layout
from motes.systems.record.layers import marker_radius, particle_looks, points_array

PLANE_COLOUR = [150, 150, 160, 70]
ROD_COLOUR = 0xB4B4B4FF
SLACK_COLOUR = 0x50C878FF
TAUT_COLOUR = 0xFF8C28FF
TAUT = 1.0 - 1e-9
"""A cable is drawn taut from this fraction of its length on (the solver leaves it at its
length to rounding)."""


def constraint_system(world: WorldView) -> Constraints | None:
    """The world's built-in contact solver, if it runs one."""
    for system in world.schedule.stage(Stage.CONSTRAIN):
        if isinstance(system, Constraints):
            return system
    return None


def plane_boxes(
    normal: np.ndarray, offset: np.ndarray, position: np.ndarray
) -> tuple[rr.Boxes3D, np.ndarray]:
    """One thin box per plane, centred on the particles' centroid projected onto it, spanning
    1.5 times their extent (at least 0.2 m) in the plane: float64 (P, 3) unit normals, (P,) m.
    Also the boxes' in-plane corners, float64 (4 P, 3), m (what the camera must frame)."""
    centroid = position.mean(axis=0) if position.shape[0] else np.zeros(3)
    extent = float(np.ptp(position, axis=0).max()) if position.shape[0] > 1 else 0.0
    half = max(0.75 * extent, 0.1)  # around the particles, not across the whole scene
    centres = centroid - ((normal @ centroid) - offset)[:, None] * normal
    # The rotation that takes +z to the normal: axis z x n, angle acos(n_z), as a quaternion.
    axis = np.column_stack([-normal[:, 1], normal[:, 0], np.zeros(normal.shape[0])])
    s = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(s, normal[:, 2])
    axis = np.where(s[:, None] > 0.0, axis / np.where(s > 0.0, s, 1.0)[:, None], [1.0, 0.0, 0.0])
    quaternions = np.column_stack([axis * np.sin(angle / 2)[:, None], np.cos(angle / 2)])
    sizes = np.tile([half, half, 0.002], (normal.shape[0], 1))
    boxes = rr.Boxes3D(
        centers=centres, half_sizes=sizes, quaternions=quaternions, colors=PLANE_COLOUR,
        fill_mode="solid",
    )  # fmt: skip
    corners = [centres + rotated(quaternions, half * np.array(c)) for c in CORNERS]
    return boxes, np.concatenate(corners)


CORNERS = ((1.0, 1.0, 0.0), (1.0, -1.0, 0.0), (-1.0, 1.0, 0.0), (-1.0, -1.0, 0.0))
"""A plane box's in-plane corners, in units of its half size, before its rotation."""


def rotated(quaternions: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``vector`` (3,) turned by each unit quaternion (float64 (P, 4), x y z w): v + 2 w (q x v)
    + 2 q x (q x v), float64 (P, 3)."""
    q, w = quaternions[:, :3], quaternions[:, 3:]
    turn = np.cross(q, vector)
    return vector + 2.0 * w * turn + 2.0 * np.cross(q, turn)


@dataclass
class ContactFrame:
    """One frame's contact figures and link segments, copied on the simulating thread."""

    count: int
    max_penetration: float
    rods: np.ndarray | None  # float32 (R, 2, 3), m
    cables: np.ndarray | None  # float32 (C, 2, 3), m
    taut: np.ndarray | None  # bool (C,)

    def log(self, stream: rr.RecordingStream) -> None:
        """Log the figures and links at the stream's current (thread-local) time."""
        stream.log(layout.CONTACT_COUNT, rr.Scalars(float(self.count)))
        stream.log(layout.MAX_PENETRATION, rr.Scalars(self.max_penetration))
        if self.rods is not None and self.rods.shape[0]:
            stream.log(layout.RODS, rr.LineStrips3D(self.rods, colors=ROD_COLOUR))
        if self.cables is not None and self.taut is not None and self.cables.shape[0]:
            colours = np.where(self.taut, TAUT_COLOUR, SLACK_COLOUR).astype(np.uint32)
            stream.log(layout.CABLES, rr.LineStrips3D(self.cables, colors=colours))


class ContactLayer:
    """The drawing of a world's constraint solver (see the module docstring)."""

    def __init__(self, system: Constraints, links: Bonds) -> None:
        self.system = system
        self.links = links

    @classmethod
    def of(cls, world: WorldView) -> ContactLayer | None:
        """The layer of ``world``'s solver, gathered now (the recorder's rebuild calls it after
        every structural change), or None without one."""
        system = constraint_system(world)
        return None if system is None else cls(system, system.gathered.bonds(world)[0])

    def log_static(self, stream: rr.RecordingStream, world: WorldView) -> np.ndarray | None:
        """The planes' boxes; ``ValueError`` if a plane or the fixed point of a rod or cable is
        beyond what float32 holds (a recording never holds a non-finite value).

        Returns the lower and upper corner (float64 (2, 3), m) of what is fixed in the drawing,
        the boxes and the rods' and cables' fixed points, for the camera; None without any."""
        planes = self.system.gathered.planes(world)
        far_bonds = ~(np.abs(self.links.point) <= FLOAT32_MAX).all(axis=1)
        if far_bonds.any():
            entity = int(self.system.gathered.bonds(world)[1][far_bonds][0])
            kind = "cable" if self.links.is_cable[far_bonds][0] else "rod"
            what = f"{kind}: point: beyond float32 ({FLOAT32_MAX:.3g} m)"
            raise ValueError(f"cannot record: {world.label(entity)}: {what}")
        far_planes = ~(np.abs(planes.offset) <= FLOAT32_MAX)
        if far_planes.any():
            entity = world.query(Plane)[int(np.flatnonzero(far_planes)[0])][0]
            what = f"plane: offset: beyond float32 ({FLOAT32_MAX:.3g} m)"
            raise ValueError(f"cannot record: {world.label(entity)}: {what}")
        fixed = [self.links.point[self.links.b < 0]]
        if fixed[0].shape[0]:
            radius = marker_radius(particle_looks(world)[0])  # smaller than what they hold
            ends = rr.Points3D(points_array(fixed[0]), colors=[ROD_COLOUR], radii=radius)
            stream.log(layout.FIXED_ENDS, ends, static=True)
        if planes.offset.shape[0]:
            position = world.columns.state.position[world.live_rows()]
            boxes, corners = plane_boxes(planes.normal, planes.offset, position)
            stream.log(layout.PLANES, boxes, static=True)
            fixed.append(corners)
        points = np.concatenate(fixed)
        if not points.shape[0]:
            return None
        return np.array([points.min(axis=0), points.max(axis=0)])

    def snapshot(self, position: np.ndarray, links_drawn: bool = True) -> ContactFrame:
        """The latest step's figures and (if ``links_drawn``) the links at ``position``
        (float64 (N, 3), rows)."""
        system = self.system
        last = system.last
        links = self.links
        if not links.a.shape[0] or not links_drawn:
            return ContactFrame(last.contacts, last.max_penetration, None, None, None)
        start = position[links.a]
        end = np.where((links.b >= 0)[:, None], position[np.maximum(links.b, 0)], links.point)
        segments = np.stack([start, end], axis=1).astype(np.float32)
        cable = links.is_cable
        taut = np.linalg.norm(start - end, axis=1)[cable] >= TAUT * links.length[cable]
        return ContactFrame(
            last.contacts, last.max_penetration, segments[~cable], segments[cable], taut
        )
