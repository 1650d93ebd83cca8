"""Scene files with contacts: the new tables, their one-line errors, what a recording draws."""

from __future__ import annotations

import textwrap

import numpy as np
import pyarrow as pa
import pytest
import rerun.chunk as rrc

from motes.cli.main import main
from motes.components import Cable, ContactSettings, Plane, Radius, Rod
from motes.ecs.errors import SceneError
from motes.scene.build import build_world
from motes.scene.pile import SCENE_FILE, scene_text
from motes.scene.schema import parse_scene

SCENE = textwrap.dedent(
    """\
    [world]
    dt = 0.002
    frames = 300

    [contacts]
    restitution = 0.3
    friction = 0.5
    restitution_threshold = 0.05
    iterations = 2

    [[particles]]
    name = "ball"
    position = [0.0, 0.0, 1.05]
    mass = 0.1
    radius = 0.05

    [[particles]]
    name = "post"
    position = [1.0, 0.0, 2.0]
    mass = inf

    [[particles]]
    name = "bob"
    position = [1.0, 0.0, 1.0]
    mass = 1.0

    [[planes]]
    name = "ground"
    normal = [0.0, 0.0, 2.0]
    offset = 0.0
    restitution = 0.5
    friction = 0.8

    [[rods]]
    a = "bob"
    b = "post"

    [[cables]]
    a = "ball"
    point = [0.0, 0.0, 3.0]
    length = 3.0
    restitution = 0.5
    """
)


def test_the_tables_build_the_world():
    world, ids = build_world(parse_scene(SCENE, "s.toml"))
    assert world.contacts == ContactSettings(0.3, 0.5, 0.05, 2)
    ((_, ground),) = world.query(Plane)
    assert ground == Plane((0.0, 0.0, 1.0), 0.0, 0.5, 0.8)  # the normal normalised on load
    ((_, rod),) = world.query(Rod)
    assert (rod.a, rod.b, rod.length) == (ids[2], ids[1], 1.0)  # the distance in the file
    ((_, cable),) = world.query(Cable)
    assert (cable.point, cable.length, cable.restitution) == ((0.0, 0.0, 3.0), 3.0, 0.5)
    assert world.component(int(ids[0]), Radius).metres == 0.05
    assert not world.has(int(ids[1]), Radius)  # a point


def replace(old: str, new: str) -> str:
    assert old in SCENE
    return SCENE.replace(old, new)


BAD = [
    (replace("normal = [0.0, 0.0, 2.0]", "normal = [0.0, 0.0, 0.0]"),
     "s.toml: planes[0] (ground): normal: must be non-zero"),
    (replace("restitution = 0.5\nfriction = 0.8", "restitution = 1.5\nfriction = 0.8"),
     "s.toml: planes[0] (ground): restitution: must be in [0, 1], got 1.5"),
    (replace("friction = 0.8", "friction = -0.1"),
     "s.toml: planes[0] (ground): friction: must be >= 0, got -0.1"),
    (replace('b = "post"', 'b = "post"\npoint = [0.0, 0.0, 0.0]'),
     "s.toml: rods[0]: b: give exactly one of b and point"),
    (replace('a = "bob"\nb = "post"', 'a = "bob"'),
     "s.toml: rods[0]: b: give exactly one of b and point"),
    (replace('a = "bob"\nb = "post"', 'a = "bob"\nb = "post"\nlength = 0.0'),
     "s.toml: rods[0]: length: must be > 0, got 0.0"),
    (replace('a = "bob"\nb = "post"', 'a = "bob"\npoint = [1.0, 0.0, 1.0]'),
     "s.toml: rods[0]: length: missing, and the rod's ends coincide"),
    (replace('a = "bob"\nb = "post"', 'a = "post"\npoint = [0.0, 0.0, 0.0]'),
     "s.toml: rods[0]: a: the rod joins an immovable particle"),
    (replace("iterations = 2", "iterations = 0"),
     "s.toml: [contacts]: iterations: must be >= 1, got 0"),
    (replace("iterations = 2", "iterations = 2\nsweeps = 3"),
     "s.toml: [contacts]: sweeps: unknown key"),
    (replace('a = "ball"', 'a = "balloon"'),
     "s.toml: cables[0]: a: unknown particle 'balloon'"),
    (replace("radius = 0.05", "radius = -0.05"),
     "s.toml: particles[0] (ball): radius: must be >= 0, got -0.05"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_entries_are_one_line_errors_naming_file_entry_and_field(text, message):
    with pytest.raises(SceneError) as caught:
        parse_scene(text, "s.toml")
    assert str(caught.value).startswith(message)
    assert "\n" not in str(caught.value)


def test_a_bad_scene_exits_2_and_writes_nothing(tmp_path, capsys):
    scene, out = tmp_path / "bad.toml", tmp_path / "bad.rrd"
    scene.write_text(BAD[0][0])
    assert main(["run", str(scene), "--out", str(out)]) == 2
    assert not out.exists()
    assert "bad.toml: planes[0] (ground): normal" in capsys.readouterr().err


FAR = textwrap.dedent(
    """\
    [world]
    dt = 1.0
    frames = 40
    gravity = [0.0, 0.0, 0.0]

    [[particles]]
    name = "left"
    position = [X, 0.0, 0.0]
    velocity = [-V, 0.0, 0.0]
    mass = 1.0
    radius = 0.05

    [[particles]]
    name = "right"
    position = [-X, 0.0, 0.0]
    velocity = [V, 0.0, 0.0]
    mass = 1.0
    radius = 0.05

    [[particles]]
    name = "neighbour"
    position = [-X, 0.0, 0.09]
    mass = 1.0
    radius = 0.05
    """
)


def test_spheres_1e38_m_apart_simply_run(tmp_path, capsys):
    # The grid clamps cell coordinates (grid.CELL_LIMIT): it used to raise "particle coordinates
    # ... too far out for ... cells". The overlapping pair far out is still found and parted.
    scene, out = tmp_path / "far.toml", tmp_path / "far.rrd"
    scene.write_text(FAR.replace("-X", "-5e37").replace("X", "5e37").replace("V", "0.0"))
    assert main(["run", str(scene), "--out", str(out)]) == 0
    assert "Traceback" not in capsys.readouterr().err
    world = build_world(parse_scene(scene.read_text(), str(scene)))[0]
    world.run(3, 1.0)
    x = world.positions
    assert np.linalg.norm(x[2] - x[1]) >= 0.1 * (1 - 1e-12)  # the far pair no longer overlaps


def test_spheres_flying_apart_blow_up_with_exit_3_and_keep_their_frames(tmp_path, capsys):
    # 1e37 m/s apart: past float32 (3.4e38 m) after 34 steps. A blow-up (exit 3, one line),
    # with the frames before it kept; not a traceback from the grid.
    scene, out = tmp_path / "apart.toml", tmp_path / "apart.rrd"
    scene.write_text(FAR.replace("X", "0.0").replace("V", "1e37"))
    assert main(["run", str(scene), "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "blew up" in err[0] and "kept" in err[0]
    assert out.exists()


def test_the_box_scene_file_is_the_generators():
    assert SCENE_FILE.read_text(encoding="utf-8") == scene_text()


def entity(path, name: str) -> pa.Table | None:
    chunks = [c for c in rrc.RrdReader(path).stream() if c.entity_path == name]
    if not chunks:
        return None
    return pa.concat_tables(
        [pa.Table.from_batches([c.to_record_batch()]) for c in chunks], promote_options="default"
    )


def test_recording_draws_spheres_planes_rods_cables_and_contact_scalars(tmp_path):
    scene, out = tmp_path / "s.toml", tmp_path / "s.rrd"
    scene.write_text(SCENE)
    assert main(["run", str(scene), "--out", str(out)]) == 0
    assert entity(out, "/world/planes") is not None
    assert entity(out, "/world/rods") is not None and entity(out, "/world/cables") is not None
    ends = entity(out, "/world/fixed_ends")  # the cable's fixed point; the rod has none
    assert ends is not None and ends.column("Points3D:positions")[0].as_py() == [[0, 0, 3]]
    counts = entity(out, "/contacts/count")
    penetration = entity(out, "/contacts/max_penetration")
    assert counts is not None and penetration is not None
    column = next(c for c in counts.column_names if "Scalars:scalars" in c)
    values = np.concatenate([np.asarray(v).ravel() for v in counts[column].to_pylist() if v])
    assert values.max() >= 1  # the ball lands on the ground within the run
    particles = entity(out, "/world/particles")
    radii_column = next(c for c in particles.column_names if "radii" in c)
    radii = next(v for v in particles[radii_column].to_pylist() if v)
    assert radii[0] == pytest.approx(0.05)  # the sphere true to size


def test_check_reports_the_tunnelling_limit_and_warns_above_it(capsys):
    # bounce: balls of r = 0.1 m dropped from 1 m reach sqrt(2 g 1.0) = 4.43 m/s (the 1.1 m
    # centre above a floor at 0, less r: 1.0 m of drop... the estimate takes the centre's drop
    # to the floor plane, 1.1 m: 4.645 m/s). At dt = 0.05 s that is 0.23 m > 2 r = 0.2 m.
    assert main(["check", "bounce", "--dt", "0.05"]) == 0
    captured = capsys.readouterr()
    assert "ratio 1.16, TUNNELLING POSSIBLE" in captured.out
    assert "warning:" in captured.err and "use a smaller dt" in captured.err
    assert main(["check", "bounce"]) == 0
    captured = capsys.readouterr()
    assert "no tunnelling" in captured.out and "warning" not in captured.err


def blueprints_asked(name, tmp_path, monkeypatch):
    """Record three steps of built-in scene ``name``; return the world and the arguments of
    every default blueprint the recorder asked for, as (bounds, contacts) pairs."""
    import rerun as rr

    from motes.scene import builtin
    from motes.scene.build import build_world
    from motes.scene.schema import load_scene
    from motes.systems.record import blueprint
    from motes.systems.record.recorder import RerunRecorder

    asked: list[tuple[np.ndarray | None, bool]] = []
    original = blueprint.default_blueprint

    def spy(bounds=None, energy=True, contacts=False, *rest):
        asked.append((bounds, contacts))
        return original(bounds, energy, contacts, *rest)

    monkeypatch.setattr(blueprint, "default_blueprint", spy)
    world, _ = build_world(load_scene(builtin.resolve(name)))
    stream = rr.RecordingStream("motes-test")
    stream.save(tmp_path / "b.rrd")
    recorder = RerunRecorder(stream)
    world.add_system(recorder)
    recorder.begin(world.view, None, {})
    world.run(3, 1 / 600)
    recorder.close()
    stream.disconnect()
    return world, asked


@pytest.mark.parametrize(("name", "plots"), [("box", True), ("rope-bridge", False)])
def test_the_contact_plots_are_in_the_blueprint_where_contacts_can_happen(
    name, plots, tmp_path, monkeypatch
):
    """Spheres or planes: the contact count and overlap plots; rods and cables alone: none."""
    _, asked = blueprints_asked(name, tmp_path, monkeypatch)
    assert [contacts for _, contacts in asked] == [plots]


@pytest.mark.parametrize("name", ["box", "rope-bridge", "bounce"])
def test_the_camera_frames_the_planes_and_the_fixed_ends(name, tmp_path, monkeypatch):
    """The bounds the blueprint frames hold every plane box's corners and every fixed end of a
    rod or cable, not only the particles' path (the box's walls and the bridge's supports)."""
    from motes.scene import builtin
    from motes.scene.build import build_world
    from motes.scene.schema import load_scene
    from motes.systems.constraints.system import Gathered
    from motes.systems.record.contacts import plane_boxes

    start, _ = build_world(load_scene(builtin.resolve(name)))  # the state the recorder begins at
    gathered = Gathered()
    planes, links = gathered.planes(start.view), gathered.bonds(start.view)[0]
    fixed = [links.point[links.b < 0]]
    if planes.offset.shape[0]:
        fixed.append(plane_boxes(planes.normal, planes.offset, start.positions)[1])
    points = np.concatenate(fixed)
    assert points.shape[0] > 0
    _, asked = blueprints_asked(name, tmp_path, monkeypatch)
    ((bounds, _),) = asked
    assert np.all(points >= bounds[0] - 1e-12) and np.all(points <= bounds[1] + 1e-12)


def test_a_plane_box_corner_lies_on_its_plane():
    """The corners the camera frames are where the drawn box is: on the plane, half a diagonal
    from the box's centre, for a tilted normal too."""
    from motes.systems.record.contacts import plane_boxes

    normal = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -1.0, 0.0]])
    offset = np.array([0.0, 0.5, -2.0])
    position = np.array([[0.0, 0.0, 1.0], [1.0, 0.4, 2.0]])
    _, corners = plane_boxes(normal, offset, position)
    planes = np.tile(np.arange(3), 4)
    assert np.allclose(np.einsum("ij,ij->i", corners, normal[planes]), offset[planes])
    half = 0.75 * float(np.ptp(position, axis=0).max())
    centroid = position.mean(axis=0)
    centres = centroid - ((normal @ centroid) - offset)[:, None] * normal
    distance = np.linalg.norm(corners - centres[planes], axis=1)
    assert np.allclose(distance, half * np.sqrt(2.0))


def test_the_end_of_run_line_and_explain_say_what_the_solver_achieved(tmp_path, capsys):
    # The rope bridge's links hold 1e-9 on every step; the box reports its deepest overlap; a
    # triangle of rods that cannot close (3 m against 1 + 1) ends every step at its cap, and
    # the line says so instead of staying silent.
    assert main(["run", "rope-bridge", "--no-record", "--frames", "50"]) == 0
    line = capsys.readouterr().out.strip()
    residual = float(line.split("largest link residual ")[1].split()[0])
    assert residual <= 1e-9 and "0 of 50 steps above the residual 1e-09 (0 at the cap)" in line
    assert main(["run", "box", "--no-record", "--frames", "30", "--explain"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert any(s.startswith("  contacts: deepest overlap ") for s in out)  # --explain's line
    assert "; contacts: deepest overlap " in out[-1] and "link residual" not in out[-1]
    loop = tmp_path / "loop.toml"
    loop.write_text(
        textwrap.dedent(
            """\
            [world]
            dt = 0.01
            frames = 20
            gravity = [0.0, 0.0, 0.0]
            """
        )
        + "".join(
            f'[[particles]]\nname = "p{k}"\nposition = [{x}, 0.0, 0.0]\nmass = 1.0\n'
            for k, x in enumerate((0.0, 1.0, 2.0))
        )
        + "".join(
            f'[[rods]]\na = "{a}"\nb = "{b}"\nlength = {length}\n'
            for a, b, length in (("p0", "p1", 1.0), ("p1", "p2", 1.0), ("p0", "p2", 3.0))
        )
    )
    assert main(["run", str(loop), "--no-record"]) == 0
    line = capsys.readouterr().out.strip()
    assert "20 of 20 steps above the residual 1e-09 (20 at the cap)" in line
