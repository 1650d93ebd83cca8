"""How a recording opens: the 3D world framed whole, the energy plot, the colour legend.

The camera looks at the centre of the scene's bounds from the front, a little to the side and
above (z up), from far enough that a sphere around the bounds fits the view; the recorder sends
the blueprint at the start with the first frame's bounds and again at the end with the bounds of
every frame drawn, so a finished recording opens framing everything that happened.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from motes.components.fields import FLOAT32_MAX
from motes.systems.record import layout

LOOK_FROM = np.array([0.3, -1.0, 0.4]) / np.linalg.norm([0.3, -1.0, 0.4])
"""Direction from the target to the eye: in front (-y), a little right (+x) and above (+z)."""
LOOK_DOWN = np.array([0.3, -1.0, 2.0]) / np.linalg.norm([0.3, -1.0, 2.0])
"""The same from 62 degrees above: for a scene without up (no uniform gravity) that lies flat in
the x-y plane, as orbits do, which :data:`LOOK_FROM`'s 21 degrees would squash."""
FLAT = 0.1
"""A scene is flat when its z extent is at most this fraction of its larger x-y extent."""
TRAIL_FRAMES = 40
"""The trails of gravitating bodies show the last this many recorded frames."""
TRAIL_BODIES = 64
"""Worlds of more gravitating bodies than this (a galaxy) get no trails: a crowd of trails hides
the bodies, and would cost more than the points themselves."""
FIELD_OF_VIEW = np.radians(50.0)
"""The view angle the eye is placed for, narrower than the viewer's own (about 55 degrees
vertically, more across), so every corner of the bounds shows with a margin."""
MARGIN = 1.1
"""The eye stands this much farther than the bounds' corners just fitting would need."""
SERIES = {
    layout.KINETIC: ("kinetic", [230, 90, 60]),
    layout.POTENTIAL: ("potential", [70, 140, 240]),
    layout.TOTAL: ("total", [60, 170, 90]),
}
"""Each energy series' name and colour."""
LEGEND = "/legend"
"""Static ``TextDocument`` (markdown): what the colours mean."""


def eye(bounds: np.ndarray, down: bool = False) -> rrb.EyeControls3D | None:
    """An orbital eye framing ``bounds`` (float64 (2, 3): lower and upper corner, m): looking at
    their centre along :data:`LOOK_FROM` (:data:`LOOK_DOWN` if ``down``), from the distance at
    which all eight corners fit :data:`FIELD_OF_VIEW`, times :data:`MARGIN`. None (the viewer's
    own camera) when the eye would stand beyond what the blueprint's float32 holds."""
    lower, upper = bounds
    target = 0.5 * lower + 0.5 * upper
    look = LOOK_DOWN if down else LOOK_FROM
    position = target + distance(bounds, look) * look
    if not np.all(np.abs(position) <= FLOAT32_MAX):
        return None
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=position, look_target=target,
        eye_up=[0.0, 0.0, 1.0],
    )  # fmt: skip


def distance(bounds: np.ndarray, look: np.ndarray = LOOK_FROM) -> float:
    """How far (m) from the centre of ``bounds`` along ``look`` (unit (3,), from the target to
    the eye) the eye must stand."""
    lower, upper = bounds
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    offsets = lower + corners * (upper - lower) - 0.5 * (lower + upper)
    right = np.cross(-look, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -look)
    spread = np.maximum(np.abs(offsets @ right), np.abs(offsets @ up))
    needed = offsets @ look + spread / np.tan(0.5 * FIELD_OF_VIEW)
    return MARGIN * max(float(needed.max()), 0.1)


def flat(bounds: np.ndarray) -> bool:
    """Whether ``bounds`` ((2, 3), m) lie flat in the x-y plane (see :data:`FLAT`)."""
    extent = bounds[1] - bounds[0]
    return bool(extent[2] <= FLAT * max(extent[0], extent[1]) and max(extent[:2]) > 0.0)


def trail_ranges(steps: int, seconds: float | None) -> rrb.VisibleTimeRanges:
    """What the 3D view shows of the trails: the last ``steps`` steps on the ``frame`` timeline
    and (if known) the last ``seconds`` s on ``sim_time``, up to the time cursor."""
    now = rrb.TimeRangeBoundary.cursor_relative()
    ranges = [
        rrb.VisibleTimeRange(
            layout.FRAME, start=rrb.TimeRangeBoundary.cursor_relative(seq=-steps), end=now
        )
    ]
    if seconds is not None and np.isfinite(seconds):
        start = rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds)
        ranges.append(rrb.VisibleTimeRange(layout.SIM_TIME, start=start, end=now))
    return rrb.VisibleTimeRanges(ranges)


def whole_timeline() -> rrb.TimeAxis:
    """A plot's time axis spanning everything logged (the viewer's own default, watched live,
    is a window of about a minute around the time cursor)."""
    everything = rrb.TimeRangeBoundary.infinite()
    return rrb.TimeAxis(view_range=rr.TimeRange(start=everything, end=everything))


def default_blueprint(
    bounds: np.ndarray | None = None,
    energy: bool = True,
    contacts: bool = False,
    trail: rrb.VisibleTimeRanges | None = None,
    upless: bool = False,
) -> rrb.Blueprint:
    """The 3D world (framing ``bounds`` if given; from above if the world is ``upless``, without
    uniform gravity, and lies :func:`flat`) beside the energy plot, the contact plot (with
    ``contacts``: the count, and the deepest overlap) and the legend; ``trail``: how much of the
    trails the 3D view shows (:func:`trail_ranges`)."""
    controls = None if bounds is None else eye(bounds, down=upless and flat(bounds))
    world = rrb.Spatial3DView(
        origin=layout.WORLD, name="world", eye_controls=controls,
        overrides=None if trail is None else {layout.TRAILS: trail},
    )  # fmt: skip
    side: list[rrb.View] = []
    if energy:
        side.append(
            rrb.TimeSeriesView(
                origin=layout.ENERGY,
                name="energy (J)",
                plot_legend=rrb.PlotLegend(visible=True),
                axis_x=whole_timeline(),
            )
        )
    if contacts:  # two plots: a count and a length do not share an axis
        side.append(
            rrb.TimeSeriesView(
                origin=layout.CONTACT_COUNT, name="contacts", axis_x=whole_timeline()
            )
        )
        side.append(
            rrb.TimeSeriesView(
                origin=layout.MAX_PENETRATION, name="deepest overlap (m)", axis_x=whole_timeline()
            )
        )
    side.append(rrb.TextDocumentView(origin=LEGEND, name="legend"))
    # the energy plot tallest, the contact plots small, the legend tall enough to read
    shares = ([3] if energy else []) + ([1, 1] if contacts else []) + [2 if contacts else 1]
    return rrb.Blueprint(
        rrb.Horizontal(world, rrb.Vertical(*side, row_shares=shares), column_shares=[3, 2]),
        collapse_panels=True,
    )


def log_series_styles(stream: rr.RecordingStream) -> None:
    """Static names and colours of the energy series, so the plot's legend tells them apart."""
    for path, (name, colour) in SERIES.items():
        stream.log(path, rr.SeriesLines(colors=[colour], names=[name], widths=[2.0]), static=True)


def log_legend(stream: rr.RecordingStream, text: str) -> None:
    stream.log(LEGEND, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def send(stream: rr.RecordingStream, blueprint: rrb.Blueprint) -> None:
    """Make ``blueprint`` the recording's active and default layout."""
    stream.send_blueprint(blueprint, make_active=True, make_default=True)
