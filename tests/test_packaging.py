"""The package as installed: every subpackage is in pyproject's list (a wheel built from it
would miss one that is not) and every module imports."""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_every_subpackage_is_declared():
    declared = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    on_disk = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "robin_pin").rglob("__init__.py")
        if "__pycache__" not in init.parts
    }
    assert on_disk <= declared, sorted(on_disk - declared)


def test_every_module_imports():
    for path in sorted((ROOT / "robin_pin").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":
            continue
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        importlib.import_module(name)
