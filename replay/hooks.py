"""What :class:`~motes.ecs.world.World` hands to the front-ends, registered through the
``motes.front_ends`` entry point (the core may not import them): ``world.record``
(:mod:`motes.replay.session`), ``world.to_scene`` (:mod:`motes.scene.write`) and
``World.from_scene``."""

from __future__ import annotations

from pathlib import Path

from motes.ecs.registry import register_front_end
from motes.ecs.world import World
from motes.replay.session import record
from motes.scene import builtin
from motes.scene.build import build_world
from motes.scene.schema import load_scene, parse_scene
from motes.scene.write import scene_text


def from_scene(source: str | Path) -> World:
    """The world of a scene: ``source`` is a path, a built-in scene's name, or TOML text (a
    string with a newline or an ``=`` in it)."""
    if isinstance(source, str) and ("\n" in source or "=" in source):
        scene = parse_scene(source, "<scene text>")
    else:
        scene = load_scene(builtin.resolve(str(source)))
    return build_world(scene)[0]


register_front_end("record", record)
register_front_end("to_scene", scene_text)
register_front_end("from_scene", from_scene)
