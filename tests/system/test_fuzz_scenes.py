"""A scene fuzzer: generated valid, mutated and type-confused scene files through ``motes run``,
``motes check`` and ``motes check --json`` in process, with every integrator over the examples.

Each example is a valid scene (a few particles with springs, anchors, buoys, drag and pairwise
gravity, or a thousand of them) with up to three mutations (none for about half of them): a field set to a hostile value
(huge integers, -0.0, 1e308, inf, nan, subnormals, empty and nested arrays, strings with
control characters and unicode, booleans, tables), a key deleted, an unknown key, a duplicate
name, a line of the text deleted or doubled. What must hold for every one:

- the exit status is one the README documents (run: 0, 2, 3; check: 0, 1, 2), and no exception
  leaves ``main`` (no traceback);
- a validation error is one line on stderr, ``error: ...``, and writes nothing;
- ``check --json`` prints one strict JSON object whose ``stable`` is the exit status's verdict;
- an existing output file is untouched after any failure; a blow-up's frames go to
  ``NAME.partial.rrd``, no hidden temporary file is left;
- no recording holds a non-finite value in any entity, static or not;
- no run takes more steps than its frame count;
- no numpy RuntimeWarning escapes.

Derandomised; ``MOTES_FUZZ_EXAMPLES`` sets the number of examples (default 200, a few seconds a
hundred), ``MOTES_FUZZ_ALL_INTEGRATORS=1`` runs each example with every integrator instead of one.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motes.cli.main import main
from motes.ecs.registry import integrators
from motes.ecs.world import World
from motes.replay.reader import read_recording

pytestmark = pytest.mark.slow  # seconds, not milliseconds: out of -m "not slow"

FUZZ = settings(settings.get_profile("motes-fuzz"))  # registered in tests/conftest.py
EXAMPLES = FUZZ.max_examples
ALL_INTEGRATORS = os.environ.get("MOTES_FUZZ_ALL_INTEGRATORS") == "1"
INTEGRATORS = sorted(integrators())
PREVIOUS = b"a recording from an earlier run"

# --- values ----------------------------------------------------------------------------------

HUGE_INTS = [10**400, -(10**400), 2**63, 2**64, -(2**63) - 1]
SPECIAL_FLOATS = [-0.0, 0.0, 5e-324, 2.2e-308, 1e-300, 1e308, -1e308, 3.4e38, 3.5e38]
NON_FINITE = [math.inf, -math.inf, math.nan]
names = st.text(st.characters(exclude_categories=["Cs"]), min_size=0, max_size=12)
hostile_scalars = st.one_of(
    st.sampled_from(HUGE_INTS + SPECIAL_FLOATS + NON_FINITE + [True, False, -1, 0, 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    names,
)
hostile_values = st.recursive(
    hostile_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(names, inner, max_size=3)),
    max_leaves=8,
) | st.sampled_from([[], [[[[[]]]]], [1.0, 2.0], [0.0, 0.0, 0.0, 0.0], {}])
vectors = st.tuples(*[st.floats(-50.0, 50.0, allow_nan=False)] * 3).map(list)


# --- TOML ------------------------------------------------------------------------------------


def toml_value(value: Any) -> str:
    """``value`` as TOML (arrays and inline tables nest; floats keep inf and nan)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return (
            "{ " + ", ".join(f"{toml_string(k)} = {toml_value(v)}" for k, v in value.items()) + " }"
        )
    raise TypeError(value)


def toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped, the rest raw
    (JSON would write characters beyond the BMP as surrogate pairs, which TOML refuses)."""
    escaped = []
    for c in text:
        if c in ('"', "\\"):
            escaped.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            escaped.append(f"\\u{ord(c):04x}")
        else:
            escaped.append(c)
    return '"' + "".join(escaped) + '"'


def toml_text(scene: dict[str, Any]) -> str:
    """A scene dict as a TOML file: [world], [pairwise_gravity], [[particles]], [[springs]]."""
    lines = []
    for table in ("world", "pairwise_gravity"):
        if table in scene:
            value = scene[table]
            if not isinstance(value, dict):
                lines.append(f"{table} = {toml_value(value)}")
                continue
            lines.append(f"[{table}]")
            lines += [f"{toml_string(k)} = {toml_value(v)}" for k, v in value.items()]
    for array in ("particles", "springs"):
        for entry in scene.get(array, []):
            if not isinstance(entry, dict):
                lines.append(f"# not a table: {array}")
                continue
            lines.append(f"[[{array}]]")
            lines += [f"{toml_string(k)} = {toml_value(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


# --- scenes ----------------------------------------------------------------------------------


@st.composite
def valid_scenes(draw) -> dict[str, Any]:
    """A valid scene of 1-6 particles (or 1000 in a chain), short enough to run in milliseconds."""
    big = draw(st.integers(0, 30)) == 0
    count = 1000 if big else draw(st.integers(1, 6))
    world = {
        "dt": draw(st.sampled_from([0.001, 0.01, 0.05, 0.3, 2.0, 30.0])),  # the last blow up
        "frames": draw(st.integers(0, 3 if big else 30)),
        "integrator": draw(st.sampled_from(INTEGRATORS)),
        "gravity": draw(st.sampled_from([[0.0, 0.0, -9.807], [0.0, 0.0, 0.0]])),
        "record_every": draw(st.integers(1, 5)),
    }
    particles = []
    for i in range(count):
        particle: dict[str, Any] = {
            "name": f"p{i}",
            "position": [float(i), 0.0, 0.0] if big else draw(vectors),
            "mass": draw(st.sampled_from([1.0, 0.1, 50.0, math.inf])) if not big else 1.0,
        }
        if not big:
            if draw(st.booleans()):
                particle["velocity"] = draw(vectors)
            if draw(st.integers(0, 3)) == 0:
                particle["anchor"] = {"point": draw(vectors), "stiffness": 20.0, "rest_length": 0.5}
            if draw(st.integers(0, 4)) == 0:
                particle["buoyancy"] = {"volume": 0.01, "max_depth": 0.1}
            if draw(st.integers(0, 4)) == 0:
                particle["drag"] = {"k1": draw(st.sampled_from([0.1, 50.0])), "k2": 0.05}
            if particle["mass"] != math.inf and draw(st.integers(0, 4)) == 0:
                particle["gravitating"] = True
        particles.append(particle)
    springs = [
        {"a": f"p{i}", "b": f"p{i + 1}", "stiffness": 100.0, "rest_length": 1.0}
        for i in range(count - 1)
        if big or draw(st.booleans())
    ]
    scene: dict[str, Any] = {"world": world, "particles": particles, "springs": springs}
    if any(p.get("gravitating") for p in particles):
        scene["pairwise_gravity"] = {"G": 1.0, "softening": draw(st.sampled_from([0.0, 0.1]))}
    return scene


def mutate(draw, scene: dict[str, Any]) -> None:
    """One hostile edit of ``scene`` in place."""
    entries = [scene["world"], *scene["particles"], *scene["springs"]]
    if "pairwise_gravity" in scene:
        entries.append(scene["pairwise_gravity"])
    for particle in scene["particles"]:
        entries += [particle[k] for k in ("anchor", "buoyancy", "drag") if k in particle]
    entry = draw(st.sampled_from([e for e in entries if isinstance(e, dict)]))  # not mutated away
    action = draw(st.sampled_from(["set", "set", "set", "delete", "unknown", "duplicate"]))
    keys = sorted(entry)
    if action == "set" and keys:
        key = draw(st.sampled_from(keys))
        entry[key] = draw(frame_values if key in ("frames", "record_every") else hostile_values)
    elif action == "delete" and keys:
        del entry[draw(st.sampled_from(keys))]
    elif action == "unknown":
        entry[draw(names)] = draw(hostile_values)
    elif action == "duplicate" and len(scene["particles"]) > 1:
        scene["particles"][-1]["name"] = scene["particles"][0].get("name", "p0")


# frames and record_every: invalid or small, never a valid huge count that would run for hours
frame_values = st.one_of(
    st.sampled_from([*HUGE_INTS, -1, 0, 1.5, "10", True, [], 2**63 - 1]), st.integers(0, 40)
)


@st.composite
def fuzzed_scenes(draw) -> str:
    """The TOML text of a valid scene with 0-3 mutations, and maybe a text-level edit."""
    scene = draw(valid_scenes())
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 1, 2, 3]))):  # about half stay valid
        mutate(draw, scene)
    text = toml_text(scene)
    edit = draw(st.sampled_from(["none"] * 8 + ["drop-line", "double-line"]))
    lines = text.splitlines(keepends=True)
    if edit != "none" and lines:
        i = draw(st.integers(0, len(lines) - 1))
        lines[i : i + 1] = [] if edit == "drop-line" else [lines[i], lines[i]]
    return "".join(lines)


# --- the properties --------------------------------------------------------------------------


def motes(args: list[str]) -> tuple[int, list[str], list[str]]:
    """``motes ARGS`` in process: status, stdout and stderr lines; RuntimeWarnings fail it."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(args)
    runtime = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not runtime, runtime
    return status, out.getvalue().splitlines(), err.getvalue().splitlines()


def strict_json(text: str) -> dict[str, Any]:
    def refuse(constant: str) -> None:
        raise ValueError(f"not strict JSON: {constant}")

    document = json.loads(text, parse_constant=refuse)
    assert isinstance(document, dict)
    return document


def check_run(scene: Path, integrator: str, scan, tally) -> None:
    """``motes run`` onto an existing file: the rule for failures, finite recordings, steps."""
    directory = scene.parent
    out = directory / "out.rrd"
    out.write_bytes(PREVIOUS)
    steps = [0]
    original_step = World.step

    def step(self, dt):
        steps[0] += 1
        original_step(self, dt)

    World.step = step  # type: ignore[method-assign]
    try:
        # dopri5 is stable at any dt by taking up to 10,000 substeps a step: on a stiff scene
        # that is minutes a run, so its runs take one fixed step a frame (tolerance inf)
        short = ["--tolerance", "inf"] if integrators()[integrator].adaptive else []
        args = ["run", str(scene), "--out", str(out), "--integrator", integrator, *short]
        status, _, err = motes(args)
    finally:
        World.step = original_step  # type: ignore[method-assign]
    tally["runs"] += 1
    tally[f"run exit {status}"] = tally.get(f"run exit {status}", 0) + 1
    assert status in (0, 2, 3), (status, err)
    assert not [p for p in directory.iterdir() if p.name.startswith(".")], "temporary file left"
    partial = directory / "out.partial.rrd"
    if status == 2:
        assert len(err) == 1 and err[0].startswith("error: "), err
        assert out.read_bytes() == PREVIOUS and not partial.exists()
        return
    if status == 3:
        assert len(err) <= 2 and "blew up at frame" in err[-1], err
        assert out.read_bytes() == PREVIOUS
        recording = partial
    else:
        assert len(err) <= 1 and all(line.startswith("warning: ") for line in err), err
        recording = out
    tally["recordings"] += 1
    read = read_recording(recording)
    settings_ = read.settings
    assert steps[0] <= settings_["frames"], (steps[0], settings_["frames"])
    if status == 0:
        every = settings_["record_every"]
        assert read.frames.tolist() == list(range(0, settings_["frames"] + 1, every))
    values, non_finite = scan(recording)
    assert values > 0 and non_finite == [], non_finite
    partial.unlink(missing_ok=True)


def check_check(scene: Path, integrator: str, tally) -> None:
    """``motes check`` and ``--json``: documented statuses, one verdict, strict JSON."""
    status, out, err = motes(["check", str(scene), "--integrator", integrator])
    json_status, json_out, json_err = motes(
        ["check", str(scene), "--integrator", integrator, "--json"]
    )
    tally["checks"] += 2
    tally[f"check exit {status}"] = tally.get(f"check exit {status}", 0) + 1
    assert status == json_status and status in (0, 1, 2), (status, json_status, err)
    if status == 2:
        assert len(err) == 1 and err[0].startswith("error: ") and err == json_err, (err, json_err)
        assert out == [] and json_out == []
        return
    assert err == [] and json_err == [] and len(json_out) == 1
    assert strict_json(json_out[0])["stable"] == (status == 0)
    assert ("UNSTABLE" in out[0]) == (status == 1)


@pytest.fixture(scope="module")
def tally(fuzz_tally):
    counts = fuzz_tally.setdefault("scenes", {"scenes": 0, "runs": 0, "checks": 0, "recordings": 0})
    return counts


@FUZZ
@given(text=fuzzed_scenes(), integrator=st.sampled_from(INTEGRATORS))
def test_fuzzed_scenes_keep_every_promise(text, integrator, tally, recorded_values):
    tally["scenes"] += 1
    with tempfile.TemporaryDirectory() as directory:
        scene = Path(directory) / "fuzzed.toml"
        scene.write_text(text, encoding="utf-8")
        for each in INTEGRATORS if ALL_INTEGRATORS else [integrator]:
            check_check(scene, each, tally)
            check_run(scene, each, recorded_values, tally)


def test_the_scene_fuzzer_reaches_every_outcome(tally):
    """The examples are not all rejected at validation: runs complete, blow up and fail, and
    checks say stable and unstable (counts of the test above; skipped for a handful of
    examples from the environment)."""
    if EXAMPLES < 100:
        pytest.skip("too few examples to expect every outcome")
    for outcome in ("run exit 0", "run exit 2", "run exit 3", "check exit 0", "check exit 1"):
        assert tally.get(outcome, 0) > 0, tally
