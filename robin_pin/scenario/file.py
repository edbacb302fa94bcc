"""The text of a scenario: a shipped scenario by name (:func:`shipped_scenarios`) or a TOML
file, read and parsed into its tables (:func:`read_scenario_file`), every way it can fail a
:class:`ScenarioError` naming it."""

from __future__ import annotations

import tomllib
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

from robin_pin.exceptions import ScenarioError
from robin_pin.scenario.schema import MAX_FILE_BYTES
from robin_pin.scenario.values import show


def shipped_scenarios() -> tuple[str, ...]:
    """Names of the scenarios that ship with robin_pin."""
    folder = resources.files("robin_pin.scenarios")
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def read_scenario_file(path: str | Path) -> tuple[dict[str, Any], str]:
    """The parsed TOML tables of a shipped scenario name or a file, and its source name.
    Every way a file can fail to be a scenario's text is a :class:`ScenarioError` naming it:
    missing, a directory or device, unreadable, larger than :data:`MAX_FILE_BYTES`, not
    UTF-8, not TOML, nested too deeply, or holding an integer too long to read."""
    if not isinstance(path, str | PathLike):
        raise ScenarioError(f"scenario must be a name or a path, got {show(path)}")
    if isinstance(path, str) and path in shipped_scenarios():
        source = f"{path}.toml"
        data = resources.files("robin_pin.scenarios").joinpath(source).read_bytes()
    else:
        try:
            file = Path(path)
            source = str(file)
            regular = file.is_file()
        except (OSError, ValueError) as error:  # a NUL byte, a name too long
            raise ScenarioError(
                f"scenario {show(str(path))}: not a readable file: {error}"
            ) from None
        if not regular:
            raise ScenarioError(
                f"scenario {show(source)} is not a file nor a shipped scenario "
                f"({', '.join(shipped_scenarios())})"
            )
        try:
            with file.open("rb") as stream:
                data = stream.read(MAX_FILE_BYTES + 1)
        except OSError as error:
            raise ScenarioError(f"{source}: cannot be read: {error.strerror or error}") from None
        if len(data) > MAX_FILE_BYTES:
            raise ScenarioError(
                f"{source}: larger than {MAX_FILE_BYTES} bytes, the most a scenario file may have"
            )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{source}: not UTF-8 text (TOML is UTF-8): {error}") from None
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: not valid TOML: {error}") from None
    except RecursionError:
        raise ScenarioError(
            f"{source}: not valid TOML: arrays or tables nested too deeply"
        ) from None
    except (ValueError, OverflowError, MemoryError) as error:  # an int of over 4300 digits
        raise ScenarioError(f"{source}: not valid TOML: {show(str(error))}") from None
