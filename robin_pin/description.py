"""Deprecated alias of :mod:`robin_pin.model` (loading the robot), kept so that code written
before the rename keeps working: ``description`` now means the robot's data package alone
(``description/``, installed as ``robin_description``). Import ``robin_pin.model``."""

import warnings
from pathlib import Path

from robin_description import PACKAGE_PATH

from robin_pin.model import *  # noqa: F403 - the same public names
from robin_pin.model import __all__ as _model_names

__all__ = [*_model_names, "description_dir"]


def description_dir() -> Path:
    """The installed ``description/`` folder: ``robin_description.PACKAGE_PATH``."""
    return Path(PACKAGE_PATH)


warnings.warn(
    "robin_pin.description is deprecated: import robin_pin.model (the same names); the "
    "description files' paths are robin_description.PACKAGE_PATH, XACRO_PATH, SRDF_XACRO_PATH",
    DeprecationWarning,
    stacklevel=2,
)
