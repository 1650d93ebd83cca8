"""A recording fuzzer for ``motes replay``: damaged, concatenated and edited recordings.

From two genuine recordings (a bridge with springs, a projectile with drag) each example makes
one file: truncated at any byte, with bits flipped, concatenated with a recording, or rewritten
with edits (frames dropped, doubled, renumbered, scene text and settings edited, the state
lengthened, renamed or a recorded position nudged). What must hold for every one, replayed from frame 0 or from a frame:

- exit 0 (identical), 1 (different) or 2 (unreadable), and no exception leaves ``main``;
- 2 is one ``error:`` line on stderr; 0 and 1 print one line on stdout and nothing on stderr
  (no Rerun warning either);
- no replay takes more steps than its recorded scene's frame count.

Derandomised; ``MOTES_FUZZ_EXAMPLES`` sets the number of examples (default 200).
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import warnings
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motes.cli.main import main
from motes.ecs.errors import MotesError
from motes.ecs.world import World
from motes.replay.reader import read_recording
from motes.replay.replay import recorded_scene

pytestmark = pytest.mark.slow  # seconds, not milliseconds: out of -m "not slow"

FUZZ = settings(settings.get_profile("motes-fuzz"))  # registered in tests/conftest.py
EXAMPLES = FUZZ.max_examples
MAX_STEPS = 10_000
"""More steps than any scene here asks for (the settings strategies keep frames <= 400)."""

settings_values = st.one_of(
    st.integers(-5, 400),
    st.sampled_from([10**400, 2**63, -(2**63), 0.5, -0.01, 1e308, "rk4", "leapfrog", None, []]),
    st.floats(allow_nan=True),
    st.text(max_size=8),
)


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> list[Path]:
    directory = tmp_path_factory.mktemp("bases")
    made = []
    for scene, frames, every in (("bridge", 60, 10), ("projectile", 40, 4)):
        out = directory / f"{scene}.rrd"
        args = ["run", scene, "--out", str(out), "--frames", str(frames)]
        assert main([*args, "--record-every", str(every)]) == 0
        made.append(out)
    return made


@st.composite
def edits(draw, frame_count: int) -> dict:
    """Edits for ``rewrite_recording`` of a recording of ``frame_count`` frames."""
    edit: dict = {}
    if draw(st.booleans()):
        indices = draw(st.lists(st.integers(0, frame_count - 1), min_size=1, max_size=8))
        edit["frames"] = indices
        if draw(st.booleans()):
            numbers = st.one_of(st.integers(-3, 500), st.sampled_from([10**12, 2**62]))
            edit["numbers"] = draw(st.lists(numbers, min_size=len(indices), max_size=len(indices)))
            edit["numbers"] = sorted(edit["numbers"])  # Rerun's timeline needs no order
    choice = draw(st.sampled_from(["scene", "settings", "state", "nudge", "none"]))
    if choice == "scene":
        edit["scene"] = draw(
            st.sampled_from(
                [
                    "",
                    "not = = toml",
                    "[world]\nframes = 1" + "0" * 400,
                    '[[particles]]\nname = "only"\nposition = [0.0, 0.0, 0.0]\nmass = 1.0\n',
                    "[" * 600,
                ]
            )
        )
    elif choice == "settings":
        if draw(st.booleans()):
            keys = st.sampled_from(["dt", "frames", "integrator", "record_every", "scene"])
            edit["settings_patch"] = draw(st.dictionaries(keys, settings_values, max_size=3))
        else:
            edit["settings"] = draw(st.sampled_from(["", "{", "[]", "3", "null", '{"dt": [}']))
    elif choice == "nudge":  # a recorded position that the engine no longer produces
        index = draw(st.integers(0, frame_count - 1))
        delta = draw(st.sampled_from([1e-12, 1e-6, 1.0, 1e30]))
        edit["nudge"] = (index, draw(st.integers(0, 3)), draw(st.integers(0, 2)), delta)
    elif choice == "state":
        if draw(st.booleans()):
            edit["state_extra"] = [0.0] * draw(st.integers(1, 7))
        else:
            edit["state_field"] = draw(st.sampled_from(["stat", "position", "State"]))
    return edit


@st.composite
def damaged(draw, base: bytes, other: bytes) -> bytes:
    """Bytes of a recording truncated, bit-flipped or concatenated."""
    kind = draw(st.sampled_from(["truncate", "flip", "concatenate"]))
    if kind == "truncate":
        return base[: draw(st.integers(0, len(base) - 1))]
    if kind == "flip":
        data = bytearray(base)
        for _ in range(draw(st.integers(1, 8))):
            bit = draw(st.integers(0, 8 * len(data) - 1))
            data[bit // 8] ^= 1 << (bit % 8)
        return bytes(data)
    return base + draw(st.sampled_from([base, other, other[: len(other) // 2]]))


def replay(args: list[str], native_stderr) -> tuple[int, list[str], list[str], int]:
    """``motes replay ARGS`` in process: status, stdout and stderr lines (warnings and what
    Rerun's native code writes to the file descriptor counted as stderr lines, as a terminal
    would show them), steps taken."""
    out, err = io.StringIO(), io.StringIO()
    steps = [0]
    original_step = World.step

    def step(self, dt):
        steps[0] += 1
        assert steps[0] <= MAX_STEPS, "the replay runs on past any scene's frames"
        original_step(self, dt)

    World.step = step  # type: ignore[method-assign]
    try:
        with warnings.catch_warnings(record=True) as caught, native_stderr() as native:
            warnings.simplefilter("always")
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                status = main(["replay", *args])
    finally:
        World.step = original_step  # type: ignore[method-assign]
    lines = err.getvalue().splitlines() + [str(w.message) for w in caught]
    lines += native().splitlines()
    return status, out.getvalue().splitlines(), lines, steps[0]


def scene_frames(path: Path) -> int:
    """The frame count of the recording's own scene (with its settings), 0 if it has none a
    replay could use: then the replay may take no step at all."""
    try:
        return recorded_scene(read_recording(path, verify=True)).settings.frames
    except MotesError:
        return 0


@pytest.fixture(scope="module")
def tally(fuzz_tally):
    return fuzz_tally.setdefault("recordings", {"recordings": 0, "replays": 0})


@FUZZ
@given(data=st.data())
def test_fuzzed_recordings_replay_with_a_documented_status(
    data, bases, rewrite_recording, native_stderr, tally
):
    base = data.draw(st.sampled_from(bases))
    other = bases[1 - bases.index(base)]
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "fuzzed.rrd"
        if data.draw(st.booleans()):
            path.write_bytes(data.draw(damaged(base.read_bytes(), other.read_bytes())))
        else:
            recording = read_recording(base)
            edit = data.draw(edits(len(recording.frames)))
            if "settings_patch" in edit:
                edit["settings"] = json.dumps({**recording.settings, **edit.pop("settings_patch")})
            rewrite_recording(recording, path, **edit)
        tally["recordings"] += 1
        frames = scene_frames(path)
        start = data.draw(st.one_of(st.none(), st.sampled_from(["0", "20", "40", "-1", "7"])))
        args = [str(path)] + (["--from", start] if start else [])
        status, out, err, steps = replay(args, native_stderr)
        tally["replays"] += 1
        tally[f"exit {status}"] = tally.get(f"exit {status}", 0) + 1
    assert status in (0, 1, 2), (status, out, err)
    if status == 2:
        assert out == [] and len(err) == 1 and err[0].startswith("error: "), err
    else:
        assert err == [] and len(out) == 1, (out, err)
    assert steps <= frames, (steps, frames)


def test_the_recording_fuzzer_reaches_every_outcome(tally):
    if EXAMPLES < 100:
        pytest.skip("too few examples to expect every outcome")
    for outcome in ("exit 0", "exit 1", "exit 2"):
        assert tally.get(outcome, 0) > 0, tally
