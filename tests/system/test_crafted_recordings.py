"""``motes replay`` of crafted and edited recordings: exit 1 (different) or 2 (unreadable), one
line, and never more simulation than the recording's own scene asks for (issue 14, 10 and 13)."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from motes.cli.main import main
from motes.ecs.world import World
from motes.replay.reader import read_recording

HUGE = "1" + "0" * 400


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """A bridge recording (10 particles, 9 springs): frames 0, 20, ..., 200, each a keyframe."""
    out = tmp_path_factory.mktemp("original") / "bridge.rrd"
    args = ["run", "bridge", "--out", str(out), "--frames", "200", "--record-every", "20"]
    assert main([*args, "--keyframe-every", "1"]) == 0
    return read_recording(out)


def replay(args: list[str], capsys) -> tuple[int, list[str], list[str]]:
    """``motes replay ARGS`` in process: status, stdout lines, stderr lines; every warning
    raised while it runs (Rerun's too) recorded and returned as stderr would print it."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        status = main(["replay", *args])
    captured = capsys.readouterr()
    err = captured.err.splitlines() + [str(w.message) for w in caught]
    return status, captured.out.splitlines(), err


def test_an_unedited_rewrite_replays_identical(original, rewrite_recording, tmp_path, capsys):
    path = rewrite_recording(original, tmp_path / "copy.rrd")
    status, out, err = replay([str(path)], capsys)
    assert status == 0 and err == [] and "identical" in out[0]


@pytest.mark.parametrize("from_frame", [None, "100"])
def test_a_scene_edited_to_add_a_particle_is_unreadable(
    from_frame, original, rewrite_recording, tmp_path, capsys
):
    extra = '\n[[particles]]\nname = "stowaway"\nposition = [0.0, 0.0, 9.0]\nmass = 1.0\n'
    path = rewrite_recording(original, tmp_path / "edited.rrd", scene=original.scene_text + extra)
    args = [str(path)] + (["--from", from_frame] if from_frame else [])
    status, _, err = replay(args, capsys)
    assert status == 2 and err == [f"error: {path}: its scene has 11 particles, its frames 10"]


def test_a_scene_edited_to_drop_a_spring_is_unreadable(
    original, rewrite_recording, tmp_path, capsys
):
    scene = original.scene_text
    cut = scene.rindex("[[springs]]")
    path = rewrite_recording(original, tmp_path / "edited.rrd", scene=scene[:cut])
    status, _, err = replay([str(path)], capsys)
    assert status == 2 and len(err) == 1 and "springs, its frames draw 9" in err[0]


@pytest.mark.parametrize(
    ("settings", "expected"),
    [
        ("not json {", "/settings is not JSON"),
        ("[1, 2, 3]", "/settings is not a JSON object"),
        ("[" * 100_000 + "]" * 100_000, "/settings is not JSON"),
        # (format 2: the exact state on keyframes only, as the original has it)
        ('{"format": 2, "dt": "fast"}', "dt: must be a number, got 'fast'"),
        (
            '{"format": 2, "dt": ' + HUGE + "}",
            "dt: must be finite, got an integer of about 401 digits",
        ),
        ('{"format": 2, "frames": -5}', "frames: must be >= 0"),
        ('{"format": 2, "integrator": "warp-drive"}', "unknown integrator 'warp-drive'"),
    ],
)
def test_bad_settings_are_unreadable(
    settings, expected, original, rewrite_recording, tmp_path, capsys
):
    path = rewrite_recording(original, tmp_path / "edited.rrd", settings=settings)
    status, _, err = replay([str(path)], capsys)
    assert status == 2 and len(err) == 1, err
    assert expected in err[0] and len(err[0]) < 300


def test_an_embedded_scene_with_a_huge_integer_is_unreadable(
    original, rewrite_recording, tmp_path, capsys
):
    scene = original.scene_text.replace("mass = inf", f"mass = {HUGE}", 1)
    path = rewrite_recording(original, tmp_path / "edited.rrd", scene=scene)
    status, _, err = replay([str(path)], capsys)
    assert status == 2 and len(err) == 1 and "mass: must be finite or inf" in err[0]


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        ({"state_extra": [0.0, 0.0]}, "expected 11 states of 61 values"),
        ({"state_field": "stat"}, "not laid out as motes writes it"),
    ],
)
def test_a_state_of_the_wrong_shape_or_name_is_unreadable(
    edit, expected, original, rewrite_recording, tmp_path, capsys
):
    path = rewrite_recording(original, tmp_path / "edited.rrd", **edit)
    status, _, err = replay([str(path)], capsys)
    assert status == 2 and len(err) == 1 and expected in err[0], err


def count_steps(monkeypatch) -> list[int]:
    """Count every World.step from now on."""
    steps = [0]
    original_step = World.step

    def step(self, dt):
        steps[0] += 1
        original_step(self, dt)

    monkeypatch.setattr(World, "step", step)
    return steps


@pytest.mark.parametrize(
    ("numbers", "expected"),
    [
        ([*range(0, 201, 20), 10**12], "frame 1000000000000 is not one the scene records"),
        ([*range(0, 201, 20), 210], "frame 210 is not one the scene records"),
        ([0, 20, 40, 50, *range(80, 201, 20), 220], "frame 50 is not"),
        ([0, 20, 20, *range(60, 201, 20), 220], "recorded twice"),
        ([-20, *range(20, 201, 20), 220], "frame -20 is negative"),
    ],
)
def test_frames_the_scene_would_not_record_are_unreadable_at_once(
    numbers, expected, original, rewrite_recording, tmp_path, capsys, monkeypatch
):
    indices = [*range(len(original.frames)), len(original.frames) - 1]
    path = rewrite_recording(original, tmp_path / "edited.rrd", frames=indices, numbers=numbers)
    steps = count_steps(monkeypatch)
    started = time.perf_counter()
    status, _, err = replay([str(path)], capsys)
    assert status == 2 and len(err) == 1 and expected in err[0], err
    assert steps[0] == 0 and time.perf_counter() - started < 10


def test_missing_frames_replay_the_frames_present(original, rewrite_recording, tmp_path, capsys):
    path = rewrite_recording(original, tmp_path / "sparse.rrd", frames=[0, 3, 7])
    status, out, err = replay([str(path)], capsys)
    assert status == 0 and err == [] and "compared 3 frames (frames 0..140;" in out[0]


def test_an_edited_state_differs(original, rewrite_recording, tmp_path, capsys):
    """1e-6 m added to plank-3's recorded z at frame 80: the line names the frame, the particle,
    the quantity and its component, both values (the replayed one is what the recording held)
    and their difference, which float64 of a ~1 m value carries to about 1e-16 m."""
    recorded = float(original.position[4, 3, 2])
    original.position[4, 3, 2] += 1e-6  # frame 80, plank-3, z
    edited = float(original.position[4, 3, 2])
    try:
        path = rewrite_recording(original, tmp_path / "nudged.rrd")
    finally:
        original.position[4, 3, 2] -= 1e-6
    status, out, err = replay([str(path)], capsys)
    assert status == 1 and err == []
    assert out[0].startswith(
        f"{path}: differs from frame 80: particle 'plank-3' position z: recorded {edited!r}, "
        f"replayed {recorded!r} (1.0e-06 m); compared 5 frames"
    ), out[0]


def test_a_batch_replay_prints_one_differs_line_per_file(
    original, rewrite_recording, tmp_path, capsys
):
    """Two edited files and an unedited one: a line each, the edited ones naming their own
    frame, particle and component."""
    paths = [rewrite_recording(original, tmp_path / "same.rrd")]
    for name, (k, row, axis) in {"a": (2, 1, 0), "b": (6, 7, 1)}.items():
        original.velocity[k, row, axis] += 1e-3
        try:
            paths.append(rewrite_recording(original, tmp_path / f"{name}.rrd"))
        finally:
            original.velocity[k, row, axis] -= 1e-3
    status, out, err = replay([str(p) for p in paths], capsys)
    assert status == 1 and err == [] and len(out) == 4, out
    assert out[0].startswith(f"{paths[0]}: identical")
    recorded = repr(float(original.velocity[2, 1, 0]) + 1e-3)
    replayed = repr(float(original.velocity[2, 1, 0]))
    assert out[1].startswith(
        f"{paths[1]}: differs from frame 40: particle 'plank-1' velocity x: recorded {recorded}, "
        f"replayed {replayed} (1.0e-03 m/s); compared 3 frames (frames 0..40;"
    ), out[1]
    assert out[2].startswith(
        f"{paths[2]}: differs from frame 120: particle 'plank-7' velocity y: recorded 0.001, "
        "replayed 0.0 (1.0e-03 m/s); compared 7 frames (frames 0..120;"
    ), out[2]
    assert out[3] == "1 of 3 reproduce"


@pytest.mark.parametrize("cut", [1, 20, 33, 5000])
def test_a_truncated_recording_gives_no_rerun_warning_lines(original, tmp_path, capsys, cut):
    data = Path(original.path).read_bytes()
    path = tmp_path / "cut.rrd"
    path.write_bytes(data[:-cut])
    status, _, err = replay([str(path)], capsys)
    assert status in (0, 2) and len(err) <= 1, err
    if status == 0:  # the frames survived the cut: then they must be the original's
        assert np.array_equal(read_recording(path).position, original.position)
