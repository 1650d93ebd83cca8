"""What a recording holds: layers a person wants to see, exact state, settings, blueprint."""

from __future__ import annotations

import io
import re
import textwrap

import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rrc

from motes.cli.main import main
from motes.cli.progress import Progress
from motes.replay.reader import read_recording
from motes.scene.build import build_world
from motes.scene.schema import parse_scene

LINKS = textwrap.dedent(
    """\
    [world]
    dt = 0.001
    frames = 20
    gravity = [0.0, 0.0, 0.0]
    record_every = 10

    [[particles]]
    name = "left"
    position = [0.0, 0.0, 0.0]
    mass = inf

    [[particles]]
    name = "stretched"
    position = [2.0, 0.0, 0.0]
    mass = 1.0
    anchor = { point = [2.0, 0.0, 1.0], stiffness = 5.0, rest_length = 0.5 }

    [[particles]]
    name = "squeezed"
    position = [0.0, 0.5, 0.0]
    mass = 1.0
    buoyancy = { volume = 0.001, max_depth = 0.05, liquid_height = -1.0, liquid_density = 1000.0 }

    [[springs]]
    a = "left"
    b = "stretched"
    stiffness = 10.0
    rest_length = 1.0

    [[springs]]
    a = "left"
    b = "squeezed"
    stiffness = 10.0
    rest_length = 1.0
    """
)


@pytest.fixture()
def recorded(tmp_path):
    scene, out = tmp_path / "links.toml", tmp_path / "links.rrd"
    scene.write_text(LINKS)
    assert main(["run", str(scene), "--out", str(out)]) == 0
    return out


def entity_columns(path, entity: str, static: bool | None = None) -> pa.Table:
    """Every chunk of ``entity`` as one table (only the static or the temporal ones if told)."""
    chunks = [
        c
        for c in rrc.RrdReader(path).stream()
        if c.entity_path == entity and static in (None, c.is_static)
    ]
    tables = [pa.Table.from_batches([c.to_record_batch()]) for c in chunks]
    return pa.concat_tables(tables, promote_options="default")


def unpack(colour: int) -> tuple[int, int, int]:
    return (colour >> 24) & 255, (colour >> 16) & 255, (colour >> 8) & 255


def test_springs_are_coloured_by_strain(recorded):
    table = entity_columns(recorded, "/world/springs")
    colours = table.column("LineStrips3D:colors")[0].as_py()  # frame 0, springs in id order
    (r1, _, b1), (r2, _, b2) = unpack(colours[0]), unpack(colours[1])
    assert r1 > 200 and b1 < 100  # stretched by 100 %: red
    # compressed by 50 %: blue, half of full colour (the scale's cap, 100 %, here)
    assert b2 > 200 and r2 <= 100
    strips = table.column("LineStrips3D:strips")[0].as_py()
    assert np.allclose(strips[0], [[0, 0, 0], [2, 0, 0]])


def test_anchors_liquid_and_view_are_drawn(recorded):
    assert entity_columns(recorded, "/world/anchors/springs").num_rows >= 1
    points = entity_columns(recorded, "/world/anchors/points").column("Points3D:positions")
    assert np.allclose(points[0].as_py(), [[2.0, 0.0, 1.0]])
    liquid = entity_columns(recorded, "/world/liquid")
    assert liquid.column("Boxes3D:centers")[0].as_py()[0][2] == -1.0
    assert entity_columns(recorded, "/world").num_rows == 1  # view coordinates
    radii = entity_columns(recorded, "/world/particles").column("Points3D:radii")
    values = next(r for r in radii.to_pylist() if r is not None)
    assert values[2] == pytest.approx((3 * 0.001 / (4 * np.pi)) ** (1 / 3), rel=1e-6)


def test_energies_are_recorded_and_match_the_world(recorded, tmp_path):
    world, _ = build_world(parse_scene(LINKS, "links"))
    expected = world.view.kinetic_energy() + world.view.potential_energy()
    total = entity_columns(recorded, "/energy/total", static=False)
    frames = total.column("frame").to_numpy()
    values = np.array([v[0] for v in total.column("Scalars:scalars").to_pylist()])
    assert values[np.argmin(frames)] == pytest.approx(expected, rel=1e-12)
    kinetic = entity_columns(recorded, "/energy/kinetic", static=False)
    kinetic = kinetic.column("Scalars:scalars").to_pylist()
    assert len(kinetic) == 3


def test_exact_state_and_settings_are_recorded(recorded):
    recording = read_recording(recorded)
    assert recording.frames.tolist() == [0, 10, 20]
    # Keyframes (every 10th recorded frame by default, and the last): frames 0 and 20.
    assert recording.keyframes.tolist() == [0, 2]
    assert recording.position.dtype == np.float64 and recording.position.shape == (2, 3, 3)
    assert recording.state_time[-1] == pytest.approx(0.02, rel=1e-12)
    assert recording.settings["dt"] == 0.001 and recording.settings["record_every"] == 10
    assert recording.settings["format"] == 3 and recording.settings["keyframe_every"] == 10


def test_a_default_blueprint_is_saved(recorded):
    assert rrc.RrdReader(recorded).blueprints()


def test_blow_up_is_logged_as_text(tmp_path):
    scene, out = tmp_path / "boom.toml", tmp_path / "boom.rrd"
    scene.write_text(LINKS.replace("dt = 0.001", "dt = 1.5").replace("frames = 20", "frames = 400"))
    assert main(["run", str(scene), "--out", str(out), "--record-every", "1"]) == 3
    log = entity_columns(out, "/log")
    texts = [row[0] for row in log.column("TextLog:text").to_pylist()]
    assert texts[0].startswith("warning: ") and "exceeds the predicted stability limit" in texts[0]
    assert "blew up at frame" in texts[-1]


def test_progress_shows_on_a_terminal_only():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    screen, pipe = Terminal(), io.StringIO()
    for stream in (screen, pipe):
        progress = Progress(100, stream)
        progress.last -= 1.0  # as if the last report were a second ago
        progress.update(50)
        progress.finish()
    shown = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", screen.getvalue())  # colours and cursor
    assert (
        re.search(r"frame +50/100", shown)
        and "50%" in shown
        and "frames/s" in shown
        and "s left" in shown
    )
    assert pipe.getvalue() == ""


def test_energy_series_have_names_and_distinct_colours(recorded):
    styles = {}
    for path in ("/energy/kinetic", "/energy/potential", "/energy/total"):
        table = entity_columns(recorded, path, static=True)
        styles[table.column("SeriesLines:names")[0].as_py()[0]] = table.column(
            "SeriesLines:colors"
        )[0].as_py()[0]
    assert set(styles) == {"kinetic", "potential", "total"}
    assert len(set(styles.values())) == 3


def test_the_legend_says_what_full_colour_means(recorded):
    text = read_recording(recorded).static_text["/legend"]
    # the scene's own strains, 100 % and -50 % at frame 0: twice them, capped at 100 %
    assert "±100 %" in text
    assert "green points" in text and "immovable" in text and "liquid" in text


def test_layers_can_be_left_out_but_never_the_exact_state(tmp_path, capsys):
    scene, out = tmp_path / "links.toml", tmp_path / "points.rrd"
    scene.write_text(LINKS)
    assert main(["run", str(scene), "--out", str(out), "--layers", "points"]) == 0
    paths = {c.entity_path for c in rrc.RrdReader(out).stream() if not c.is_static}
    assert "/world/particles" in paths and "/world/state" in paths
    assert not paths & {"/world/springs", "/world/anchors/springs", "/energy/total"}
    recording = read_recording(out)
    assert recording.settings["layers"] == ["points", "state"]
    assert main(["replay", str(out)]) == 0
    assert main(["run", str(scene), "--out", str(out), "--layers", "points,wind"]) == 2
    assert "unknown layer 'wind'" in capsys.readouterr().err


def test_explain_lists_what_each_layer_costs(tmp_path, capsys):
    scene = tmp_path / "links.toml"
    scene.write_text(LINKS)
    assert main(["run", str(scene), "--explain", "--no-record", "--layers", "points"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ")}
    assert "KB" in lines["points"] and "ms" in lines["points"]
    assert "not recorded" in lines["springs"] and "not recorded" not in lines["points"]
    assert "on each keyframe, 1 in 10" in lines["state"]
    # 3 particles: 36 B of float32 points; 6 N + 1 float64 of state every 10th frame.
    assert "0.0 KB" in lines["points"] and "0.2 KB on each keyframe" in lines["state"]
