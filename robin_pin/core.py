"""The compiled core: ``robin_pin._core``, C++ on Pinocchio and Eigen (``src/robin_core``),
built by the package's install (CMake, nanobind) against one pin release.

The core links Pinocchio's C++ library, whose ABI changes between releases, so it runs
only with the pin release it was built against (pyproject.toml pins it). This module
imports it after ``pinocchio`` (which loads the library) and checks the release: a
mismatch is a :class:`CoreError` at import that says how to rebuild, never a crash in a
step. Every other module takes the core's functions from here."""

from __future__ import annotations

import pinocchio

from robin_pin.exceptions import CoreError

_REBUILD = "reinstall robin_pin with this pin (pip install --force-reinstall --no-deps <robin_pin>)"

try:
    import robin_pin._core as _core
except ImportError as error:  # not built, or built against another libpinocchio
    raise CoreError(
        f"robin_pin's compiled core (robin_pin._core) does not load with pin "
        f"{pinocchio.__version__}: {error}; {_REBUILD}"
    ) from error

if pinocchio.__version__ != _core.PINOCCHIO_VERSION:
    raise CoreError(
        f"robin_pin's compiled core was built against pin {_core.PINOCCHIO_VERSION}, but pin "
        f"{pinocchio.__version__} is installed (supported: pin {_core.PINOCCHIO_VERSION}); "
        f"{_REBUILD}"
    )

core = _core

__all__ = ["CoreError", "core"]
