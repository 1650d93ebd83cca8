"""Built-in scenes: TOML files shipped in ``scene/scenes/``, which users can copy and edit.

The first line of each file is a comment, ``# description``, which ``motes scenes`` prints. A
built-in name is a plain name that ``motes scenes`` lists; anything else (with a ``/``, a
``..``, a suffix) is a path, which must exist: a name never reaches outside the package.
"""

from __future__ import annotations

from pathlib import Path

from motes.ecs.errors import SceneError

SCENES_DIR = Path(__file__).parent / "scenes"
DEFAULT_SCENE = "bridge"


def scene_path(name: str) -> Path | None:
    """The file of built-in scene ``name`` (a name ``motes scenes`` lists), or None."""
    if name not in {path.stem for path in SCENES_DIR.glob("*.toml")}:
        return None
    return SCENES_DIR / f"{name}.toml"


def list_scenes() -> list[tuple[str, str]]:
    """(name, one-line description) of every built-in scene, sorted by name."""
    scenes = []
    for path in sorted(SCENES_DIR.glob("*.toml")):
        first = path.read_text(encoding="utf-8").splitlines()[0]
        scenes.append((path.stem, first.lstrip("#").strip()))
    return scenes


def resolve(argument: str | None) -> Path:
    """The scene file for a command-line argument: a path, or a built-in name."""
    if argument is None:
        argument = DEFAULT_SCENE
    path = Path(argument)
    try:
        if path.is_file():
            return path
    except OSError as error:  # a name too long, a directory that cannot be searched
        raise SceneError(f"{argument}: cannot read: {error.strerror or error}") from None
    builtin = scene_path(argument)
    if builtin is not None:
        return builtin
    if path.suffix or path.parent != Path(".") or argument != path.name:
        raise SceneError(f"{argument}: no such scene file")
    known = ", ".join(name for name, _ in list_scenes())
    raise SceneError(f"{argument}: no such scene file or built-in scene (built-in: {known})")
