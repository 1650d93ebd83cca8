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


def eye(bounds: np.ndarray) -> rrb.EyeControls3D | None:
    """An orbital eye framing ``bounds`` (float64 (2, 3): lower and upper corner, m): looking at
    their centre along :data:`LOOK_FROM`, from the distance at which all eight corners fit
    :data:`FIELD_OF_VIEW`, times :data:`MARGIN`. None (the viewer's own camera) when the eye
    would stand beyond what the blueprint's float32 holds."""
    lower, upper = bounds
    target = 0.5 * lower + 0.5 * upper
    position = target + distance(bounds) * LOOK_FROM
    if not np.all(np.abs(position) <= FLOAT32_MAX):
        return None
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=position, look_target=target,
        eye_up=[0.0, 0.0, 1.0],
    )  # fmt: skip


def distance(bounds: np.ndarray) -> float:
    """How far (m) from the centre of ``bounds`` along :data:`LOOK_FROM` the eye must stand."""
    lower, upper = bounds
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    offsets = lower + corners * (upper - lower) - 0.5 * (lower + upper)
    right = np.cross(-LOOK_FROM, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -LOOK_FROM)
    spread = np.maximum(np.abs(offsets @ right), np.abs(offsets @ up))
    needed = offsets @ LOOK_FROM + spread / np.tan(0.5 * FIELD_OF_VIEW)
    return MARGIN * max(float(needed.max()), 0.1)


def default_blueprint(
    bounds: np.ndarray | None = None, energy: bool = True, contacts: bool = False
) -> rrb.Blueprint:
    """The 3D world (framing ``bounds`` if given) beside the energy plot, the contact plot (with
    ``contacts``: the count, and the deepest overlap) and the legend."""
    world = rrb.Spatial3DView(
        origin=layout.WORLD, name="world", eye_controls=None if bounds is None else eye(bounds)
    )
    side: list[rrb.View] = []
    if energy:
        side.append(
            rrb.TimeSeriesView(
                origin=layout.ENERGY, name="energy (J)", plot_legend=rrb.PlotLegend(visible=True)
            )
        )
    if contacts:  # two plots: a count and a length do not share an axis
        side.append(rrb.TimeSeriesView(origin=layout.CONTACT_COUNT, name="contacts"))
        side.append(rrb.TimeSeriesView(origin=layout.MAX_PENETRATION, name="deepest overlap (m)"))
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
