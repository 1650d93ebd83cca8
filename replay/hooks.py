"""What :class:`~motes.ecs.world.World` hands to the front-ends, registered through the
``motes.front_ends`` entry point (the core may not import them): ``world.record``
(:mod:`motes.replay.session`), ``world.to_scene`` (:mod:`motes.scene.write`),
``World.from_scene`` and ``World.from_scene_text``."""

from __future__ import annotations

from pathlib import Path

from motes.ecs.errors import SceneError
from motes.ecs.registry import register_front_end
from motes.ecs.world import World
from motes.replay.session import record
from motes.scene import builtin
from motes.scene.build import build_world
from motes.scene.schema import load_scene, parse_scene
from motes.scene.write import scene_text


def from_scene(source: str | Path) -> World:
    """The world of a scene file: ``source`` is its path or a built-in scene's name, never TOML
    text (:func:`from_scene_text` reads that), whatever characters the path holds."""
    if not isinstance(source, str | Path):
        raise TypeError(f"from_scene takes a path or a built-in scene's name, not {source!r}")
    if isinstance(source, str) and "\n" in source:  # no path: say which call reads text
        first = source.splitlines()[0][:40]
        raise SceneError(
            f"{first!r}...: no such scene file (for a scene's TOML text use World.from_scene_text)"
        )
    return build_world(load_scene(builtin.resolve(str(source))))[0]


def from_scene_text(text: str, source: str = "<scene text>") -> World:
    """The world of a scene's TOML ``text`` (what :meth:`World.to_scene` returns); ``source``
    names it in error messages."""
    return build_world(parse_scene(text, source))[0]


register_front_end("record", record)
register_front_end("to_scene", scene_text)
register_front_end("from_scene", from_scene)
register_front_end("from_scene_text", from_scene_text)
