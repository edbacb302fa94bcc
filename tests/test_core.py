"""The compiled core (robin_pin._core) runs only with the pin release it was built against:
another one is a clear CoreError at import, never a crash."""

from __future__ import annotations

import subprocess
import sys

import pinocchio

from robin_pin.core import core


def _import_with_pin_version(version: str) -> subprocess.CompletedProcess:
    code = (
        "import pinocchio; pinocchio.__version__ = " + repr(version) + "\n"
        "try:\n    import robin_pin\n"
        "except ImportError as error:\n"
        "    print(type(error).__name__, error); raise SystemExit(3)\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_the_core_was_built_against_the_installed_pin():
    assert pinocchio.__version__ == core.PINOCCHIO_VERSION


def test_another_pin_release_is_a_core_error_at_import():
    for version in ("4.0.0", "4.1.1", "5.0.0"):
        result = _import_with_pin_version(version)
        assert result.returncode == 3, result.stderr
        assert result.stdout.startswith("CoreError"), result.stdout
        assert f"built against pin {pinocchio.__version__}" in result.stdout
        assert f"pin {version} is installed" in result.stdout
        assert "reinstall robin_pin" in result.stdout


def test_the_same_release_imports():
    result = _import_with_pin_version(pinocchio.__version__)
    assert result.returncode == 0, result.stdout + result.stderr
