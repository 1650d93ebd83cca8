"""The recording format: keyframes, the version-1 recordings kept as fixtures, chunks and their
buffers, nanoseconds on the sim_time timeline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.chunk as rrc

from motes.cli.main import main
from motes.replay import testing
from motes.replay.reader import read_recording
from motes.replay.replay import replay
from motes.systems.record import layout
from motes.systems.record.columns import POINTS, POSITIONS, Chunk, nanoseconds

FORMAT1 = Path(__file__).resolve().parents[1] / "fixtures" / "format1"
"""Recordings written by the release before keyframes (format 1: the exact state on every
recorded frame): the golden bridge and fountain of commit 3389471."""


@pytest.mark.parametrize("name", ["bridge", "fountain"])
def test_a_format_1_recording_still_replays(name):
    path = FORMAT1 / f"{name}.rrd"
    recording = read_recording(path)
    assert recording.format == 1 and "format" not in recording.settings
    assert recording.keyframes.tolist() == list(range(len(recording.frames)))
    result = testing.assert_reproduces(path)
    assert result.frames_compared == len(recording.frames) == result.keyframes
    middle = int(recording.frames[len(recording.frames) // 2])
    restarted = testing.assert_reproduces(path, from_frame=middle)
    assert restarted.first_frame == middle  # every frame of format 1 is a keyframe


def run(tmp_path, *args: str) -> Path:
    out = tmp_path / "run.rrd"
    assert main(["run", *args, "--out", str(out)]) == 0
    return out


def test_keyframes_are_frame_0_every_kth_recorded_frame_and_the_last(tmp_path):
    out = run(
        tmp_path, "bridge", "--frames", "130", "--record-every", "10", "--keyframe-every", "4"
    )
    recording = read_recording(out)
    assert recording.frames.tolist() == list(range(0, 131, 10))
    assert recording.frames[recording.keyframes].tolist() == [0, 40, 80, 120, 130]
    assert recording.position.shape == (5, 10, 3) and recording.settings["keyframe_every"] == 4


def test_a_run_stopped_by_a_blow_up_ends_on_a_keyframe(tmp_path):
    out = tmp_path / "boom.rrd"
    args = ["run", "bridge", "--dt", "0.5", "--frames", "400", "--record-every", "1"]
    assert main([*args, "--out", str(out)]) == 3
    recording = read_recording(out)
    assert recording.keyframes[-1] == len(recording.frames) - 1  # the last frame before the stop
    assert replay(recording).identical


def test_replay_compares_float32_points_between_keyframes(tmp_path):
    """A frame's points differing by one float32 ulp, the exact state untouched, is caught."""
    out = run(tmp_path, "bridge", "--frames", "30", "--record-every", "10", "--keyframe-every", "3")
    recording = read_recording(out)
    assert recording.keyframes.tolist() == [0, 3]
    recording.points[1, 4, 0] = np.nextafter(recording.points[1, 4, 0], np.float32(np.inf))
    result = replay(recording)
    assert result.mismatch is not None and result.mismatch.frame == 10
    assert result.mismatch.quantity == "position (float32)" and result.mismatch.row == 4


def test_overwriting_the_state_right_after_logging_leaves_the_file_as_logged(tmp_path):
    """The simulation thread's only work is a copy into a ring slot, after which the world may
    change at once: each frame in the file holds the state at its log call, not a later one."""
    from motes.ecs import World
    from motes.systems.record.recorder import RerunRecorder

    world = World(gravity=(0.0, 0.0, 0.0))
    world.spawn_particles(np.zeros((50, 3)), np.zeros((50, 3)), np.ones(50))
    path = tmp_path / "overwritten.rrd"
    stream = rr.RecordingStream("motes-test")
    stream.save(path)
    recorder = RerunRecorder(stream, keyframe_every=1)
    recorder.begin(world.view, None, {})  # frame 0: zeros
    for frame in range(1, 30):
        world.frame = frame
        world.positions = frame  # the state logged at this frame...
        recorder.log_frame(world.view)
        world.positions = -1.0  # ...overwritten before the worker draws it
    recorder.close()
    stream.flush()
    stream.disconnect()
    recording = read_recording(path)
    expected = np.arange(30, dtype=np.float32)[:, None, None] * np.ones((30, 50, 3), np.float32)
    assert np.array_equal(recording.points, expected)
    assert np.array_equal(recording.position, expected.astype(np.float64))


def test_a_buffer_is_recycled_only_once_nothing_else_refers_to_it():
    from motes.systems.record.columns import Recycler

    pool = Recycler()
    held = pool.take(1000, np.float32)  # what Rerun's reference to a sent array amounts to
    again = pool.take(1000, np.float32)
    shared = np.shares_memory(again, held)  # (plain locals: pytest's asserts keep operands)
    assert not shared and len(pool.buffers) == 2  # still referred to: a new buffer
    addresses = {b.__array_interface__["data"][0] for b in pool.buffers}
    del held, again  # Rerun let go of both
    reused = pool.take(500, np.float32)
    assert reused.__array_interface__["data"][0] in addresses  # free again: taken, no new one
    assert len(pool.buffers) == 2


def test_overwriting_a_recycled_buffer_at_once_leaves_the_file_as_logged(tmp_path):
    """Rerun holds on to the arrays it is given until it writes them (overwriting one corrupts
    the frames already logged): every buffer a chunk is handed is written at once, with values
    the file must not show."""
    path = tmp_path / "chunks.rrd"
    stream = rr.RecordingStream("motes-test")
    stream.save(path)
    chunk = Chunk()
    for frame in range(60):
        views = chunk.row(layout.PARTICLES, frame, frame, {POSITIONS: (POINTS, 4, 12)})
        views[POSITIONS][:] = -1.0  # whatever a reused buffer is handed with...
        views[POSITIONS][:] = frame  # ...the frame's own values
        if frame % 3 == 2:
            chunk.send(stream)
            spare = chunk.row(layout.PARTICLES, 99, 99, {POSITIONS: (POINTS, 4, 12)})
            spare[POSITIONS][:] = -1.0  # the next buffer, written right after the send
            chunk.entities.clear()  # and dropped unsent
    stream.flush()
    stream.disconnect()
    read = [c for c in rrc.RrdReader(path).stream() if c.entity_path == layout.PARTICLES]
    table = pa.concat_tables([pa.Table.from_batches([c.to_record_batch()]) for c in read])
    frames = table.column("frame").to_numpy()
    flat = np.array(table.column("Points3D:positions").to_pylist(), dtype=np.float32)
    assert sorted(frames.tolist()) == list(range(60))
    assert np.array_equal(flat, np.repeat(frames.astype(np.float32), 12).reshape(60, 4, 3))


def test_sim_time_is_rounded_to_whole_nanoseconds():
    """As ``set_time(duration=t)`` rounds; a float cast would truncate 0.3 s to 299999999 ns."""
    assert nanoseconds(0.3) == 300_000_000
    assert nanoseconds(0.1 + 0.2) == 300_000_000
    assert nanoseconds(1 / 600 * 7) == 11_666_667


def test_a_trace_of_a_recording_holds_its_keyframes(golden_dir):
    for path in (golden_dir / "cloth.rrd", FORMAT1 / "bridge.rrd"):
        recording = read_recording(path)
        run = testing.trace_recording(recording)
        keyframes = recording.frames[recording.keyframes]
        assert np.array_equal(run.frames, keyframes)
        assert np.array_equal(run.positions, recording.position)
        assert np.all(np.isfinite(run.total))
