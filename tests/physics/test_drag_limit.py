"""Drag in the stability prediction: v' = -lambda v with lambda = k1 / m is stable for an explicit
step only while lambda dt stays below the integrator's ``stable_decay_dt`` (issue 14, case 17).

Each limit is checked against the run itself: just below it the velocity decays, just above it
grows until the guard stops the run. The margin is 2 %: |amplification| - 1 is then about
0.02 z |slope|, which over 400 steps is a factor e^(+-8 z |slope|), far from 1 either way.
"""

from __future__ import annotations

import pytest

from motes.components import Drag, Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.errors import BlowUpError
from motes.ecs.registry import integrators
from motes.ecs.stability import estimate

EXPLICIT = sorted(name for name, cls in integrators().items() if not cls.adaptive)


def dragged(integrator: str, k1: float = 100.0, k2: float = 0.0, v0: float = 1.0) -> World:
    world = World(gravity=(0.0, 0.0, 0.0), integrator=integrator)
    world.spawn(Position(0.0, 0.0, 0.0), Velocity(v0, 0.0, 0.0), Mass(1.0), Drag(k1=k1, k2=k2))
    return world


def speed_after(world: World, steps: int, dt: float) -> float:
    """|v| after ``steps`` steps, inf if the run blew up."""
    try:
        world.run(steps, dt)
    except BlowUpError:
        return float("inf")
    return abs(float(world.velocities[0, 0]))


@pytest.mark.parametrize("integrator", EXPLICIT)
def test_the_predicted_drag_limit_is_where_the_run_turns_unstable(integrator):
    prediction = estimate(dragged(integrator).view, 0.01)
    assert prediction.limiting.startswith("drag") and "at entity 1" in prediction.limiting
    assert prediction.decay_max == 100.0
    limit = integrators()[integrator].stable_decay_dt
    assert prediction.dt_max == pytest.approx(limit / 100.0, rel=1e-15)
    assert speed_after(dragged(integrator), 400, 0.98 * prediction.dt_max) < 1e-3
    assert speed_after(dragged(integrator), 400, 1.02 * prediction.dt_max) > 1e3


@pytest.mark.parametrize(
    ("integrator", "limit"),
    [("explicit-euler", 2.0), ("semi-implicit-euler", 2.0), ("implicit-euler", 2.0),
     ("velocity-verlet", 4.0), ("rk4", 2.785293563405282)],
)  # fmt: skip
def test_the_decay_limits_are_the_textbook_ones(integrator, limit):
    # Euler: v *= 1 - z; Verlet's closing half kick at the half-step velocity: (1 - z/2)^2;
    # RK4: the Taylor polynomial of exp(-z) to order 4, whose real stability interval ends at
    # 2.7852935634 (Hairer and Wanner, Solving ODEs II, IV.2).
    assert integrators()[integrator].stable_decay_dt == pytest.approx(limit, rel=1e-12)


def test_check_says_unstable_for_the_audited_scene(tmp_path, capsys):
    """k1 = 1000 N s/m at 1 kg and dt = 0.01 s (lambda dt = 10) blew up at frame 41 while
    ``motes check`` said stable for every integrator."""
    from motes.cli.main import main

    scene = tmp_path / "drag.toml"
    scene.write_text(
        '[world]\ndt = 0.01\nframes = 100\n\n[[particles]]\nname = "p"\n'
        "position = [0.0, 0.0, 0.0]\nvelocity = [1.0, 0.0, 0.0]\nmass = 1.0\n"
        "drag = { k1 = 1000.0 }\n"
    )
    for integrator in EXPLICIT:
        assert main(["check", str(scene), "--integrator", integrator]) == 1
        assert "drag at 'p'" in capsys.readouterr().out
    assert main(["run", str(scene), "--no-record"]) == 3
    err = capsys.readouterr().err.splitlines()
    assert "lambda dt = 10" in err[-1] and "dt < 0.002 s" in err[-1]


def test_quadratic_drag_is_linearised_at_the_initial_speed_with_a_note(capsys):
    # lambda = (k1 + 2 k2 |v|) / m = (1 + 2 * 10 * 3) = 61 1/s; the note's speed bound for
    # semi-implicit Euler at dt = 0.01 s: (2 / dt - k1) / (2 k2) = 9.95 m/s.
    prediction = estimate(dragged("semi-implicit-euler", k1=1.0, k2=10.0, v0=3.0).view, 0.01)
    assert prediction.decay_max == pytest.approx(61.0, rel=1e-15)
    assert prediction.stable
    assert prediction.notes == ("quadratic drag is stable at this dt up to 9.95 m/s",)


def test_adaptive_integrators_are_not_limited_by_drag():
    prediction = estimate(dragged("dopri5", k1=1e6).view, 0.01)
    assert prediction.stable
