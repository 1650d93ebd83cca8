"""Shared fixtures: a clean esper for every test, strict Rerun, and the builders tests share.

esper keeps worlds in module globals, so every test starts from a clean slate. Builders that
several test files need are fixtures here (test files never import each other); the builders
that users and the study need too live in the library (``motes.scene.cloth``,
``motes.study.problems``).
"""

from __future__ import annotations

import contextlib
import io
import math
import os

# As motes' command line does before Rerun loads (motes.cli.main.quiet_native_logs): the
# in-process tests then see what a user of the command would, without Rerun's native log lines.
os.environ.setdefault("RUST_LOG", "off")
from collections.abc import Callable
from pathlib import Path
from typing import Any

import esper
import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from motes.ecs import World
from motes.scene.cloth import Cloth
from motes.study.problems import oscillator as oscillator_world

settings.register_profile(
    "motes-fuzz",
    max_examples=int(os.environ.get("MOTES_FUZZ_EXAMPLES", "200")),
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,  # the fuzzers' fixtures are pure functions
    ],
)
"""The fuzzers' settings (``settings.get_profile("motes-fuzz")``; not loaded for other tests):
derandomised, ``MOTES_FUZZ_EXAMPLES`` examples (default 200)."""

STIFF_SCENE = """\
[world]
dt = 0.05
frames = 500
gravity = [0.0, 0.0, 0.0]

[[particles]]
name = "wall"
position = [0.0, 0.0, 0.0]
mass = inf

[[particles]]
name = "bead"
position = [1.2, 0.0, 0.0]
mass = 1.0

[[springs]]
a = "wall"
b = "bead"
stiffness = 10000.0
rest_length = 1.0
"""

REPOSITORY = Path(__file__).resolve().parent.parent
GOLDEN_DIR = REPOSITORY / "replays" / "golden"


@pytest.fixture(autouse=True)
def fresh_esper():
    """Reset esper's global state before and after each test."""
    _reset()
    yield
    _reset()


def _reset() -> None:
    esper.switch_world("default")
    esper.clear_database()
    for name in esper.list_worlds():
        if name != "default":
            esper.delete_world(name)


@pytest.fixture(autouse=True, scope="session")
def rerun_strict_mode():
    """Bad data given to Rerun raises in tests instead of only warning."""
    import rerun as rr

    rr.set_strict_mode(True)
    yield


@pytest.fixture(scope="session")
def quick_study_run(tmp_path_factory) -> tuple[Path, str]:
    """``motes study --quick --workers 1 --out DIR``, run once for the session (the study's own
    tests and the comparison with a run on Dask share it): (DIR, what it printed)."""
    from motes.cli.main import main

    out = tmp_path_factory.mktemp("quick-study")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["study", "--quick", "--out", str(out), "--workers", "1"]) == 0
    return out, printed.getvalue()


@pytest.fixture
def repository() -> Path:
    """The root of this repository (scene files, README, replays/golden)."""
    return REPOSITORY


@pytest.fixture
def golden_dir() -> Path:
    """``replays/golden`` of this repository."""
    return GOLDEN_DIR


@pytest.fixture
def oscillator() -> Callable[..., World]:
    """``oscillator(integrator, stiffness=1, mass=1, x0=1)``: an anchored zero-rest-length spring
    along x without gravity, x'' = -(k/m) x (see ``motes.study.problems.oscillator``)."""
    return oscillator_world


@pytest.fixture
def oscillator_energy() -> Callable[[World], float]:
    """Kinetic plus potential energy of a world, J."""
    return lambda world: world.view.kinetic_energy() + world.view.potential_energy()


@pytest.fixture
def run_for() -> Callable[[World, float, float], None]:
    """``run_for(world, seconds, dt)``: step exactly round(seconds / dt) times."""
    return lambda world, seconds, dt: world.run(round(seconds / dt), dt)


@pytest.fixture
def exact_oscillator_x() -> Callable[..., float]:
    """x(t) = x0 cos(omega t) + (v0 / omega) sin(omega t), m."""

    def x(t: float, omega: float, x0: float = 1.0, v0: float = 0.0) -> float:
        return x0 * math.cos(omega * t) + (v0 / omega) * math.sin(omega * t)

    return x


@pytest.fixture
def observed_order() -> Callable[..., np.ndarray]:
    """log_ratio(e_i / e_{i+1}) for errors at steps divided by ``ratio`` each time."""

    def order(errors: list[float], ratio: float = 2.0) -> np.ndarray:
        e = np.asarray(errors)
        return np.log(e[:-1] / e[1:]) / np.log(ratio)

    return order


@pytest.fixture
def big_cloth() -> Callable[..., World]:
    """``big_cloth(grid=70, integrator=...)``: a hanging cloth held by its whole top row, with
    2 G (G - 1) = 9,660 springs at G = 70: enough for the two-halves parallel spring sum."""

    def build(grid: int = 70, integrator: str = "semi-implicit-euler") -> World:
        return Cloth(grid, pins="top").world(integrator)

    return build


@pytest.fixture
def recorded_values() -> Callable[[Path], tuple[int, list[str]]]:
    """``recorded_values(path)``: how many floating-point values the recording at ``path``
    holds in all its entities (static ones too), and ``entity column`` for each column with a
    non-finite one."""
    import pyarrow as pa
    import rerun.chunk as rrc

    def scan(path: Path) -> tuple[int, list[str]]:
        count, bad = 0, []
        for chunk in rrc.RrdReader(path).stream():
            batch = chunk.to_record_batch()
            for name, column in zip(batch.schema.names, batch.columns, strict=True):
                array = column
                while pa.types.is_list(array.type) or pa.types.is_fixed_size_list(array.type):
                    array = array.flatten()
                if pa.types.is_floating(array.type):
                    values = array.to_numpy(zero_copy_only=False)
                    count += values.size
                    if not np.all(np.isfinite(values)):
                        bad.append(f"{chunk.entity_path} {name}")
        return count, bad

    return scan


@pytest.fixture
def stiff_scene() -> str:
    """A scene that blows up within a few frames (k = 10,000 N/m on 1 kg at dt = 0.05 s, far
    above its stable dt of 0.02 s), with a warning first."""
    return STIFF_SCENE


@pytest.fixture
def rewrite_recording() -> Callable[..., Path]:
    """``rewrite_recording(recording, path, **edits)``: write ``path``, a copy of a read
    :class:`~motes.replay.reader.Recording` laid out as motes records, with edits: ``scene``
    (text), ``settings`` (a dict, or text written as it is), ``frames`` (a list of indices into
    the recording's frames, in the order and numbering given by ``numbers``), ``state_field``,
    ``state_extra`` (values appended to each packed state), ``nudge`` (index, row, axis, metres
    added to that recorded position: its float32 point, and its exact state on a keyframe). The
    exact state goes on the recording's keyframes only, as format 2 has it. For
    crafted-recording tests."""
    import json as json_module

    import rerun as rr

    from motes.systems.record import layout

    def rewrite(recording, path: Path, **edits) -> Path:
        stream = rr.RecordingStream("motes", recording_id="crafted", send_properties=False)
        stream.set_log_time_enabled(False)
        stream.save(path)
        scene = edits.get("scene", recording.scene_text)
        settings = edits.get("settings", recording.settings)
        if not isinstance(settings, str):
            settings = json_module.dumps(settings)
        stream.log(layout.SCENE, rr.TextDocument(scene), static=True)
        stream.log(layout.SETTINGS, rr.TextDocument(settings), static=True)
        indices = edits.get("frames", list(range(len(recording.frames))))
        numbers = edits.get("numbers", [int(recording.frames[i]) for i in indices])
        field = edits.get("state_field", layout.STATE_FIELD)
        extra = np.asarray(edits.get("state_extra", []), dtype=np.float64)
        springs = spring_count(Path(recording.path))
        for index, number in zip(indices, numbers, strict=True):
            points = np.array(recording.points[index], dtype=np.float32)
            nudge = edits.get("nudge")
            nudged = nudge is not None and nudge[0] == index
            if nudged:
                points[nudge[1], nudge[2]] += np.float32(nudge[3])
            stream.set_time(layout.FRAME, sequence=number)
            stream.set_time(layout.SIM_TIME, duration=float(recording.sim_time[index]))
            stream.log(layout.PARTICLES, rr.Points3D(points))
            if springs:
                ends = np.zeros((springs, 2, 3))
                stream.log(layout.SPRINGS, rr.LineStrips3D(ends))
            if not recording.is_keyframe(index):  # format 2: the exact state on keyframes only
                continue
            position, velocity = recording.exact_state(index)
            position = position.copy()
            if nudged:
                position[nudge[1], nudge[2]] += nudge[3]
            time = float(recording.state_time[recording.keyframe(index)])
            packed = np.concatenate([layout.pack_state(position, velocity, time), extra])
            stream.log(layout.STATE, rr.AnyValues(**{field: packed}))
        stream.flush()
        stream.disconnect()
        return path

    return rewrite


def spring_count(path: Path) -> int:
    """Segments in the first ``/world/springs`` row of the recording at ``path`` (0: none)."""
    import rerun.chunk as rrc

    for chunk in rrc.RrdReader(path).stream():
        if chunk.entity_path == "/world/springs" and not chunk.is_static:
            return len(chunk.to_record_batch().column("LineStrips3D:strips")[0].as_py())
    return 0


_FUZZ_TALLY: dict[str, dict[str, int]] = {}


@pytest.fixture(scope="session")
def fuzz_tally() -> dict[str, dict[str, int]]:
    """What the fuzzers generated and ran, by fuzzer: printed at the end of the session."""
    return _FUZZ_TALLY


def pytest_terminal_summary(terminalreporter) -> None:
    for fuzzer, counts in sorted(_FUZZ_TALLY.items()):
        shown = ", ".join(f"{key} {value}" for key, value in sorted(counts.items()))
        terminalreporter.write_line(f"fuzz {fuzzer}: {shown}")


@pytest.fixture
def native_stderr() -> Callable[[], Any]:
    """``with native_stderr() as read: ...; read()``: capture file descriptor 2 itself, so that
    what Rerun's native code logs (it writes there, past sys.stderr) is seen as a user would."""
    import contextlib
    import os
    import sys
    import tempfile

    @contextlib.contextmanager
    def capture():
        text: list[str] = []
        with tempfile.TemporaryFile() as sink:
            sys.stderr.flush()
            saved = os.dup(2)
            os.dup2(sink.fileno(), 2)
            try:
                yield lambda: "".join(text)
            finally:
                sys.stderr.flush()
                os.dup2(saved, 2)
                os.close(saved)
                sink.seek(0)
                text.append(sink.read().decode("utf-8", errors="replace"))

    return capture
