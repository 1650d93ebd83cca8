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

LAYERS = ("motes.components", "motes.ecs", "motes.systems")
FRONT_ENDS = ("motes.ecs.scene", "motes.ecs.replay", "motes.ecs.study", "motes.ecs.cli")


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


def test_the_core_contract_lists_every_core_module(repository):
    """A new file in ecs/ is core unless it sits in a front-end room: the contract must say so."""
    config = tomllib.loads((repository / "pyproject.toml").read_text())
    contract = next(c for c in config["tool"]["importlinter"]["contracts"] if "core" in c["name"])
    core = {
        f"motes.ecs.{p.stem}" for p in (repository / "ecs").glob("*.py") if p.stem != "__init__"
    }
    assert set(contract["source_modules"]) == core
    assert set(contract["forbidden_modules"]) == {"motes.systems", *FRONT_ENDS}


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
    """mypy cannot follow setup.py's folder mapping, so it checks a folder of links that has the
    installed layout (motes/ecs -> ecs/ ...), with the repository's own mypy settings."""
    top = tmp_path / "motes"
    top.mkdir()
    for layer in ("ecs", "systems", "components"):
        (top / layer).symlink_to(repository / layer, target_is_directory=True)
    packages = [arg for layer in LAYERS for arg in ("-p", layer)]
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(repository / "pyproject.toml"),
         "--cache-dir", str(tmp_path / "cache"), *packages],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
        env={**__import__("os").environ, "MYPYPATH": str(tmp_path)},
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
    assert "motes/__main__.py" in names and "motes/ecs/scene/scenes/cloth.toml" in names
    assert not any(n.startswith(("motes/tests", "motes/benchmarks", "motes/setup")) for n in names)
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = {**__import__("os").environ, "PYTHONPATH": str(site)}
    probe = "import motes.ecs, motes.systems, motes.components, motes.ecs.cli.main as m; print(m.__file__)"
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0 and done.stdout.startswith(str(site)), done.stdout + done.stderr
    for old in ("ecs", "systems", "components"):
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
