"""Start configurations for any ROBIN: the SRDF's ``home`` for the default robot, an inverse
kinematics from a developed-view template otherwise, and a 3D check of every start.

``home`` was made for the default lengths and R = 0.203 m. For another pipe radius or other
lengths the same joint angles can put the arm inside the pipe, so :func:`computed_start`
solves for a start from a developed-view template of home: the probe at home's l, z, h,
alpha and tilt, z and h scaled with the arm (L3 + L4) and the probe (L7), every body clear
of the pipe, the inlets and the scene by its d_s plus :data:`START_MARGIN`. The solver is a
projected Levenberg-Marquardt iteration on those residuals (finite-difference Jacobian,
joint limits kept), from home's angles; when the template's probe position is blocked by
an inlet, the template is turned round the pipe (by quarter turns, then eighths) until a
start is found. :func:`check_start` refuses any start, given or computed, with a body
inside the pipe (the probe face: deeper than its contact allowance) or an inlet.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.bodies import PROBE_LINK
from robin_pin.developed_view import developed_view, wrap_l
from robin_pin.exceptions import RobinError, ScenarioError, SingularityError
from robin_pin.jog import JogController
from robin_pin.model import default_parameters, load
from robin_pin.safety_report import CONTACT_DEPTH

#: Extra room [m] beyond each pair's d_s that a computed start keeps.
START_MARGIN = 0.01
_ITERATIONS = 60


def is_default_robot(parameters: dict[str, Any]) -> bool:
    """Whether the robot parameters (as for :func:`robin_pin.load`) give the robot that
    the SRDF's ``home`` was made for (default lengths and pipe radius)."""
    defaults = default_parameters()
    keys = ("pipe_radius", "L1", "L2", "L3", "L4", "L5", "L6", "L7", "cells")
    return all(
        math.isclose(float(parameters.get(k, defaults[k])), float(defaults[k])) for k in keys
    )


#: What to do about a blocked start, by where the start came from (the end of the message of
#: :func:`check_start`; never a suggestion of what is already set).
GIVEN_HINT = 'choose another start.q, or start.q = "home" to compute one'
GIVEN_HOME_HINT = 'choose another start.q, or start.q = "home" for the SRDF home'
HOME_HINT = 'start.q = "home" is the SRDF home of this robot: give a start.q'
MOUNTED_HINT = (
    'start.q = "home" is the SRDF home of the chain on its robot.base: give a start.q, or a '
    "robot.base that mounts the chain outside the pipe"
)
COMPUTED_HINT = 'no clear start was computed for start.q = "home": give a start.q'


def check_start(
    controller: JogController, q: np.ndarray, source: str = "start", hint: str = GIVEN_HINT
) -> None:
    """Raise a ScenarioError naming the body, the obstacle and the depth [mm] if a body is
    inside the main pipe (the probe face: deeper than
    :data:`robin_pin.safety_report.CONTACT_DEPTH`), an inlet, a scene obstacle or another
    body at ``q``; the message ends with ``hint`` in parentheses."""
    layer = controller.safety_layer
    if layer is None:
        return
    pin.framesForwardKinematics(controller.model, controller.data, q)
    distances = layer.distances()
    tolerance = np.array([
        CONTACT_DEPTH if name.startswith(f"{PROBE_LINK} - pipe") else 0.0
        for name in layer.pair_names
    ])  # fmt: skip
    inside = distances + tolerance < 0.0
    if inside.any():
        k = int(np.argmin(np.where(inside, distances, np.inf)))
        raise ScenarioError(
            f"{source}: {layer.pair_names[k]} {1000.0 * -distances[k]:.1f} mm inside at the "
            f"start configuration ({hint})"
        )


@functools.lru_cache(maxsize=4)
def home_coordinates(cells: int = 3) -> tuple[float, ...]:
    """The developed view [l, z, h, alpha, tilt] of ``ee`` at the SRDF home of the default
    robot with ``cells`` snake cells (what home was made for)."""
    robot = load("full", cells=cells)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    placement = data.oMf[robot.model.getFrameId("ee")]
    return tuple(float(v) for v in developed_view(placement, default_parameters()["pipe_radius"]))


def _template(parameters: dict[str, Any]) -> np.ndarray:
    """:func:`home_coordinates` with z scaled to this robot's arm (L3 + L4) and h to its
    probe holder (L7)."""
    defaults = default_parameters()

    def length(name: str) -> float:
        return float(parameters.get(name, defaults[name]))

    x = np.array(home_coordinates(int(parameters.get("cells", defaults["cells"]))))
    x[1] *= (length("L3") + length("L4")) / (float(defaults["L3"]) + float(defaults["L4"]))
    x[2] *= length("L7") / float(defaults["L7"])
    return x


def _residuals(controller, q, target, weights, margins):
    """Task residuals (5,) then the clearance hinges (pairs,) at q."""
    x = controller.task_coordinates(q)
    error = -controller.tasks[0].error(target, x)  # alpha wrapped
    error[0] = wrap_l(error[0], controller.radius)  # l the short way round
    distances = controller.safety_layer.distances()  # the kinematics of task_coordinates
    return np.concatenate([weights * error, 10.0 * np.maximum(margins - distances, 0.0)])


def _solve(controller, q0, target, margins):
    weights = np.array([1.0, 1.0, 1.0, 0.1, 0.1])
    lower, upper = controller.lower, controller.upper
    q = np.clip(q0, lower, upper)
    r = _residuals(controller, q, target, weights, margins)
    damping = 1e-3
    for _ in range(_ITERATIONS):
        jac = np.empty((r.size, q.size))
        for i in range(q.size):
            dq = np.zeros(q.size)
            dq[i] = 1e-6
            jac[:, i] = (_residuals(controller, np.clip(q + dq, lower, upper), target, weights,
                                    margins) - r) / 1e-6  # fmt: skip
        step = np.linalg.solve(jac.T @ jac + damping * np.eye(q.size), -jac.T @ r)
        trial = np.clip(q + step, lower, upper)
        r_trial = _residuals(controller, trial, target, weights, margins)
        if r_trial @ r_trial < r @ r:
            q, r, damping = trial, r_trial, max(damping / 3.0, 1e-9)
            if r @ r < 1e-16:
                break
        else:
            damping *= 4.0
            if damping > 1e6:
                break
    return q


def computed_start(
    controller: JogController, parameters: dict[str, Any], source: str = "start"
) -> np.ndarray:
    """A start for a robot that is not the default one (module doc), checked in 3D; a
    ScenarioError when none is found."""
    layer = controller.safety_layer
    if layer is None:
        raise ScenarioError(f"{source}: a computed start needs the 3D safety layer")
    margins = layer.allowances() + START_MARGIN
    home = controller.model.referenceConfigurations["home"].copy()
    base = _template(parameters)
    turns = [0.0, 0.25, -0.25, 0.5, 0.125, -0.125, 0.375, -0.375]
    best, best_depth = None, -math.inf
    for turn in turns:
        target = base.copy()
        target[0] += turn * 2.0 * math.pi * controller.radius
        q0 = home.copy()
        q0[0] += turn * 2.0 * math.pi
        try:
            q = _solve(controller, q0, target, margins)
            pin.framesForwardKinematics(controller.model, controller.data, q)
            depth = float(np.min(layer.distances() - layer.allowances()))
        except (SingularityError, RobinError):
            continue
        if depth >= 0.0:
            return q
        if depth > best_depth:
            best, best_depth = q, depth
    if best is None:
        raise ScenarioError(f"{source}: no start configuration found for this robot")
    check_start(controller, best, source, COMPUTED_HINT)
    return best


def start_for(
    controller: JogController,
    parameters: dict[str, Any],
    start: str | Sequence[float] | np.ndarray,
    source: str = "start",
    variant: str = "full",
) -> np.ndarray:
    """The start configuration (n,) [rad] of a scenario: ``start`` given (checked), or
    ``"home"``: the SRDF's for the default robot and for the alternative chain (``variant``
    ``"alternative"``: its joint angles on whatever ``robot.base`` it is mounted), computed
    otherwise; every start checked in 3D (:func:`check_start`, its hint telling what to
    change)."""
    computes = (
        variant != "alternative"
        and controller.safety_layer is not None
        and not is_default_robot(parameters)
    )
    if not isinstance(start, str):
        q = np.asarray(start, dtype=float)
        hint = GIVEN_HINT if computes else GIVEN_HOME_HINT
    elif computes:
        return computed_start(controller, parameters, source)
    else:
        q = controller.model.referenceConfigurations["home"].copy()
        hint = MOUNTED_HINT if variant == "alternative" else HOME_HINT
    check_start(controller, q, source, hint)
    return q
