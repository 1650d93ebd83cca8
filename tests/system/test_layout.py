"""The layout promises: one ``motes`` namespace, layers that import one way, no import cycle, a
type checker and a linter that are clean, and a wheel that ships only ``motes/...``."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import grimp
import pytest

ENGINE = ("motes.components", "motes.ecs", "motes.systems")
FRONT_ENDS = ("motes.scene", "motes.replay", "motes.study", "motes.cli")
LAYERS = (*ENGINE, *FRONT_ENDS)


def run(*command: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_importing_the_core_loads_no_system_and_no_front_end(tmp_path):
    probe = (
        "import sys, motes.ecs, motes.components\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('motes.'))\n"
        f"bad = [m for m in loaded if m.startswith(('motes.systems', *{FRONT_ENDS!r}))]\n"
        "print(bad)\n"
    )
    done = run(sys.executable, "-c", probe, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_built_in_systems_register_through_the_entry_point():
    from importlib.metadata import entry_points

    points = {p.name: p.value for p in entry_points(group="motes.systems")}
    assert points.get("builtin") == "motes.systems"


def test_import_contracts_are_kept(repository):
    lint_imports = Path(sys.executable).parent / "lint-imports"  # import-linter's command
    done = run(str(lint_imports), "--config", "pyproject.toml", cwd=repository)
    assert done.returncode == 0, done.stdout + done.stderr
    assert " 0 broken" in done.stdout


def test_the_layers_contract_names_every_folder_the_package_maps(repository):
    """Every folder setup.py maps is a layer of the one-way contract, front-ends above systems
    above the engine: a new room must take its place there."""
    config = tomllib.loads((repository / "pyproject.toml").read_text())
    (contract,) = [c for c in config["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    assert contract["layers"] == ["motes.cli", "motes.study", "motes.replay", "motes.scene",
                                  "motes.systems", "motes.ecs", "motes.components"]  # fmt: skip
    assert set(config["tool"]["importlinter"]["root_packages"]) == set(LAYERS)
    mapped = {p.name for p in repository.iterdir() if (p / "__init__.py").is_file()}
    assert {f"motes.{name}" for name in mapped} == set(LAYERS)


def test_systems_may_not_import_the_world_class(repository):
    """Systems get a world's view (WorldView), never the World: the contract says so."""
    config = tomllib.loads((repository / "pyproject.toml").read_text())
    forbidden = [c for c in config["tool"]["importlinter"]["contracts"] if c["type"] == "forbidden"]
    assert any(
        c["source_modules"] == ["motes.systems"] and c["forbidden_modules"] == ["motes.ecs.world"]
        and not c.get("allow_indirect_imports", False)
        for c in forbidden
    )  # fmt: skip


def test_no_import_cycle_between_modules():
    graph = grimp.build_graph(*LAYERS)
    modules = sorted(graph.modules)
    imports = {m: graph.find_modules_directly_imported_by(m) for m in modules}
    # Tarjan's strongly connected components: any component of two or more modules is a cycle.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        for other in sorted(imports[module]):
            if other not in index:
                visit(other)
                low[module] = min(low[module], low[other])
            elif other in stack:
                low[module] = min(low[module], index[other])
        if low[module] == index[module]:
            component = []
            while True:
                top = stack.pop()
                component.append(top)
                if top == module:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in modules:
        if module not in index:
            visit(module)
    assert cycles == []


def test_ruff_is_clean(repository):
    check = run(sys.executable, "-m", "ruff", "check", ".", cwd=repository)
    assert check.returncode == 0, check.stdout
    formatted = run(sys.executable, "-m", "ruff", "format", "--check", ".", cwd=repository)
    assert formatted.returncode == 0, formatted.stdout


@pytest.mark.slow
def test_type_checker_is_clean_on_the_library(repository, tmp_path):
    """mypy reads the installed package as any user's type checker would (motes ships
    py.typed): after ``pip install .`` a copy of this checkout, after the README's
    ``pip install -e . --config-settings editable_mode=strict`` links to its files."""
    installed = Path(__import__("motes").__path__[0])
    for source in repository.glob("*/**/*.py"):
        layer = source.relative_to(repository).parts[0]
        if f"motes.{layer}" not in LAYERS:
            continue
        copy = installed / source.relative_to(repository)
        assert copy.is_file() and copy.read_bytes() == source.read_bytes(), (
            f"the installed motes is not this checkout ({copy}): install it again"
        )
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(repository / "pyproject.toml"),
         "--cache-dir", str(tmp_path / "cache"), "-p", "motes"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.slow
def test_the_wheel_holds_only_the_motes_package_and_runs_from_it(repository, tmp_path):
    built = run(
        sys.executable, "-m", "pip", "wheel", str(repository), "--no-deps",
        "-w", str(tmp_path / "dist"), cwd=tmp_path, timeout=600,
    )  # fmt: skip
    assert built.returncode == 0, built.stdout + built.stderr
    (wheel,) = (tmp_path / "dist").glob("motes-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    packaged = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert packaged == {"motes"}
    assert "motes/__main__.py" in names and "motes/scene/scenes/cloth.toml" in names
    assert not any(n.startswith(("motes/tests", "motes/benchmarks", "motes/setup")) for n in names)
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = {**__import__("os").environ, "PYTHONPATH": str(site)}
    probe = (
        "import motes.ecs, motes.systems, motes.components, motes.cli.main as m; print(m.__file__)"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0 and done.stdout.startswith(str(site)), done.stdout + done.stderr
    for old in ("ecs", "systems", "components", "scene", "cli"):
        gone = subprocess.run(
            [sys.executable, "-c", f"import {old}"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
        )
        assert gone.returncode != 0 and "No module named" in gone.stderr
    scenes = subprocess.run(
        [sys.executable, "-m", "motes", "scenes"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert scenes.returncode == 0 and "cloth" in scenes.stdout, scenes.stderr
