"""Every built-in scene reads at a glance in the viewer (issue 24), checked on what the recording
holds, without a browser: each scene is recorded briefly through ``motes run``, then its
blueprint's camera, the particles' drawn sizes and positions, the planes, anchors and fixed ends
are read back from the file and projected as Rerun's viewer would project them.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.chunk as rrc

from motes.cli.main import main
from motes.components import Radius
from motes.scene import builtin
from motes.scene.build import build_world
from motes.scene.builtin import list_scenes
from motes.scene.schema import load_scene

SCENES = [name for name, _ in list_scenes()]
BRIEF = 120
"""Steps each scene is recorded for: long enough that the projectile's shots and the bungee
jumper have moved metres and the fireworks' first rocket has burst (1.4 s at 60 Hz)."""
VIEWER_FIELD_OF_VIEW = np.radians(55.0)
"""Rerun's vertical view angle (its views are wider than tall, so this is the narrower one)."""
VIEW_HEIGHT_PX = 400.0
"""A small 3D view: a laptop's viewer window gives the 3D view about this many pixels high."""
MIN_RADIUS_PX = 2.0
"""The smallest radius, in pixels or UI points, a particle may be drawn with and still be seen."""


def read(path, entity: str, static: bool | None = None) -> pa.Table | None:
    """Every chunk of ``entity`` (only the static or temporal ones if told) as one table."""
    chunks = [
        c
        for c in rrc.RrdReader(path).stream()
        if c.entity_path == entity and static in (None, c.is_static)
    ]
    if not chunks:
        return None
    tables = [pa.Table.from_batches([c.to_record_batch()]) for c in chunks]
    return pa.concat_tables(tables, promote_options="default")


def camera(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The eye position, look target and up direction (m, (3,) each) of the 3D view in the last
    blueprint the recording holds."""
    reader = rrc.RrdReader(path)
    (store,) = reader.blueprints()
    rows = []
    for chunk in reader.stream(store=store):
        if chunk.entity_path.endswith("/EyeControls3D"):
            table = pa.Table.from_batches([chunk.to_record_batch()])
            rows += list(
                zip(
                    table.column("blueprint").to_pylist(),
                    table.column("EyeControls3D:position").to_pylist(),
                    table.column("EyeControls3D:look_target").to_pylist(),
                    table.column("EyeControls3D:eye_up").to_pylist(),
                    strict=True,
                )
            )
    assert rows, "the blueprint sets no camera"
    _, position, target, up = max(rows, key=lambda row: row[0])
    return np.array(position[0]), np.array(target[0]), np.array(up[0])


def project(points: np.ndarray, eye: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Depth along the view (m, (N,)) and the larger of the horizontal and vertical tangents of
    each point's angle off the view's axis, (N,)."""
    position, target, up = eye
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    upward = np.cross(right, forward)
    offsets = points - position
    depth = offsets @ forward
    off_axis = np.maximum(np.abs(offsets @ right), np.abs(offsets @ upward))
    return depth, off_axis / np.maximum(depth, 1e-12)


def positions_at(table: pa.Table, column: str) -> dict[int, np.ndarray]:
    """The positions (float (N, 3)) logged at each frame, by frame."""
    frames = table.column("frame").to_pylist()
    values = table.column(column).to_pylist()
    return {f: np.array(v, dtype=float).reshape(-1, 3) for f, v in zip(frames, values, strict=True)
            if f is not None and v is not None}  # fmt: skip


def box_corners(table: pa.Table) -> np.ndarray:
    """The eight corners of every logged ``Boxes3D`` box (m, (8 B, 3))."""
    centres = np.array(table.column("Boxes3D:centers")[0].as_py(), dtype=float)
    halves = np.array(table.column("Boxes3D:half_sizes")[0].as_py(), dtype=float)
    if "Boxes3D:quaternions" in table.column_names:
        quaternions = np.array(table.column("Boxes3D:quaternions")[0].as_py(), dtype=float)
    else:
        quaternions = np.tile([0.0, 0.0, 0.0, 1.0], (centres.shape[0], 1))
    corners = []
    for sign in np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]):
        local = sign * halves
        q, w = quaternions[:, :3], quaternions[:, 3:]
        turn = np.cross(q, local)
        corners.append(centres + local + 2.0 * w * turn + 2.0 * np.cross(q, turn))
    return np.concatenate(corners)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Each built-in scene recorded for :data:`BRIEF` steps, by name."""
    folder = tmp_path_factory.mktemp("viewer")
    paths = {}
    for name in SCENES:
        paths[name] = folder / f"{name}.rrd"
        assert main(["run", name, "--frames", str(BRIEF), "--out", str(paths[name])]) == 0
    return paths


def fixed_points(path) -> np.ndarray:
    """What is drawn and fixed: plane boxes' corners, anchor points, fixed ends and emitters
    (m, (K, 3))."""
    parts = [np.zeros((0, 3))]
    planes = read(path, "/world/planes", static=True)
    if planes is not None:
        parts.append(box_corners(planes))
    for entity in ("/world/anchors/points", "/world/fixed_ends", "/world/emitters"):
        table = read(path, entity, static=True)
        if table is not None:
            parts.append(np.array(table.column("Points3D:positions")[0].as_py(), dtype=float))
    return np.concatenate(parts)


@pytest.mark.parametrize("name", SCENES)
def test_the_camera_frames_every_particle_plane_and_anchor(name, recordings):
    """At frames 0 and the last, every particle, every plane box's corner, every anchor point,
    fixed end and emitter lies in front of the blueprint's eye and inside the viewer's view
    angle."""
    path = recordings[name]
    eye = camera(path)
    frames = positions_at(read(path, "/world/particles", static=False), "Points3D:positions")
    assert frames, "no particle positions recorded"
    first, last = min(frames), max(frames)
    points = np.concatenate([frames[first], frames[last], fixed_points(path)])
    if name not in ("fountain", "fireworks"):  # a changing world starts empty
        assert first == 0 and frames[0].shape[0] > 0
    depth, tangent = project(points, eye)
    assert np.all(depth > 0.0), "something drawn is behind the camera"
    assert tangent.max() <= np.tan(0.5 * VIEWER_FIELD_OF_VIEW), "something drawn is out of view"


@pytest.mark.parametrize("name", SCENES)
def test_every_particle_is_drawn_with_a_size_that_shows(name, recordings):
    """A point particle a few UI points across (a negative radius), a sphere true to its
    ``radius``; whichever, at least :data:`MIN_RADIUS_PX` on the screen at the eye's distance
    from the target, in a view :data:`VIEW_HEIGHT_PX` high."""
    path = recordings[name]
    radii = np.array(
        read(path, "/world/particles", static=True).column("Points3D:radii")[0].as_py()
    )
    assert radii.size > 0 and np.all(np.isfinite(radii)) and np.all(radii != 0.0)
    position, target, _ = camera(path)
    pixels_per_metre = 0.5 * VIEW_HEIGHT_PX / np.tan(0.5 * VIEWER_FIELD_OF_VIEW)
    on_screen = np.where(
        radii < 0.0, -radii, radii / np.linalg.norm(target - position) * pixels_per_metre
    )
    assert on_screen.min() >= MIN_RADIUS_PX, f"a particle drawn {on_screen.min():.2g} px in radius"
    world, _ = build_world(load_scene(builtin.resolve(name)))
    view = world.view
    if view.particle_count() and name not in ("fountain", "fireworks"):
        rows = view.live_rows()
        ids = view.columns.entity_ids[rows]
        index = {int(i): k for k, i in enumerate(np.sort(ids))}  # entity id -> drawing order
        spheres = view.table(Radius)
        metres = spheres.field("metres")
        for row, radius in zip(spheres.rows, metres, strict=True):
            if radius > 0.0:
                drawn = radii[index[int(view.columns.entity_ids[row])]]
                assert drawn == pytest.approx(radius, rel=1e-6)  # true to size


def unpack(colour: int) -> tuple[int, int, int, int]:
    """A packed RGBA colour's four channels."""
    return (colour >> 24) & 255, (colour >> 16) & 255, (colour >> 8) & 255, colour & 255


def test_cradle_s_pivots_are_drawn_smaller_than_its_balls(recordings):
    """The rods' fixed ends read as pivots, not as a second row of balls."""
    path = recordings["cradle"]
    balls = read(path, "/world/particles", static=True).column("Points3D:radii")[0].as_py()
    pivots = read(path, "/world/fixed_ends", static=True)
    (pivot,) = pivots.column("Points3D:radii")[0].as_py()
    assert 0.0 < pivot < 0.5 * min(balls)  # both in metres: 2 cm against 5 cm


def test_bungee_s_slack_cord_is_not_drawn_compressed(recordings):
    """The jumper starts 0.5 m from the bridge on a 20 m cord: slack, so grey (no force), where
    a spring that short would be full blue."""
    cords = read(recordings["bungee"], "/world/anchors/springs", static=False)
    frames = cords.column("frame").to_pylist()
    colours = cords.column("LineStrips3D:colors").to_pylist()
    (first,) = colours[frames.index(0)]
    red, green, blue, _ = unpack(first)
    assert red == green == blue  # grey


def test_bungee_s_taut_cord_is_drawn_stretched(tmp_path):
    """After 3 s the jumper is past the cord's 20 m (taut from about 2.2 s): towards red."""
    out = tmp_path / "bungee.rrd"
    assert main(["run", "bungee", "--frames", "300", "--out", str(out)]) == 0  # 3 s: taut
    cords = read(out, "/world/anchors/springs", static=False)
    frames = cords.column("frame").to_pylist()
    (last,) = cords.column("LineStrips3D:colors").to_pylist()[int(np.argmax(frames))]
    red, green, blue, _ = unpack(last)
    assert red > green and red > blue


def test_bridge_s_springs_are_not_full_red_at_rest(tmp_path):
    """Over its 5 s the bridge settles at 9-10 % strain: drawn stretched (red above blue) but in
    part colour (the grey channel left above 50 of 200), so a load that stretches it further
    would show; full colour is twice the strain at rest."""
    out = tmp_path / "bridge.rrd"
    assert main(["run", "bridge", "--out", str(out)]) == 0
    springs = read(out, "/world/springs", static=False)
    frames = springs.column("frame").to_pylist()
    colours = springs.column("LineStrips3D:colors").to_pylist()[int(np.argmax(frames))]
    for colour in colours:
        red, green, blue, _ = unpack(colour)
        assert red > blue and green > 50


def test_buoys_surface_is_translucent_blue(recordings):
    """Blue as the legend says, filled and translucent enough to see the buoys under it."""
    path = recordings["buoys"]
    liquid = read(path, "/world/liquid", static=True)
    (colour,) = liquid.column("Boxes3D:colors")[0].as_py()
    red, green, blue, alpha = unpack(colour)
    assert blue > max(red, green) and alpha <= 128
    assert liquid.column("Boxes3D:fill_mode")[0].as_py() == [
        int(rr.components.FillMode.Solid.value)
    ]
    legend = read(path, "/legend", static=True).column("TextDocument:text")[0].as_py()[0]
    assert "translucent blue" in legend


def test_orbits_draws_each_body_in_a_colour_of_its_own(recordings):
    colours = read(recordings["orbits"], "/world/particles", static=True)
    colours = colours.column("Points3D:colors")[0].as_py()
    assert len(colours) == 4 and len(set(colours)) == 4


@pytest.mark.parametrize(("name", "steps"), [("fireworks", 240), ("cloth", 1500)])
def test_a_live_camera_follows_a_scene_that_grows(name, steps, tmp_path, monkeypatch):
    """Watched live, every recorded frame's particles lie in the box the latest blueprint sent
    after it frames (fireworks start with an empty sky, the cloth falls out of its first
    framing), not much wider, and the camera is framed again a few times, not every frame."""
    from motes.systems.record import blueprint
    from motes.systems.record.recorder import RerunRecorder

    world, _ = build_world(load_scene(builtin.resolve(name)))
    stream = rr.RecordingStream("motes-test")
    out = tmp_path / f"{name}.rrd"
    stream.save(out)
    recorder = RerunRecorder(stream, every=4, live=True)
    sent: list[tuple[int, np.ndarray]] = []  # (frames written before it, bounds framed)
    original = blueprint.default_blueprint

    def spy(bounds=None, energy=True, contacts=False, *rest):
        written = 0 if recorder.writer is None else recorder.writer.frames_written
        sent.append((written, bounds))
        return original(bounds, energy, contacts, *rest)

    monkeypatch.setattr(blueprint, "default_blueprint", spy)
    world.add_system(recorder)
    recorder.begin(world.view, None, {})
    world.run(steps, float(load_scene(builtin.resolve(name)).settings.dt))
    recorder.close()
    stream.disconnect()
    live = sent[:-1]  # the last one is the file's, sent at close
    frames = positions_at(read(out, "/world/particles", static=False), "Points3D:positions")
    assert 2 <= len(live) <= 30
    for k, frame in enumerate(sorted(frames)):
        bounds = [b for written, b in live if written <= k + 1][-1]
        points = frames[frame]
        slack = 1e-6 * (1.0 + np.abs(bounds).max())  # the points are float32, the bounds not
        assert np.all(points >= bounds[0] - slack) and np.all(points <= bounds[1] + slack), frame
    # ...and no wider than a quarter of the extent each side (at least 0.1 m) beyond what was
    # drawn: the margins do not compound over the framings (the cloth's was 25 times too far)
    everything = np.concatenate(list(frames.values()))
    extent = everything.max(axis=0) - everything.min(axis=0)
    framed = live[-1][1][1] - live[-1][1][0]
    assert np.all(framed <= 1.5 * extent + 0.2 + 1e-9)


def test_orbits_draws_trails_in_each_body_s_colour(recordings):
    """Per recorded frame after the first, one segment per body from where it was at the previous
    recorded frame to where it is, in its colour; the blueprint shows the last 40 recorded
    frames of them (1,000 steps of the 25 a recorded frame, 2 s)."""
    path = recordings["orbits"]
    points = read(path, "/world/particles")
    colours = next(c for c in points.column("Points3D:colors").to_pylist() if c is not None)
    frames = positions_at(points, "Points3D:positions")
    trails = read(path, "/world/trails", static=False)
    strips = trails.column("LineStrips3D:strips").to_pylist()
    ordered = sorted(frames)
    assert len(strips) == len(ordered) - 1 > 0
    for frame, segments, drawn in zip(
        trails.column("frame").to_pylist(),
        strips,
        trails.column("LineStrips3D:colors").to_pylist(),
        strict=True,
    ):
        before = ordered[ordered.index(frame) - 1]
        segments = np.array(segments)  # (bodies, 2, 3)
        assert np.array_equal(segments[:, 0], frames[before])
        assert np.array_equal(segments[:, 1], frames[frame])
        assert drawn == colours
    reader = rrc.RrdReader(path)
    (store,) = reader.blueprints()
    ranges = [
        pa.Table.from_batches([c.to_record_batch()]).column("VisibleTimeRanges:ranges")[0].as_py()
        for c in reader.stream(store=store)
        if "overrides/world/trails" in c.entity_path
    ]
    assert ranges and {"timeline": "frame", "range": {"start": -1000, "end": 0}} in ranges[-1]


def test_orbits_is_seen_from_above(recordings):
    """A scene without gravity's up lying in the x-y plane is looked at from well above (62
    degrees), not squashed into a line at 21 degrees; scenes with gravity keep 21 degrees."""
    position, target, _ = camera(recordings["orbits"])
    look = (position - target) / np.linalg.norm(position - target)
    assert np.degrees(np.arcsin(look[2])) > 45.0
    position, target, _ = camera(recordings["bridge"])
    look = (position - target) / np.linalg.norm(position - target)
    assert np.degrees(np.arcsin(look[2])) < 30.0


@pytest.mark.parametrize("name", ["fountain", "fireworks"])
def test_emitters_are_drawn_where_their_particles_are_born(name, recordings):
    scene = load_scene(builtin.resolve(name))
    emitters = read(recordings[name], "/world/emitters", static=True)
    drawn = np.array(emitters.column("Points3D:positions")[0].as_py())
    assert np.array_equal(drawn, [list(e.position) for e in scene.emitters])
    (radius,) = emitters.column("Points3D:radii")[0].as_py()
    assert radius <= -MIN_RADIUS_PX  # UI points: seen at any distance


def test_a_crowd_of_point_particles_is_drawn_smaller_but_seen(recordings):
    """The 144-particle cloth: dots below the few-particle size, so its springs show, and still
    at least :data:`MIN_RADIUS_PX` points."""
    cloth = read(recordings["cloth"], "/world/particles", static=True)
    few = read(recordings["bridge"], "/world/particles", static=True)
    cloth_radii = -np.array(cloth.column("Points3D:radii")[0].as_py())
    movable = -np.array(few.column("Points3D:radii")[0].as_py())[1:-1]  # between the posts
    assert cloth_radii.min() >= MIN_RADIUS_PX and np.median(cloth_radii) < movable.min()


def test_a_galaxy_gets_no_trails(tmp_path):
    """Beyond 64 bodies trails would hide them: none are logged, nor asked of the blueprint."""
    from motes.systems.record.blueprint import TRAIL_BODIES

    bodies = "\n".join(
        f'[[particles]]\nname = "b{i}"\nposition = [{i}.0, {i % 7}.0, 0.0]\nmass = 1.0\n'
        "gravitating = true\n"
        for i in range(TRAIL_BODIES + 1)
    )
    scene = tmp_path / "galaxy.toml"
    scene.write_text(
        "[world]\ndt = 0.001\nframes = 4\ngravity = [0.0, 0.0, 0.0]\n\n"
        "[pairwise_gravity]\nG = 1.0\nsoftening = 0.1\n\n" + bodies
    )
    out = tmp_path / "galaxy.rrd"
    assert main(["run", str(scene), "--out", str(out)]) == 0
    assert read(out, "/world/trails") is None
    legend = read(out, "/legend", static=True).column("TextDocument:text")[0].as_py()[0]
    assert "trails" not in legend


def test_the_plots_span_the_whole_timeline(recordings):
    """Every plot's time axis is set to everything logged (stored as open ends), where the
    viewer's own default watched live is a window of about a minute around the cursor."""
    path = recordings["cradle"]  # energy and both contact plots
    reader = rrc.RrdReader(path)
    (store,) = reader.blueprints()
    axes = [
        pa.Table.from_batches([c.to_record_batch()]).column("TimeAxis:view_range")[-1].as_py()
        for c in reader.stream(store=store)
        if c.entity_path.endswith("/TimeAxis")
    ]
    assert len(axes) == 3 and all(a == [{"start": None, "end": None}] for a in axes)


@pytest.mark.parametrize("name", ["cradle", "rope-bridge"])
def test_a_frame_s_links_and_contacts_travel_with_its_points(name, recordings):
    """The rods, cables and contact plots of a frame are in a file's chunks of the same frames
    as its points, so a viewer that has loaded part of the file draws no rod away from its
    ball. (Issue 24 item 5 saw rods away from their particles while loading; in a file they are
    already aligned, so what it saw is elsewhere: this guards the file's part.)"""

    def chunk_frames(entity: str) -> list[tuple[int, ...]]:
        return sorted(
            tuple(c.to_record_batch().column("frame").to_pylist())
            for c in rrc.RrdReader(recordings[name]).stream()
            if c.entity_path == entity and not c.is_static
        )

    points = chunk_frames("/world/particles")
    assert points
    for entity in ("/world/rods", "/world/cables", "/contacts/count"):
        frames = chunk_frames(entity)
        if frames:
            assert frames == points, entity
