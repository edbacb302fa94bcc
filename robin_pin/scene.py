"""3D-only scene obstacles: pipe supports, neighbouring pipes, walls.

They are solids in frame 0 (z = the main pipe axis) that the 3D safety layer keeps every
robot body away from; they are not drawn in the developed view and have no objective term.
The main pipe and its branch inlets are not scene obstacles: they come from the pipe radius
and the developed-view obstacles (each a :class:`robin_pin.Inlet`, a branch cylinder of its
``height``).

Ranges (:mod:`robin_pin.checks`): centres within 1 km of the origin (``POSITION``), sizes,
radii and lengths 1 mm to 10 m (``LENGTH``), angles within 100 rad (``ANGLE``), the axis
entries within 1e3 (:data:`DIRECTION`, normalised, not zero).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from robin_pin.checks import ANGLE, LENGTH, POSITION, Range, real, real_array
from robin_pin.exceptions import ParameterError

#: Range of the entries of a cylinder's axis direction.
DIRECTION = Range(-1e3, 1e3, "")


def _vector3(name: str, value: object, within: Range) -> tuple[float, float, float]:
    if isinstance(value, str | bytes):
        raise ParameterError(f"{name} must be 3 finite numbers, got {value!r}")
    array = real_array(name, value)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} must be 3 finite numbers, got {value!r}")
    values = tuple(real(f"{name}[{i}]", float(x), within=within) for i, x in enumerate(array))
    return cast(tuple[float, float, float], values)  # 3 entries: the shape check above


@dataclass(frozen=True)
class Box:
    """A box of full ``size`` (x, y, z) [m] centred at ``center`` [m], turned by ``rpy``
    [rad] (roll, pitch, yaw about the fixed x, y, z axes, as in URDF), in frame 0."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "box"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector3("box center", self.center, POSITION))
        object.__setattr__(self, "size", _vector3("box size", self.size, LENGTH))
        object.__setattr__(self, "rpy", _vector3("box rpy", self.rpy, ANGLE))
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"box name must be a non-empty string, got {self.name!r}")


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder of ``radius`` and ``length`` [m], centred at ``center`` [m], its axis
    along the direction ``axis`` (normalised here), in frame 0."""

    center: tuple[float, float, float]
    axis: tuple[float, float, float]
    radius: float
    length: float
    name: str = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector3("cylinder center", self.center, POSITION))
        axis = np.array(_vector3("cylinder axis", self.axis, DIRECTION))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise ParameterError(f"cylinder axis must not be zero, got {list(self.axis)}")
        object.__setattr__(self, "axis", tuple(float(a) for a in axis / norm))
        object.__setattr__(self, "radius", real("cylinder radius", self.radius, within=LENGTH))
        object.__setattr__(self, "length", real("cylinder length", self.length, within=LENGTH))
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"cylinder name must be a non-empty string, got {self.name!r}")


SceneObstacle = Box | Cylinder
