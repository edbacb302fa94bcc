"""The report's other two controllers, built on :class:`robin_pin.jog.JogController`: the
conventional 7-DoF part (section 1) and the alternative 6-DoF part (section 2)."""

from __future__ import annotations

from typing import Any

import pinocchio as pin

from robin_pin.developed_view import (
    check_radius,
)
from robin_pin.exceptions import ParameterError
from robin_pin.jog.controller import JogController
from robin_pin.model import loaded_pipe_radius
from robin_pin.tasks import (
    DevelopedViewTask,
    MovingFrameTask,
)


def _refuse_options(preset: str, options: dict, own: tuple[str, ...]) -> None:
    """A ParameterError when ``options`` sets what the ``preset`` controller sets itself."""
    taken = [name for name in own if name in options]
    if taken:
        raise ParameterError(
            f"{preset} sets {', '.join(taken)} itself; build a JogController for other ones"
        )


def conventional_controller(
    robot: pin.RobotWrapper | pin.Model, pipe_radius: float, **options: Any
) -> JogController:
    """The 7-DoF conventional part (report section 1): l, z, h of O7 and the heading alpha of
    its last link (z_6), plus the heights h of O3 and O5; q7 is left out (locked).
    Command ``xdot = [dl, dz, dh of O7, dalpha, dh3, dh5]``."""
    radius = check_radius(pipe_radius)
    tasks = [
        DevelopedViewTask("dh_7", radius, ("l", "z", "h")),
        DevelopedViewTask("dh_6", radius, ("alpha",)),
        DevelopedViewTask("dh_3", radius, ("h",)),
        DevelopedViewTask("dh_5", radius, ("h",)),
    ]
    _refuse_options("conventional_controller", options, ("tasks", "points"))
    options.setdefault("locked_joints", ("joint_7",))
    # the heights of O3 and O5 move little per radian (L2 is short): sigma_min is about
    # 0.003-0.01 at typical poses, so damping starts lower than for the 13-DoF JOG
    options.setdefault("damping_threshold", 1e-3)
    return JogController(robot, radius, tasks=tasks, points=(), **options)


def alternative_controller(
    robot: pin.RobotWrapper | pin.Model, frame: str = "ee", **options: Any
) -> JogController:
    """The 6-DoF alternative part alone (report section 2): 5-DoF JOG of the tool position
    and its x_6 direction in the moving frame F_f (eq. 7-10), minimal-norm joint velocities
    (eq. 12). Command ``xdot = [x, y, z, rot_x, rot_y]`` in [m/s] and [rad/s], in F_f.
    ``pipe_radius`` [m] (default: the one ``robot`` was loaded for) is the 3D safety
    layer's main pipe: mount the chain outside it (``load("alternative", base=...)``)."""
    _refuse_options("alternative_controller", options, ("tasks", "points"))
    options.setdefault("pipe_radius", loaded_pipe_radius(robot))
    if options["pipe_radius"] is None:
        raise ParameterError("alternative_controller: pass pipe_radius (the robot has none)")
    return JogController(robot, tasks=[MovingFrameTask(frame)], points=(), **options)
