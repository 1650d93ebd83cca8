"""Packaging: the repository root is the ``motes`` package and its folders are its subpackages:
the engine's ``components/``, ``ecs/`` and ``systems/``, and the front-ends' ``scene/``,
``replay/``, ``study/`` and ``cli/`` (``motes.components`` ... ``motes.cli``).

Everything else lives in pyproject.toml. This file exists because setuptools' own package
finder names packages after their folders: it finds the packages under these folders, and
the names are prefixed here, so a new subpackage needs no edit.
"""

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

LAYERS = ("components", "ecs", "systems", "scene", "replay", "study", "cli")


class BuildPy(build_py):
    """Of the repository root's own modules, ship only ``__main__`` (``python -m motes``)."""

    def find_package_modules(self, package: str, package_dir: str) -> list[tuple[str, str, str]]:
        modules = super().find_package_modules(package, package_dir)
        if package != "motes":
            return modules
        return [module for module in modules if module[1] == "__main__"]


found = find_packages(include=[name for layer in LAYERS for name in (layer, f"{layer}.*")])
setup(
    packages=["motes", *(f"motes.{name}" for name in found)],
    package_dir={"motes": ".", **{f"motes.{layer}": layer for layer in LAYERS}},
    cmdclass={"build_py": BuildPy},
)
