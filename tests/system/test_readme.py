"""The README's examples run as written (docs that match the code)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[2] / "README.md"


def test_composing_example_runs_and_does_what_it_says(capsys, tmp_path, monkeypatch):
    from motes.cli.main import main
    from motes.ecs import World

    text = README.read_text(encoding="utf-8")
    block = re.search(r"## Composing a world in code\n\n```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)  # it records replays/mine.rrd
    namespace: dict = {}
    exec(compile(block, str(README), "exec"), namespace)
    world = namespace["world"]
    assert world.frame == 600 and abs(world.time - 1.0) < 1e-12
    assert world.positions[0].tolist() == [0.0, 0.0, 2.0]  # the immovable post
    assert np.all(np.isfinite(world.positions))
    assert "Position(" in capsys.readouterr().out
    assert main(["replay", "replays/mine.rrd"]) == 0  # as the comment says
    copy = World.from_scene_text(namespace["scene"])
    assert copy.positions.tobytes() == world.positions.tobytes()


def test_readme_commands_name_real_subcommands():
    from motes.cli.main import build_parser

    text = README.read_text(encoding="utf-8")
    blocks = "\n".join(re.findall(r"```sh\n(.*?)```", text, re.S))
    used = set(re.findall(r"^motes (\w+)", blocks, re.M))
    known = set(build_parser()._subparsers._group_actions[0].choices)
    assert used and used <= known


def test_changing_world_example_runs_and_does_what_it_says(capsys):
    text = README.read_text(encoding="utf-8")
    block = re.search(r"## Worlds that change\n\n.*?```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(block, str(README), "exec"), namespace)
    world = namespace["world"]
    assert world.frame == 240 and abs(world.time - 2.0) < 1e-9
    ids = world.entity_ids
    debris, shell = namespace["debris"], namespace["shell"]
    assert not np.isin(debris[:10], ids).any() and np.isin(debris[10:], ids).all()
    assert shell not in ids  # its 0.5 s lifetime has run out
    # 2 s of 600 sparks a second, none expired yet (2 s lifetimes count from the end of the step
    # that made them): rate x T within one (floor of rate t at a time summed in binary).
    assert abs(ids.shape[0] - (990 + 1200)) <= 1
    assert namespace["drawn"].shape == (ids.shape[0], 3)
    assert f"{ids.shape[0]} live particles" in capsys.readouterr().out


def test_readme_lists_every_integrator():
    import motes.systems  # noqa: F401  (registers the built-in integrators)
    from motes.ecs.registry import integrators

    text = README.read_text(encoding="utf-8")
    paragraph = re.search(r"Integrators, chosen by name:(.*?)\n\n", text, re.S).group(1)
    assert set(re.findall(r"`([a-z0-9-]+)`", paragraph)) == set(integrators())
