"""The checked scenario (:class:`Scenario`) and a part of its JOG script (:class:`Segment`):
what a scenario file says, and the robot, controller and start pose it builds."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.exceptions import ScenarioError
from robin_pin.jog import JogController, alternative_controller, conventional_controller
from robin_pin.model import load
from robin_pin.plant import Inlet
from robin_pin.scene import Box, Cylinder
from robin_pin.start import start_for


@dataclass(frozen=True)
class Segment:
    """One part of a JOG script: the command ``xdot`` (dim,) held for ``duration`` [s]."""

    duration: float
    xdot: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """A checked scenario. ``robot_parameters`` go to :func:`robin_pin.load` (``base`` as a
    ``pin.SE3``), ``controller_options`` to the controller of ``mode``; ``start`` is
    ``"home"`` or a configuration (n,) [rad]; ``dt`` the control period [s]; ``scene`` the
    3D-only obstacles (:class:`robin_pin.scene.Box`, :class:`robin_pin.scene.Cylinder`) in
    frame 0, given to the controller when it takes a ``scene`` keyword."""

    name: str
    description: str
    variant: str
    robot_parameters: dict[str, Any]
    mode: str
    controller_options: dict[str, Any]
    obstacles: tuple[Inlet, ...]
    start: str | np.ndarray
    dt: float
    script: tuple[Segment, ...]
    source: str = field(default="")
    scene: tuple[Box | Cylinder, ...] = ()

    @property
    def pipe_radius(self) -> float:
        return float(self.robot_parameters["pipe_radius"])

    @property
    def duration(self) -> float:
        return float(sum(segment.duration for segment in self.script))

    @property
    def steps(self) -> int:
        """The control steps of the script, its plan: each segment is played as
        ``round(duration / dt)`` steps (at most :data:`MAX_STEPS`, checked at load)."""
        return sum(round(segment.duration / self.dt) for segment in self.script)

    def load_robot(self) -> pin.RobotWrapper:
        """The robot of this scenario."""
        return load(self.variant, **self.robot_parameters)

    def controller(self, robot: pin.RobotWrapper, **overrides: Any) -> JogController:
        """The controller of this scenario for ``robot`` (options may be overridden), with the
        :attr:`scene` obstacles."""
        options = {**self.controller_options, **overrides}
        if self.mode == "developed_view":
            factory: Callable[..., JogController] = JogController
            arguments: tuple = (robot, self.pipe_radius, self.obstacles)
        elif self.mode == "conventional":
            factory, arguments = conventional_controller, (robot, self.pipe_radius)
        else:  # the pipe of the scenario, not alternative_controller's placeholder
            factory, arguments = alternative_controller, (robot,)
            options.setdefault("pipe_radius", self.pipe_radius)
        options.setdefault("scene", self.scene)
        return factory(*arguments, **options)

    def start_configuration(
        self, robot: pin.RobotWrapper, controller: JogController | None = None
    ) -> np.ndarray:
        """The start configuration (n,) [rad], checked against the joint limits and in 3D
        (:func:`robin_pin.start.start_for`): ``start.q = "home"`` is the SRDF's home for the
        default robot and a computed start for any other pipe radius or lengths. The 3D
        check uses ``controller`` (default: this scenario's) and its safety layer."""
        model = robot.model
        if not isinstance(self.start, str):
            q = np.array(self.start)
            if q.shape != (model.nq,):
                raise ScenarioError(
                    f"{self.source}: start.q has {q.size} values, the robot {model.nq}"
                )
            bad = np.flatnonzero((q < model.lowerPositionLimit) | (q > model.upperPositionLimit))
            if bad.size:
                i = bad[0]
                raise ScenarioError(
                    f"{self.source}: start.q[{i}] = {float(q[i])!r} is outside the limits of "
                    f"joint_{i + 1} [{float(model.lowerPositionLimit[i])!r}, "
                    f"{float(model.upperPositionLimit[i])!r}]"
                )
        controller = self.controller(robot) if controller is None else controller
        parameters = {}
        if self.variant == "full":  # the robot may have other cells than the scenario says
            parameters = {**self.robot_parameters, "cells": (model.nq - 7) // 2}
        return start_for(controller, parameters, self.start, f"{self.source}: start", self.variant)
