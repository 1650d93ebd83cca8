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

from motes.components import Anchor, Buoyancy, Gravitating
from motes.ecs.contracts import Links
from motes.ecs.world import World
from motes.systems.record import layout
from motes.systems.record.kernels import gather_rows, segments_and_colours
from motes.systems.record.layout import FLOAT32_MAX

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


def static_geometry_problem(world: World) -> str | None:
    """What in the static geometry a recording draws (buoy radii, anchor points, liquid
    surfaces) float32 cannot hold, naming the particle; None when it all fits."""
    radii, _ = particle_looks(world, exact=True)
    bad = np.flatnonzero(~(np.abs(radii) <= FLOAT32_MAX))
    if bad.size:
        label = world.label(int(world.columns.entity_ids[bad[0]]))
        radius = radii[bad[0]]
        return f"{label}: buoyancy: volume: its sphere's radius {radius:.3g} m is beyond float32"
    for entity, anchor in world.query(Anchor):
        if not np.all(np.abs(anchor.point) <= FLOAT32_MAX):
            return f"{world.label(entity)}: anchor: point: beyond float32 ({FLOAT32_MAX:.3g} m)"
    surfaces = liquid_surfaces(world)
    if surfaces is not None and not np.all(np.abs(surfaces[0]) <= FLOAT32_MAX):
        return f"buoyancy: liquid_height: a liquid surface is beyond float32 ({FLOAT32_MAX:.3g} m)"
    return None


def log_static(stream: rr.RecordingStream, world: World, layers: Layers) -> None:
    """View coordinates, particle sizes and colours, anchor points and liquid surfaces.

    ``ValueError`` if float32 cannot hold them (:func:`static_geometry_problem`): a recording
    never holds a non-finite value.
    """
    problem = static_geometry_problem(world)
    if problem is not None:
        raise ValueError(f"cannot record: {problem}")
    stream.log(layout.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    radii, colours = particle_looks(world)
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


def log_frame_layers(stream: rr.RecordingStream, position: np.ndarray, layers: Layers) -> None:
    """Particles, springs and anchor springs of one frame (time already set on ``stream``)."""
    stream.log(layout.PARTICLES, rr.Points3D(points_array(position)))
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


def particle_looks(world: World, exact: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Radii (m, float32 (N,); float64 with ``exact``) and packed colours (uint32 (N,)).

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
    with np.errstate(over="ignore", under="ignore"):  # a mass ratio beyond float64 is clipped
        scale = np.cbrt(np.where(finite, mass, median) / median)
    radii = base * np.clip(scale, 0.5, 2.0)
    for entity, buoyancy in world.query(Buoyancy):
        row = columns.rows([entity])[0]
        radii[row] = np.cbrt(buoyancy.volume * (3.0 / (4.0 * np.pi)))  # 3 V could overflow
    if exact:
        return radii, np.zeros(0, dtype=np.uint32)
    colours = np.full(columns.count, 0x8CC8FFFF, dtype=np.uint32)
    colours[~finite] = 0x505050FF
    gravitating = [entity for entity, _ in world.query(Gravitating)]
    if gravitating:
        colours[columns.rows(gravitating)] = 0xFFA030FF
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
        centres.append([*(0.5 * lo + 0.5 * hi), height])
        half_sizes.append([*(0.5 * (hi - lo) + margin), 0.0])
    # A surface wider than float32 holds is drawn as wide as it can be (centres are checked).
    return np.array(centres), np.minimum(np.array(half_sizes), FLOAT32_MAX)
