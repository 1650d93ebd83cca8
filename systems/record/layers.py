"""What a recorded frame shows: Rerun archetypes built from a state snapshot and the world's model.

Arrays go to Rerun as ready-made Arrow arrays: the SDK's own conversion of line strips builds
them in a Python loop over the strips, the Arrow route in a few array operations, which is what
keeps recording cheap next to simulating (benchmarks/recording_cost.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.components import LineStrip3DBatch, Position3DBatch

from motes.components import Buoyancy, Gravitating, Radius
from motes.ecs.contracts import Links
from motes.ecs.world import World
from motes.systems.record import layout
from motes.systems.record.kernels import gather_rows, segments_and_colours

STRAIN_FOR_FULL_COLOUR = 0.05
"""Relative strain (L - l) / l drawn fully red (tension) or fully blue (compression)."""


def arrow_type_of(batch: LineStrip3DBatch | Position3DBatch) -> pa.DataType:
    """The Arrow type rerun-sdk gives a component batch, read from a small one it built."""
    return batch.as_arrow_array().type


_STRIP_TYPE = arrow_type_of(LineStrip3DBatch([[(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]]))
_STRIP_POINT_TYPE = _STRIP_TYPE.value_type
_POINT_TYPE = arrow_type_of(Position3DBatch([(0.0, 0.0, 0.0)]))


def default_blueprint() -> rrb.Blueprint:
    """The layout a recording opens with: the 3D world beside the energy plot."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=layout.WORLD, name="world"),
            rrb.TimeSeriesView(origin=layout.ENERGY, name="energy (J)"),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def points_array(position: np.ndarray) -> pa.Array:
    """(N, 3) float positions as the Arrow array of ``Points3D`` positions (float32, a copy)."""
    flat = pa.array(np.ascontiguousarray(position, dtype=np.float32).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, type=_POINT_TYPE)


@dataclass
class Layers:
    """The model-derived geometry of a world that recordings draw, gathered once per rebuild:
    the links between two particles (springs) and to fixed points (anchors)."""

    pairs: Links
    anchored: Links

    @classmethod
    def of(cls, world: World) -> Layers:
        links = [m.links() for m in world.force_models()]
        found = [link for link in links if link is not None]
        return cls(
            pairs=_joined([link for link in found if link.end_rows is not None]),
            anchored=_joined([link for link in found if link.end_rows is None]),
        )


def _joined(links: list[Links]) -> Links:
    """One :class:`Links` of several (pairs, or anchored ones), in the models' order."""
    rows = [link.start_rows for link in links] or [np.zeros(0, np.int64)]
    rest = [link.rest_length for link in links] or [np.zeros(0)]
    ends = [link.end_rows for link in links if link.end_rows is not None]
    points = [link.points for link in links if link.points is not None]
    return Links(
        np.concatenate(rows),
        np.concatenate(ends) if ends else None,
        np.concatenate(points) if points else np.zeros((0, 3)),
        np.concatenate(rest),
    )


def log_static(
    stream: rr.RecordingStream, world: World, layers: Layers, dynamic: bool = False
) -> None:
    """View coordinates, particle sizes and colours, anchor points and liquid surfaces.

    A changing world's particles come and go, so they share one size and colour."""
    stream.log(layout.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    radii, colours = particle_looks(world)
    if dynamic:
        radii, colours = radii[:1] if radii.size else np.array([0.01], np.float32), colours[:1]
    stream.log(layout.PARTICLES, rr.Points3D.from_fields(radii=radii, colors=colours), static=True)
    anchored = layers.anchored
    if anchored.start_rows.size:
        assert anchored.points is not None
        stream.log(
            layout.ANCHOR_POINTS,
            rr.Points3D(points_array(anchored.points), colors=[255, 200, 0], radii=radii.min()),
            static=True,
        )
    surfaces = liquid_surfaces(world)
    if surfaces is not None:
        centres, half_sizes = surfaces
        stream.log(
            layout.LIQUID,
            rr.Boxes3D(centers=centres, half_sizes=half_sizes, colors=[40, 110, 220, 90]),
            static=True,
        )


def log_frame_layers(
    stream: rr.RecordingStream, position: np.ndarray, order: np.ndarray, layers: Layers
) -> None:
    """Particles, springs and anchor springs of one frame (time already set on ``stream``).

    ``position``: the rows' positions (N rows, m); ``order``: the live rows in entity-id order,
    the order the particles are drawn in; the links name rows."""
    stream.log(layout.PARTICLES, rr.Points3D(points_array(position[order])))
    pairs, anchored = layers.pairs, layers.anchored
    if pairs.start_rows.size:
        assert pairs.end_rows is not None
        start = np.empty((pairs.start_rows.size, 3))
        end = np.empty_like(start)
        gather_rows(position, pairs.start_rows, start)
        gather_rows(position, pairs.end_rows, end)
        strips, colours = link_strips(start, end, pairs.rest_length)
        stream.log(layout.SPRINGS, rr.LineStrips3D(strips, colors=colours))
    if anchored.start_rows.size:
        assert anchored.points is not None
        end = np.empty((anchored.start_rows.size, 3))
        gather_rows(position, anchored.start_rows, end)
        strips, colours = link_strips(anchored.points, end, anchored.rest_length)
        stream.log(layout.ANCHOR_SPRINGS, rr.LineStrips3D(strips, colors=colours))


def link_strips(start: np.ndarray, end: np.ndarray, rest: np.ndarray) -> tuple[pa.Array, pa.Array]:
    """Two-point strips from ``start`` to ``end`` ((S, 3), m) and their strain colours."""
    count = start.shape[0]
    pairs = np.empty((count, 2, 3), dtype=np.float32)
    colours = np.empty(count, dtype=np.uint32)
    segments_and_colours(start, end, rest, STRAIN_FOR_FULL_COLOUR, pairs, colours)
    offsets = pa.array(np.arange(0, 2 * count + 1, 2, dtype=np.int32))
    points = pa.FixedSizeListArray.from_arrays(pa.array(pairs.reshape(-1)), type=_STRIP_POINT_TYPE)
    strips = pa.ListArray.from_arrays(offsets, points, type=_STRIP_TYPE)
    return strips, pa.array(colours, type=pa.uint32())


def particle_looks(world: World) -> tuple[np.ndarray, np.ndarray]:
    """Radii (m, float32 (N,)) and packed colours (uint32 (N,)) of the live particles, in
    entity-id order.

    A sphere (:class:`~motes.components.Radius`) is drawn true to size, a buoyant particle as
    the sphere of its volume; others scale with the cube root of
    their mass relative to the median, from a base of 1% of the scene's extent. Immovable
    particles are dark grey, gravitating ones orange, the rest light blue.
    """
    columns = world.columns
    rows = world.rows(world.entity_ids)
    order = np.full(columns.count, -1, dtype=np.int64)  # row -> index in id order
    order[rows] = np.arange(rows.shape[0])
    position = columns.state.position[rows]
    extent = float(np.ptp(position, axis=0).max()) if rows.shape[0] > 1 else 1.0
    base = 0.01 * max(extent, 0.1)
    mass = columns.mass[rows]
    finite = np.isfinite(mass)
    median = float(np.median(mass[finite])) if finite.any() else 1.0
    scale = np.cbrt(np.where(finite, mass, median) / median)
    radii = base * np.clip(scale, 0.5, 2.0)
    buoys = world.table(Buoyancy)
    radii[order[buoys.rows]] = np.cbrt(3.0 * buoys.field("volume") / (4.0 * np.pi))
    spheres = world.table(Radius)
    sized = spheres.field("metres") > 0.0
    radii[order[spheres.rows[sized]]] = spheres.field("metres")[sized]  # true to size
    colours = np.full(rows.shape[0], 0x8CC8FFFF, dtype=np.uint32)
    colours[~finite] = 0x505050FF
    colours[order[world.table(Gravitating).rows]] = 0xFFA030FF
    return radii.astype(np.float32), colours


def liquid_surfaces(world: World) -> tuple[np.ndarray, np.ndarray] | None:
    """One thin box per liquid height, spanning the buoyant particles' x-y extent plus margin."""
    buoys = world.table(Buoyancy)
    if not buoys.count:
        return None
    position = world.columns.state.position
    heights = buoys.field("liquid_height")
    centres, half_sizes = [], []
    for height in np.unique(heights).tolist():
        rows = buoys.rows[heights == height]
        lo, hi = position[rows, :2].min(axis=0), position[rows, :2].max(axis=0)
        margin = 0.5 * max(float((hi - lo).max()), 1.0)
        centres.append([*(0.5 * (lo + hi)), height])
        half_sizes.append([*(0.5 * (hi - lo) + margin), 0.0])
    return np.array(centres), np.array(half_sizes)
