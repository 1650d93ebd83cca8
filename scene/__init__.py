"""Scene files: the TOML schema and its validation, building a world from a scene, the built-in
scenes and the generators that write them."""

from motes.scene.build import build_world
from motes.scene.builtin import list_scenes, resolve
from motes.scene.schema import Scene, Settings, load_scene, parse_scene

__all__ = [
    "Scene",
    "Settings",
    "build_world",
    "list_scenes",
    "load_scene",
    "parse_scene",
    "resolve",
]
