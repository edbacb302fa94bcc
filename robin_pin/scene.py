"""3D-only scene obstacles: pipe supports, neighbouring pipes, walls.

They are solids in frame 0 (z = the main pipe axis) that the 3D safety layer keeps every
robot body away from; they are not drawn in the developed view and have no objective term.
The main pipe and its branch inlets are not scene obstacles: they come from the pipe radius
and the developed-view obstacles (each :class:`robin_pin.CircularObstacle` stands for an
inlet of its ``height``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robin_pin.checks import real
from robin_pin.exceptions import ParameterError


def _vector3(name: str, value: object) -> tuple[float, float, float]:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be 3 finite numbers, got {value!r}") from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} must be 3 finite numbers, got {value!r}")
    return (float(array[0]), float(array[1]), float(array[2]))


@dataclass(frozen=True)
class Box:
    """A box of full ``size`` (x, y, z) [m] centred at ``center`` [m], turned by ``rpy``
    [rad] (roll, pitch, yaw about the fixed x, y, z axes, as in URDF), in frame 0."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "box"

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector3("box center", self.center))
        size = _vector3("box size", self.size)
        if min(size) <= 0.0:
            raise ParameterError(f"box size must be positive, got {list(size)}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "rpy", _vector3("box rpy", self.rpy))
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
        object.__setattr__(self, "center", _vector3("cylinder center", self.center))
        axis = np.array(_vector3("cylinder axis", self.axis))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise ParameterError(f"cylinder axis must not be zero, got {list(self.axis)}")
        object.__setattr__(self, "axis", tuple(float(a) for a in axis / norm))
        object.__setattr__(self, "radius", real("cylinder radius", self.radius, positive=True))
        object.__setattr__(self, "length", real("cylinder length", self.length, positive=True))
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"cylinder name must be a non-empty string, got {self.name!r}")


SceneObstacle = Box | Cylinder
