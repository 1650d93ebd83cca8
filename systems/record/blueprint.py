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

from motes.systems.record import layout

LOOK_FROM = np.array([0.3, -1.0, 0.4]) / np.linalg.norm([0.3, -1.0, 0.4])
"""Direction from the target to the eye: in front (-y), a little right (+x) and above (+z)."""
DISTANCE = 2.4
"""Eye distance in radii of the bounding sphere: a sphere fits a 55-degree view from 2.2 radii;
the rest is margin (checked by eye in the web viewer)."""
SERIES = {
    layout.KINETIC: ("kinetic", [230, 90, 60]),
    layout.POTENTIAL: ("potential", [70, 140, 240]),
    layout.TOTAL: ("total", [60, 170, 90]),
}
"""Each energy series' name and colour."""
LEGEND = "/legend"
"""Static ``TextDocument`` (markdown): what the colours mean."""


def eye(bounds: np.ndarray) -> rrb.EyeControls3D:
    """An orbital eye framing ``bounds`` (float64 (2, 3): lower and upper corner, m)."""
    lower, upper = bounds
    target = 0.5 * (lower + upper)
    radius = max(0.5 * float(np.linalg.norm(upper - lower)), 0.05)
    position = target + DISTANCE * radius * LOOK_FROM
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=position, look_target=target, eye_up=[0.0, 0.0, 1.0]
    )


def default_blueprint(bounds: np.ndarray | None = None, energy: bool = True) -> rrb.Blueprint:
    """The 3D world (framing ``bounds`` if given) beside the energy plot over the legend."""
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
    side.append(rrb.TextDocumentView(origin=LEGEND, name="legend"))
    shares = [3, 1] if energy else [1]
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
