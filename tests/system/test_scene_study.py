"""``motes study SCENE``: every integrator on a user's scene, its files, its reference check.

The scene here has every force model and damping at once, and a dt at which the explicit
methods blow up: the study must report that, not stop.
"""

from __future__ import annotations

import csv
import math
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from motes.cli.main import main
from motes.ecs.errors import MotesError
from motes.ecs.registry import integrators
from motes.scene.build import build_world
from motes.scene.schema import parse_scene
from motes.study.pool import InProcess
from motes.study.rows import read_csv
from motes.study.scene_runs import refuse_emitters
from motes.study.scene_study import ReferenceCheck, common_spacing, plan_sweep, study_scene

SCENE = textwrap.dedent(
    """\
    # every force model at once: springs, an anchor, buoyancy, softened gravity, drag, damping
    [world]
    dt = 0.01
    frames = 400
    gravity = [0.0, 0.0, -9.807]
    record_every = 1

    [pairwise_gravity]
    G = 1.0
    softening = 0.2

    [[particles]]
    name = "post"
    position = [0.0, 0.0, 0.0]
    mass = inf

    [[particles]]
    name = "bob"
    position = [0.5, 0.0, -0.5]
    mass = 0.5
    damping = 0.5
    anchor = { point = [0.0, 0.0, 0.5], stiffness = 8000.0, rest_length = 0.8 }

    [[particles]]
    name = "float"
    position = [1.0, 0.0, 0.05]
    velocity = [0.0, 1.0, 0.0]
    mass = 0.5
    gravitating = true
    drag = { k1 = 0.1, k2 = 0.05 }
    buoyancy = { volume = 0.001, max_depth = 0.1, liquid_height = 0.0, liquid_density = 1000.0 }

    [[particles]]
    name = "moon"
    position = [1.5, 0.0, 0.05]
    mass = 0.2
    gravitating = true

    [[springs]]
    a = "post"
    b = "bob"
    stiffness = 200.0
    rest_length = 0.7
    """
)
# bob: omega^2 <= (8000 + 200) / 0.5, so omega_max ~ 128 rad/s: omega dt ~ 10 at dt = 0.08 s,
# far beyond every explicit method's limit (their runs grow ~100-fold a step and blow up), and
# 0.32 at 0.0025 s, within all of them but explicit Euler's.
DTS = ["0.08", "0.005", "0.0025"]
HORIZON = "2.0"


def write(tmp_path: Path, text: str = SCENE) -> Path:
    path = tmp_path / "level.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory) -> Path:
    """``motes study level.toml --dts ... --horizon 0.4 --workers 1 --out DIR`` once."""
    folder = tmp_path_factory.mktemp("scene-study")
    scene = write(folder)
    args = ["study", str(scene), "--dts", *DTS, "--horizon", HORIZON, "--workers", "1"]
    assert main([*args, "--out", str(folder / "out")]) == 0
    return folder


pytestmark = pytest.mark.slow  # the module's study takes some seconds; most tests here share it


def test_csv_has_the_pinned_columns_and_a_row_per_integrator_and_dt(study_dir):
    with (study_dir / "out" / "study.csv").open(newline="") as stream:
        header = next(csv.reader(stream))
    assert header == [
        "scene", "problem", "integrator", "dt", "error", "seconds", "force_evaluations",
        "energy_drift", "blew_up", "substeps",
    ]  # fmt: skip
    rows = read_csv(study_dir / "out" / "study.csv")
    assert {(r.integrator, r.dt) for r in rows} == {
        (name, float(dt)) for name in integrators() for dt in DTS
    }
    assert {r.problem for r in rows} == {"level"}
    assert {r.scene for r in rows} == {str(study_dir / "level.toml")}


def test_blow_ups_are_rows_not_failures(study_dir):
    rows = read_csv(study_dir / "out" / "study.csv")
    blown = [r for r in rows if r.blew_up]
    assert blown, "dt = 0.08 s is far beyond the explicit methods' limits"
    assert all(math.isinf(r.error) for r in blown)
    assert all(math.isfinite(r.error) for r in rows if not r.blew_up)
    # The implicit and adaptive methods survive the coarse dt.
    survivors = {r.integrator for r in rows if r.dt == 0.08 and not r.blew_up}
    assert {"implicit-euler", "dopri5"} <= survivors


def test_substeps_are_one_except_dopri5s_mean(study_dir):
    rows = read_csv(study_dir / "out" / "study.csv")
    for r in rows:
        if r.integrator == "dopri5":
            assert r.substeps >= 1.0
            # 6 evaluations a substep (rejected ones cost 6 more, and each step's start one)
            steps = round(float(HORIZON) / r.dt)
            assert r.force_evaluations >= round(6 * r.substeps * steps)
        else:
            assert r.substeps == 1.0
    coarse = next(r for r in rows if r.integrator == "dopri5" and r.dt == 0.08)
    assert coarse.substeps > 10.0  # omega dt ~ 10 asks for more than 10 substeps a step


def test_error_is_the_largest_distance_from_a_finer_reference(study_dir):
    # Recompute one row with this file's own loop: the same runs, so the same bits, against an
    # RK4 reference at 1/16 of the finest swept dt (0.0025 / 16), compared every 1/60 s or
    # every frame of the coarsest dt when coarser: here every 0.08 s.
    rows = read_csv(study_dir / "out" / "study.csv")
    row = next(r for r in rows if r.integrator == "velocity-verlet" and r.dt == 0.005)
    scene = parse_scene(SCENE)

    def positions(integrator: str, dt: float) -> np.ndarray:
        world, _ = build_world(scene.with_settings(integrator=integrator, dt=dt))
        frames = []
        for _ in range(25):  # 2 s in frames of 0.08 s
            world.run(round(0.08 / dt), dt)
            frames.append(world.positions.copy())
        return np.array(frames)

    reference = positions("rk4", 0.0025 / 16)
    error = np.max(np.linalg.norm(positions("velocity-verlet", 0.005) - reference, axis=2))
    assert row.error == float(f"{error:.6e}")


def test_markdown_reports_the_reference_check_and_the_figure_is_written(study_dir):
    text = (study_dir / "out" / "study.md").read_text()
    assert f"Reference: RK4 at dt = {0.0025 / 16:.4g} s; halving its dt moves it by" in text
    assert "## Cheapest run per target error" in text and "## Every run" in text
    png = (study_dir / "out" / "study.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_the_reference_check_judges_against_the_smallest_error():
    assert ReferenceCheck(1e-4, change=1e-9, smallest_error=2e-7).converged
    not_yet = ReferenceCheck(1e-4, change=1e-8, smallest_error=2e-7)
    assert not not_yet.converged
    assert "0.05 of the smallest error" in not_yet.sentence() and "NOT" in not_yet.sentence()


def test_compared_frames_are_common_to_every_dt_about_every_sixtieth_of_a_second():
    assert common_spacing((0.02, 0.01, 0.005)) == pytest.approx(0.02)  # coarser than 1/60
    assert common_spacing((0.002, 0.001)) == pytest.approx(0.016)  # 8 frames: under 1/60
    assert common_spacing((0.01, 0.003)) == pytest.approx(0.03)  # the first common frame
    with pytest.raises(MotesError, match="share no frame time"):
        common_spacing((0.01, 0.001 * math.sqrt(2)))


def test_default_sweep_is_the_scenes_dt_times_powers_of_two_capped_at_two_seconds():
    scene = parse_scene(SCENE.replace("frames = 50", "frames = 1000"))
    sweep = plan_sweep(scene, "level")
    assert sweep.dts == tuple(0.01 * 2.0**k for k in range(2, -7, -1))
    assert sweep.horizon == pytest.approx(2.0)
    assert sweep.reference.dt == pytest.approx(0.01 / 64 / 16)


def test_the_study_runs_on_the_pool_it_is_given():
    sweep = plan_sweep(parse_scene(SCENE), "level", ["semi-implicit-euler"], [0.01], 0.1)
    seen = []
    result = study_scene(sweep, InProcess(), lambda done, total: seen.append((done, total)))
    assert len(result.rows) == 1
    assert seen[-1] == (4, 4)  # the reference, its check, the run and the check's comparison


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--quick"], "--quick: only for the five problems"),
        (["--horizon", "5"], "--horizon: 5 s is beyond the scene's run (4 s)"),
        (["--horizon", "-1"], "--horizon: must be > 0 s"),
        (["--dts", "0.01,-0.1"], "--dts: every dt must be > 0 s"),
        (["--dts", "fast"], "--dts: not a list of numbers"),
        (["--integrators", "leapfrog"], "--integrators: unknown integrator 'leapfrog'"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "give one or the other"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    status = main(["study", str(write(tmp_path)), "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert status == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_scene_options_without_a_scene_are_refused(capsys):
    assert main(["study", "--dts", "0.01"]) == 2
    assert "--dts: needs a SCENE" in capsys.readouterr().err


def test_scenes_with_emitters_are_refused_with_one_line():
    # No scene can have [[emitters]] yet: the hook refuses any scene that carries some.
    refuse_emitters(parse_scene(SCENE))  # none: accepted
    with pytest.raises(MotesError) as error:
        refuse_emitters(SimpleNamespace(source="spawner.toml", emitters=({"rate": 10},)))
    assert str(error.value).startswith("spawner.toml: [[emitters]]: ")
