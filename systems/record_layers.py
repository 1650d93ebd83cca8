"""What a recorded frame shows: Rerun archetypes built from a state snapshot and the world's model.

Arrays go to Rerun as ready-made Arrow arrays: the SDK's own conversion of 20,000 line strips
costs ~3 ms, the Arrow route ~50 us, which is what keeps recording cheap next to simulating.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.components import LineStrip3DBatch, Position3DBatch

from components import Buoyancy
from ecs.world import World
from systems.record_kernels import gather_rows, segments_and_colours

STRAIN_FOR_FULL_COLOUR = 0.05
"""Relative strain (L - l) / l drawn fully red (tension) or fully blue (compression)."""

_STRIP_TYPE = LineStrip3DBatch._ARROW_DATATYPE
_STRIP_POINT_TYPE = _STRIP_TYPE.value_type
_POINT_TYPE = Position3DBatch._ARROW_DATATYPE


def default_blueprint() -> rrb.Blueprint:
    """The layout a recording opens with: the 3D world beside the energy plot."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="world"),
            rrb.TimeSeriesView(origin="/energy", name="energy (J)"),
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
    """The model-derived geometry of a world that recordings draw, gathered once per rebuild."""

    spring_a: np.ndarray
    spring_b: np.ndarray
    spring_rest: np.ndarray
    anchor_rows: np.ndarray
    anchor_points: np.ndarray
    anchor_rest: np.ndarray

    @classmethod
    def of(cls, world: World) -> Layers:
        springs = next((m for m in world.force_models() if m.name == "springs"), None)
        anchors = next((m for m in world.force_models() if m.name == "anchors"), None)
        empty_rows, empty_points = np.zeros(0, np.int64), np.zeros((0, 3))
        by_id = springs.in_entity_order() if springs else empty_rows  # drawn in entity order
        return cls(
            spring_a=springs.end_a[by_id] if springs else empty_rows,
            spring_b=springs.end_b[by_id] if springs else empty_rows,
            spring_rest=springs.rest_length[by_id] if springs else np.zeros(0),
            anchor_rows=anchors.rows if anchors else empty_rows,
            anchor_points=anchors.point if anchors else empty_points,
            anchor_rest=anchors.rest_length if anchors else np.zeros(0),
        )


def log_static(stream: rr.RecordingStream, world: World, layers: Layers) -> None:
    """View coordinates, particle sizes and colours, anchor points and liquid surfaces."""
    stream.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    radii, colours = particle_looks(world)
    stream.log(
        "/world/particles", rr.Points3D.from_fields(radii=radii, colors=colours), static=True
    )
    if layers.anchor_rows.size:
        stream.log(
            "/world/anchors/points",
            rr.Points3D(
                points_array(layers.anchor_points), colors=[255, 200, 0], radii=radii.min()
            ),
            static=True,
        )
    surfaces = liquid_surfaces(world)
    if surfaces is not None:
        centres, half_sizes = surfaces
        stream.log(
            "/world/liquid",
            rr.Boxes3D(centers=centres, half_sizes=half_sizes, colors=[40, 110, 220, 90]),
            static=True,
        )


def log_frame_layers(stream: rr.RecordingStream, position: np.ndarray, layers: Layers) -> None:
    """Particles, springs and anchor springs of one frame (time already set on ``stream``)."""
    stream.log("/world/particles", rr.Points3D(points_array(position)))
    if layers.spring_a.size:
        start = np.empty((layers.spring_a.size, 3))
        end = np.empty_like(start)
        gather_rows(position, layers.spring_a, start)
        gather_rows(position, layers.spring_b, end)
        strips, colours = link_strips(start, end, layers.spring_rest)
        stream.log("/world/springs", rr.LineStrips3D(strips, colors=colours))
    if layers.anchor_rows.size:
        end = np.empty((layers.anchor_rows.size, 3))
        gather_rows(position, layers.anchor_rows, end)
        strips, colours = link_strips(layers.anchor_points, end, layers.anchor_rest)
        stream.log("/world/anchors/springs", rr.LineStrips3D(strips, colors=colours))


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
    """Radii (m, float32 (N,)) and packed colours (uint32 (N,)) of the particles.

    A buoyant particle is drawn as the sphere of its volume; others scale with the cube root of
    their mass relative to the median, from a base of 1% of the scene's extent. Immovable
    particles are dark grey, gravitating ones orange, the rest light blue.
    """
    columns = world.columns
    position = columns.state.position
    extent = float(np.ptp(position, axis=0).max()) if columns.count > 1 else 1.0
    base = 0.01 * max(extent, 0.1)
    mass = columns.mass
    finite = np.isfinite(mass)
    median = float(np.median(mass[finite])) if finite.any() else 1.0
    scale = np.cbrt(np.where(finite, mass, median) / median)
    radii = base * np.clip(scale, 0.5, 2.0)
    for entity, buoyancy in world.query(Buoyancy):
        row = columns.rows([entity])[0]
        radii[row] = np.cbrt(3.0 * buoyancy.volume / (4.0 * np.pi))
    colours = np.full(columns.count, 0x8CC8FFFF, dtype=np.uint32)
    colours[~finite] = 0x505050FF
    gravitating = [m for m in world.force_models() if m.name == "pairwise-gravity"]
    if gravitating:
        colours[gravitating[0].rows] = 0xFFA030FF
    return radii.astype(np.float32), colours


def liquid_surfaces(world: World) -> tuple[np.ndarray, np.ndarray] | None:
    """One thin box per liquid height, spanning the buoyant particles' x-y extent plus margin."""
    items = world.query(Buoyancy)
    if not items:
        return None
    position = world.columns.state.position
    centres, half_sizes = [], []
    for height in sorted({b.liquid_height for _, b in items}):
        rows = world.columns.rows([e for e, b in items if b.liquid_height == height])
        lo, hi = position[rows, :2].min(axis=0), position[rows, :2].max(axis=0)
        margin = 0.5 * max(float((hi - lo).max()), 1.0)
        centres.append([*(0.5 * (lo + hi)), height])
        half_sizes.append([*(0.5 * (hi - lo) + margin), 0.0])
    return np.array(centres), np.array(half_sizes)
