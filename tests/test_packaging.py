"""The package as installed: every module imports, the installed robot data are the
checkout's (the editable install copies description/: a stale copy fails here; reinstall),
and the compiled core is the checkout's build."""

from __future__ import annotations

import filecmp
import hashlib
import importlib
import tomllib
import warnings
from pathlib import Path

import robin_description

from robin_pin.core import core

ROOT = Path(__file__).parents[1]


def test_every_module_imports():
    for path in sorted((ROOT / "robin_pin").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":
            continue
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        with warnings.catch_warnings():  # robin_pin.description: the deprecated alias
            warnings.simplefilter("ignore", DeprecationWarning)
            importlib.import_module(name)


def test_the_wheel_takes_the_whole_package():
    settings = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["scikit-build"]
    assert settings["wheel"]["packages"] == ["robin_pin"]  # with every subpackage and data


def test_the_installed_robot_data_are_the_checkouts():
    installed = Path(robin_description.PACKAGE_PATH)
    for source in (ROOT / "description").rglob("*"):
        if source.is_file() and "__pycache__" not in source.parts:
            copy = installed / source.relative_to(ROOT / "description")
            assert copy.is_file(), f"{copy} missing: reinstall (pip install -e .)"
            assert filecmp.cmp(source, copy, shallow=False), f"{copy} is stale: reinstall"
    for path in (robin_description.XACRO_PATH, robin_description.SRDF_XACRO_PATH):
        assert Path(path).is_file()


def test_the_compiled_core_is_built_from_the_checkouts_sources():
    files = sorted((ROOT / "src" / "robin_core").glob("*.[ch]pp"))
    digests = "".join(hashlib.sha256(f.read_bytes()).hexdigest() + "\n" for f in files)
    assert hashlib.sha256(digests.encode()).hexdigest() == core.SOURCES, (
        "robin_pin._core is not built from these sources: reinstall (pip install -e .)"
    )
