"""The plant as coal solids, in frame 0: the main pipe and a cylinder for every branch inlet
(:class:`Environment`, its :class:`EnvironmentObject` ``pipe``, ``inlet_0``, ...), and the
signed distances of any coal geometry to them."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from robin_pin.checks import LENGTH, real
from robin_pin.exceptions import ParameterError
from robin_pin.plant import DEFAULT_PIPE_LENGTH, Inlet, Pipe

#: Name of the main pipe among the environment objects.
PIPE = "pipe"


@dataclass(frozen=True)
class EnvironmentObject:
    """One environment solid: ``name``, coal ``geometry`` and its ``placement`` in frame 0."""

    name: str
    geometry: coal.CollisionGeometry
    placement: pin.SE3


def inlet_placement(pipe_radius: float, inlet: Inlet) -> pin.SE3:
    """Placement in frame 0 of the coal cylinder of ``inlet`` (its local z = the branch
    axis e = (cos phi0, sin phi0, 0), centred half-way from the pipe axis to R + height)."""
    phi = inlet.l / pipe_radius
    axis = np.array([math.cos(phi), math.sin(phi), 0.0])
    rotation = np.column_stack([[0.0, 0.0, 1.0], np.cross(axis, [0.0, 0.0, 1.0]), axis])
    half = 0.5 * (pipe_radius + inlet.height)
    return pin.SE3(rotation, half * axis + np.array([0.0, 0.0, inlet.z]))


class Environment:
    """The main pipe (``pipe_radius`` [m], along z_0, ``pipe_length`` [m] centred on z = 0:
    :attr:`pipe`, a :class:`robin_pin.plant.Pipe`) and the branch ``inlets``
    (:class:`robin_pin.plant.Inlet`, whichever their developed-view envelope; each of its
    own ``height``, or of ``inlet_height`` [m] when given). ``pipe_radius`` and
    ``inlet_height`` are in :data:`robin_pin.checks.LENGTH` (1 mm to 10 m), ``pipe_length``
    in :data:`robin_pin.plant.PIPE_LENGTH` (10 cm to 1 km), an inlet no wider than the pipe;
    ParameterError otherwise.

    Objects: ``pipe``, ``inlet_0``, ``inlet_1``, ... (:attr:`objects`).
    """

    def __init__(
        self,
        pipe_radius: float,
        inlets: Iterable[Inlet] = (),
        *,
        pipe_length: float = DEFAULT_PIPE_LENGTH,
        inlet_height: float | None = None,
    ) -> None:
        self.pipe = Pipe(pipe_radius, pipe_length)
        if inlet_height is not None:
            inlet_height = real("inlet_height", inlet_height, within=LENGTH)
        if isinstance(inlets, Inlet | str | bytes):
            raise ParameterError(f"inlets must be a sequence of Inlet, got {inlets!r}")
        converted = []
        for i, inlet in enumerate(inlets):
            if not isinstance(inlet, Inlet):
                raise ParameterError(f"inlets[{i}] must be an Inlet, got {inlet!r}")
            if inlet_height is not None:
                inlet = replace(inlet, height=inlet_height)
            if inlet.radius > self.pipe_radius:
                raise ParameterError(
                    f"inlets[{i}].radius = {inlet.radius!r} m exceeds the pipe radius "
                    f"{self.pipe_radius!r} m: a perpendicular branch cannot be wider than the "
                    "main pipe"
                )
            converted.append(inlet)
        self.inlets: tuple[Inlet, ...] = tuple(converted)
        pipe = EnvironmentObject(
            PIPE, coal.Cylinder(self.pipe_radius, self.pipe_length), pin.SE3.Identity()
        )
        self.objects: tuple[EnvironmentObject, ...] = (
            pipe,
            *(
                EnvironmentObject(
                    f"inlet_{i}",
                    coal.Cylinder(inlet.radius, self.pipe_radius + inlet.height),
                    inlet_placement(self.pipe_radius, inlet),
                )
                for i, inlet in enumerate(self.inlets)
            ),
        )

    @property
    def pipe_radius(self) -> float:
        """R [m] of :attr:`pipe`."""
        return self.pipe.radius

    @property
    def pipe_length(self) -> float:
        """Length [m] of :attr:`pipe`."""
        return self.pipe.length

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    @classmethod
    def from_scenario(cls, scenario, **options: Any) -> Environment:
        """The environment of a :class:`robin_pin.Scenario`: its pipe and its obstacles, the
        inlets (options: ``pipe_length``, ``inlet_height``)."""
        return cls(scenario.pipe_radius, scenario.obstacles, **options)

    def distances_to(self, geometry: coal.CollisionGeometry, placement: pin.SE3) -> np.ndarray:
        """Signed distances [m] from any coal ``geometry`` at ``placement`` (frame 0) to
        every object, shape ``(len(objects),)`` (coal directly, no robot needed)."""
        request = coal.DistanceRequest()
        out = np.empty(len(self.objects))
        other = coal.Transform3s(placement.rotation, placement.translation)
        for i, obj in enumerate(self.objects):
            result = coal.DistanceResult()
            pose = coal.Transform3s(obj.placement.rotation, obj.placement.translation)
            out[i] = coal.distance(obj.geometry, pose, geometry, other, request, result)
        return out

    def __repr__(self) -> str:
        return (
            f"Environment(pipe_radius={self.pipe_radius!r}, inlets={list(self.inlets)!r}, "
            f"pipe_length={self.pipe_length!r})"
        )
