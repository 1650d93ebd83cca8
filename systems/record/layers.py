"""What a recording shows that does not change every frame: particle sizes and colours, anchor
points, emitters, liquid surfaces, the strain scale of the link colours, the legend.

Sizes: a sphere (:class:`~motes.components.Radius`) and a buoy (the sphere of its volume) are
drawn true to size, in metres; a point particle has no size, so it is drawn a few points of the
screen across, whatever the scene's extent or the camera's distance (Rerun reads a negative
radius as UI points), larger with its mass. Markers of fixed points (anchors, the ends rods and
cables hold to) are drawn smaller than the particles they hold.

Colours (packed RGBA): movable particles light blue, immovable ones slate grey and larger,
gravitating ones each a colour of its own (:data:`BODY_COLOURS`, orange first), anchor points
green, emitters red-orange, liquid surfaces translucent blue; links grey at rest, red
stretched, blue compressed, fully so from the strain :func:`strain_scale` picks for the world.
"""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import rerun as rr

from motes.components import Anchor, Buoyancy, Cable, Emitter, Gravitating, Plane, Radius, Rod
from motes.components.fields import FLOAT32_MAX
from motes.ecs.contracts import WorldView
from motes.systems.record import layout
from motes.systems.record.blueprint import TRAIL_BODIES, TRAIL_FRAMES
from motes.systems.record.columns import POINT
from motes.systems.record.figure import Figure, SegmentSet

MOVABLE = 0x8CC8FFFF
IMMOVABLE = 0x5A5F6EFF
ANCHOR = (60, 220, 110)
BODY_COLOURS = np.array(
    [0xFFA030FF, 0x56B4E9FF, 0xF0E442FF, 0xE0509CFF, 0x40D0A0FF, 0xB07CFFFF, 0xFF6040FF,
     0xC8C8C8FF],
    dtype=np.uint32,
)  # fmt: skip
"""Gravitating particles (bodies: a star, planets, moons) in entity-id order, each its own
colour; the eight repeat beyond eight bodies."""
EMITTER = (230, 80, 60)
"""Emitters: red-orange dots, :data:`EMITTER_SIZE` UI points, where their particles are born."""
EMITTER_SIZE = 5.0
LIQUID_COLOUR = [40, 110, 220, 70]
"""The liquid surface: blue, translucent enough to see the buoys beneath it."""
IMMOVABLE_SCALE = 1.6
"""Immovable particles are drawn this much larger than their mass alone would make them."""
POINT_SIZE = 4.0
"""A point particle of the median mass is drawn with this radius in UI points (about 1/100 of a
400-point-tall view) in a world of up to :data:`CROWD` particles; others from 0.75 to 2 times
it, by the cube root of their mass ratio."""
CROWD = 100
"""Beyond this many particles the dots shrink as the cube root of the count, to half size at
800 and no smaller, so that a cloth's springs show between them."""
MARKER_SIZE = 2.0
"""Radius (UI points) of a fixed-point marker among point particles: below the smallest
particle's (0.75 * :data:`POINT_SIZE`), so a marker never reads as one more particle."""
MARKER_FRACTION = 0.4
"""Among spheres, a fixed-point marker's radius is this fraction of the smallest sphere's."""
STRAIN_RANGE = (0.01, 1.0)
"""The strain of full colour is kept within these bounds (1 % to 100 %)."""


def points_array(position: np.ndarray) -> pa.Array:
    """(N, 3) float positions as the Arrow array of ``Points3D`` positions (float32, a copy)."""
    flat = pa.array(np.ascontiguousarray(position, dtype=np.float32).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, type=POINT)


def static_geometry_problem(world: WorldView) -> str | None:
    """What in the static geometry a recording draws (radii, anchor points, liquid surfaces)
    float32 cannot hold, naming the entity; None when it all fits. (Planes and the fixed points
    of rods and cables: :meth:`~motes.systems.record.contacts.ContactLayer.log_static`.)"""
    radii, _ = particle_looks(world, exact=True)
    bad = np.flatnonzero(~(np.abs(radii) <= FLOAT32_MAX))
    if bad.size:
        label = world.label(int(world.columns.entity_ids[world.live_rows()[bad[0]]]))
        return f"{label}: its drawn radius {radii[bad[0]]:.3g} m is beyond float32"
    anchors = world.table(Anchor)
    far = ~(np.abs(anchors.field("point")) <= FLOAT32_MAX).all(axis=1)
    if far.any():
        entity = int(anchors.entities[far].min())
        return f"{world.label(entity)}: anchor: point: beyond float32 ({FLOAT32_MAX:.3g} m)"
    surfaces = liquid_surfaces(world)
    if surfaces is not None and not np.all(np.abs(surfaces[0]) <= FLOAT32_MAX):
        return f"buoyancy: liquid_height: a liquid surface is beyond float32 ({FLOAT32_MAX:.3g} m)"
    return None


def log_static(stream: rr.RecordingStream, world: WorldView, figure: Figure, dynamic: bool) -> None:
    """View coordinates, particle sizes and colours, anchor points and liquid surfaces.

    A changing world's particles come and go, so they share one size and colour. ``ValueError``
    if float32 cannot hold them (:func:`static_geometry_problem`): a recording never holds a
    non-finite value."""
    problem = static_geometry_problem(world)
    if problem is not None:
        raise ValueError(f"cannot record: {problem}")
    stream.log(layout.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    radii, colours = particle_looks(world)
    if dynamic:
        none = np.array([-POINT_SIZE], np.float32)  # an emitter's sparks: point particles
        radii, colours = radii[:1] if radii.size else none, colours[:1]
    stream.log(layout.PARTICLES, rr.Points3D.from_fields(radii=radii, colors=colours), static=True)
    anchors = figure.anchors
    if anchors.count:
        radius = marker_radius(radii)
        stream.log(
            layout.ANCHOR_POINTS,
            rr.Points3D(points_array(anchors.point), colors=[ANCHOR], radii=radius),
            static=True,
        )
    emitters = [e.position for _, e in world.query(Emitter)]
    if emitters:
        stream.log(
            layout.EMITTERS,
            rr.Points3D(points_array(np.array(emitters)), colors=[EMITTER], radii=-EMITTER_SIZE),
            static=True,
        )
    surfaces = liquid_surfaces(world)
    if surfaces is not None:
        centres, half_sizes = surfaces
        stream.log(
            layout.LIQUID,
            rr.Boxes3D(
                centers=centres, half_sizes=half_sizes, colors=[LIQUID_COLOUR], fill_mode="solid"
            ),
            static=True,
        )


def particle_looks(world: WorldView, exact: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Radii (float32 (N,); float64 with ``exact``) and packed colours (uint32 (N,)) of the
    live particles, in entity-id order.

    A sphere (:class:`~motes.components.Radius`) is drawn true to size, a buoyant particle as
    the sphere of its volume (positive radii, m); a point particle as a dot of a fixed size on
    the screen (negative radii, UI points): :data:`POINT_SIZE` (less in a world of more than
    :data:`CROWD`) times the cube root of its mass relative to the median, within 0.75 to 2;
    immovable ones :data:`IMMOVABLE_SCALE` times it.
    Colours: see the module docstring.
    """
    columns = world.columns
    rows = world.live_rows()
    order = np.full(columns.count, -1, dtype=np.int64)  # row -> index in id order
    order[rows] = np.arange(rows.shape[0])
    crowd = max(0.5, min(1.0, float(np.cbrt(CROWD / max(rows.shape[0], 1)))))
    base = -POINT_SIZE * crowd  # negative: UI points
    mass = columns.mass[rows]
    finite = np.isfinite(mass)
    median = float(np.median(mass[finite])) if finite.any() else 1.0
    with np.errstate(over="ignore", under="ignore"):  # a mass ratio beyond float64 is clipped
        scale = np.cbrt(np.where(finite, mass, median) / median)
    radii = np.where(finite, base * np.clip(scale, 0.75, 2.0), base * IMMOVABLE_SCALE)
    buoys = world.table(Buoyancy)
    volume = buoys.field("volume")
    radii[order[buoys.rows]] = np.cbrt(volume * (3.0 / (4.0 * np.pi)))  # 3 V could overflow
    spheres = world.table(Radius)
    sized = spheres.field("metres") > 0.0
    radii[order[spheres.rows[sized]]] = spheres.field("metres")[sized]  # true to size
    if exact:
        return radii, np.zeros(0, dtype=np.uint32)
    colours = np.full(rows.shape[0], MOVABLE, dtype=np.uint32)
    colours[~finite] = IMMOVABLE
    bodies = np.sort(order[world.table(Gravitating).rows])  # in entity-id order
    colours[bodies] = body_colours(bodies.shape[0])
    return radii.astype(np.float32), colours


def body_colours(count: int) -> np.ndarray:
    """The colours (packed RGBA, uint32 (count,)) of ``count`` gravitating bodies in entity-id
    order: :data:`BODY_COLOURS`, repeating."""
    return BODY_COLOURS[np.arange(count) % BODY_COLOURS.shape[0]]


def marker_radius(radii: np.ndarray) -> float:
    """The radius to draw fixed-point markers with beside particles of ``radii`` (as
    :func:`particle_looks` gives them): :data:`MARKER_FRACTION` of the smallest sphere's (m)
    when every particle is one, else :data:`MARKER_SIZE` UI points (negative)."""
    if radii.size and bool(np.all(radii > 0.0)):
        return MARKER_FRACTION * float(radii.min())
    return -MARKER_SIZE


def liquid_surfaces(world: WorldView) -> tuple[np.ndarray, np.ndarray] | None:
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
        centres.append([*(0.5 * lo + 0.5 * hi), height])
        half_sizes.append([*(0.5 * (hi - lo) + margin), 0.0])
    # A surface wider than float32 holds is drawn as wide as it can be (centres are checked).
    return np.array(centres), np.minimum(np.array(half_sizes), FLOAT32_MAX)


def scene_bounds(world: WorldView, figure: Figure, particles: bool = True) -> np.ndarray | None:
    """Lower and upper corner (m, float64 (2, 3)) of the live particles (unless not
    ``particles``), the anchor points and the emitters; None when there is none of them."""
    parts = [figure.anchors.point]
    if particles:
        parts.append(world.columns.state.position[figure.order])
    parts.append(np.array([e.position for _, e in world.query(Emitter)]).reshape(-1, 3))
    points = np.concatenate(parts)
    if not points.shape[0]:
        return None
    return np.array([points.min(axis=0), points.max(axis=0)])


def strains(links: SegmentSet, position: np.ndarray) -> np.ndarray:
    """Relative strains (|d| - l) / l of ``links`` at ``position`` (rows, m), float64 (L,)."""
    start = position[links.start]
    end = np.where((links.end >= 0)[:, None], position[np.maximum(links.end, 0)], links.point)
    length = np.linalg.norm(start - end, axis=1)
    return (length - links.rest) / np.maximum(links.rest, 1e-9)


def strain_scale(world: WorldView, figure: Figure) -> float:
    """The relative strain drawn in full colour, from the world's own strains: twice the strain
    the world holds at rest, so that a structure at rest is drawn in half colour and what
    stretches it further shows, rounded up to a 1-2-5 step.

    The strain at rest is the larger of the 95th percentile of the strains now (a loaded
    structure starts stretched; slack bungee cords hold none) and the strain the links tied to
    fixed things would take holding every movable particle's weight (a structure at rest length
    sags to about that); within :data:`STRAIN_RANGE`; 5 % for a world without either.
    """
    links = [s for s in (figure.springs, figure.anchors) if s.count]
    if not links:
        return 0.05
    position = world.columns.state.position
    now = np.concatenate([strains(s, position) for s in links])
    bungee = np.concatenate([s.bungee for s in links])
    held = np.abs(now[~(bungee & (now < 0.0))])
    candidates = [float(np.percentile(held, 95))] if held.size else []
    load = _load_strain(world, figure)
    if load is not None:
        candidates.append(load)
    chosen = 2.0 * max(candidates) if candidates and max(candidates) > 0 else 0.05
    return _nice_up(float(np.clip(chosen, *STRAIN_RANGE)))


def _load_strain(world: WorldView, figure: Figure) -> float | None:
    """Total movable weight (N) over the stiffness times rest length of the links with a fixed
    end (an immovable particle or an anchor point): their strain if they shared the load."""
    mass = figure.mass
    movable = np.isfinite(mass)
    weight = float(np.sum(mass[figure.order][movable[figure.order]])) * float(
        np.linalg.norm(figure.gravity)
    )
    springs, anchors = figure.springs, figure.anchors
    tied = ~movable[springs.start] | ~movable[np.maximum(springs.end, 0)]
    k_l = np.concatenate(
        [(springs.stiffness * springs.rest)[tied], anchors.stiffness * anchors.rest]
    )
    k_l = k_l[k_l > 0]
    if weight <= 0 or not k_l.size:
        return None
    return weight / (k_l.size * float(np.median(k_l)))


def _nice_up(value: float) -> float:
    """The smallest of 1, 2 and 5 times a power of ten at or above ``value`` (> 0), to a
    rounding's margin (0.1 stays 0.1)."""
    power = 10.0 ** math.floor(math.log10(value))
    steps = np.array([1.0, 2.0, 5.0, 10.0]) * power
    return float(steps[np.argmax(steps >= value * (1.0 - 1e-9))])


def legend(world: WorldView, figure: Figure, full_strain: float, dynamic: bool) -> str:
    """The note the blueprint shows beside the 3D view: what the colours of this world mean."""
    percent = f"{100 * full_strain:g} %"
    lines = ["### What the colours mean", ""]
    if figure.springs.count or figure.anchors.count:
        lines.append(
            f"- **springs**: grey at rest length; **red** stretched, **blue** compressed, in full "
            f"colour from a strain (L - l) / l of **±{percent}** on (twice the strain the scene "
            f"holds at rest)."
        )
    if np.any(figure.springs.bungee) or np.any(figure.anchors.bungee):
        lines.append("- **bungee cords**: grey while slack (shorter than their rest length).")
    immovable = not np.all(np.isfinite(figure.mass[figure.order]))
    kinds = ["light blue: movable"]
    if immovable:
        kinds.append("**slate grey and larger**: immovable (mass inf)")
    if world.table(Gravitating).count:
        kinds.append("gravitating (pairwise gravity): a colour each, orange first")
    lines.append("- **particles**: " + "; ".join(kinds) + ".")
    if 0 < world.table(Gravitating).count <= TRAIL_BODIES and not dynamic:
        lines.append(f"- **trails**: where each gravitating body was over the last {TRAIL_FRAMES} "
                     "recorded frames, in its colour.")  # fmt: skip
    if figure.anchors.count:
        lines.append("- **green points**: the fixed ends of anchors.")
    if world.query(Emitter):
        lines.append("- **red-orange points**: emitters, where particles are born.")
    if world.table(Buoyancy).count:
        lines.append("- **translucent blue boxes**: liquid surfaces.")
    if world.query(Plane):
        lines.append("- **translucent grey boxes**: planes (ground, walls), around the particles.")
    if world.query(Rod):
        lines.append("- **grey lines**: rods (fixed lengths).")
    if world.query(Cable):
        lines.append("- **cables**: green while slack, orange when taut.")
    if any(b.point is not None for kind in (Rod, Cable) for _, b in world.query(kind)):
        lines.append("- **grey points**: the fixed points that rods and cables hold to.")
    if dynamic:
        lines.append("- particles come and go: all are drawn alike; `/world/ids` names them.")
    lines.append("- **energy**: kinetic, potential and total (J) at each recorded frame.")
    return "\n".join(lines)
