"""The JOG controller's constants and its checked settings: the ranges a setting must be
in when it is set (:mod:`robin_pin.checks`), the joint metric of the weighted inverse, and
the arrays and statuses that the compiled step (:mod:`robin_pin.core`) and the general path
share."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, NoReturn

import numpy as np
import pinocchio as pin

from robin_pin.checks import (
    WEIGHT,
    Range,
    real,
)
from robin_pin.core import core
from robin_pin.exceptions import ConfigurationError, ParameterError
from robin_pin.kinematics import (
    as_vector,
)

#: |tilt| [rad] beyond which the task frame's heading alpha is flagged as ill-defined (its
#: axis is within 10 deg of the surface normal; at 90 deg alpha is undefined).
TILT_SINGULAR = math.radians(80.0)
#: Joint weight of the rail (joint_1 of a robot with the rail ring dh_0) in the weighted
#: least-norm inverse (the other joints weigh 1): the rail does the circumferential work.
RAIL_WEIGHT = 1e-3
#: Share of the velocity limits the solver plans with; the rest is room for the corrector.
VELOCITY_HEADROOM = 0.999
#: Most Newton corrections of one step (see JogController._correct).
CORRECTOR_ITERATIONS: int = core.CORRECTOR_ITERATIONS  # defined in src/robin_core
#: Tolerance [rad] on a configuration given slightly outside its joint limits.
LIMIT_TOLERANCE: float = core.LIMIT_TOLERANCE
#: Range of the bounds of ``task_limits`` (a task coordinate is a length or an angle).
TASK_LIMIT = Range(-1e3, 1e3, "m or rad")
#: Largest task command [m/s, rad/s] the solver is given: a larger one is scaled down to it,
#: direction kept (it is far beyond every velocity limit anyway), so J^+ xdot cannot overflow.
COMMAND_LIMIT: float = core.COMMAND_LIMIT


def _joint_metric(model: pin.Model, joint_weights: Sequence[float] | None) -> np.ndarray:
    """The inverse joint weights (nv,) of the weighted least-norm inverse: 1 / ``joint_weights``,
    or by default 1 for every joint but the rail (:data:`RAIL_WEIGHT`)."""
    if joint_weights is None:
        metric = np.ones(model.nv)
        if model.existFrame("dh_0") and model.existJointName("joint_1") and model.nv >= 7:
            metric[model.joints[model.getJointId("joint_1")].idx_v] = 1.0 / RAIL_WEIGHT
        return metric
    if isinstance(joint_weights, str) or not isinstance(joint_weights, Sequence | np.ndarray):
        raise ParameterError(f"joint_weights must be {model.nv} numbers, got {joint_weights!r}")
    weights = np.array([real("joint_weights", w, within=WEIGHT) for w in joint_weights])
    if weights.shape != (model.nv,):
        raise ParameterError(f"joint_weights must have {model.nv} values, got {weights.size}")
    return 1.0 / weights


class _Real:
    """A float setting of the controller, checked against its range whenever it is set."""

    def __init__(self, within: Range | None = None) -> None:
        self.within = within

    def __set_name__(self, owner: type, name: str) -> None:
        self.name, self.slot = name, "_" + name

    def __get__(self, controller: object, owner: type | None = None) -> float:
        return getattr(controller, self.slot)

    def __set__(self, controller: object, value: object) -> None:
        setattr(controller, self.slot, real(self.name, value, within=self.within))
        controller.__dict__["_gains"] = None  # the compiled step's gains, made again


class _Switch(_Real):
    """A bool setting of the controller, checked whenever it is set."""

    def __get__(self, controller: object, owner: type | None = None) -> bool:
        return getattr(controller, self.slot)

    def __set__(self, controller: object, value: object) -> None:
        if not isinstance(value, bool | np.bool_):
            raise ParameterError(f"{self.name} must be True or False, got {value!r}")
        setattr(controller, self.slot, bool(value))
        controller.__dict__["_gains"] = None


#: The settings of a controller that may change after construction (the _Real properties).
_SETTINGS = (
    "null_space_gain", "feedback_gain", "damping_threshold", "max_damping", "joint_limit_gain",
    "optimize", "corrector",
)  # fmt: skip


def _non_finite(q: np.ndarray, qdot: np.ndarray) -> NoReturn:
    """The error of a step whose result is not finite (nothing was changed)."""
    raise ConfigurationError(
        f"the step gave a non-finite joint command (q = {q.tolist()}, qdot = {qdot.tolist()}); "
        "nothing was changed"
    )


def _overflow(xdot: np.ndarray, error: np.ndarray) -> None:
    """The error of a command xdot + K e that overflows."""
    raise ConfigurationError(
        f"the command xdot + K e overflows: xdot = {xdot.tolist()}, e = {error.tolist()} (the "
        "held or target coordinates minus the state: a target far off?)"
    )


def _kernel_vector(values: object, size: int, name: str) -> np.ndarray:
    """``values`` as a C-contiguous, writeable float array (size,), copied when it is not
    (numba would compile the kernels anew for read-only or strided arrays)."""
    array = as_vector(values, size, name)
    return array if array.flags.carray else array.copy()


#: Reference / previous / last-configuration argument of the compiled kernels: "none".
_NONE = np.zeros(0)
_FLOAT = np.dtype(np.float64)
#: Status codes of the compiled step beyond those of the developed view (1, 2); its 7 (a
#: result not finite) sends the step to the general path, which raises the error.
_OVERFLOW, _POINT_ON_AXIS, _BAD_INPUT, _CLIPPED = 3, 4, 5, 6
#: Rows of JogController._joints: position limits, velocity limits with and without the
#: headroom, middle and squared half range of each joint, largest jump of a continued run.
#: last row: the inverse joint weights of the weighted least-norm inverse (``metric``).
_LOWER, _UPPER, _VMAX, _VLIMIT, _MIDDLE, _HALF_RANGE2, _JUMP, _METRIC = range(8)

#: The compiled step (src/robin_core/jog.cpp): whether q continues the last step, the input
#: checks (status, q clipped, new start), the plan of a developed-view stack (eq. 11, 19-30)
#: and one Newton correction of it.
_continues, _check_inputs = core._continues, core._check_inputs
_developed_view_step, _developed_view_correction = (
    core._developed_view_step,
    core._developed_view_correction,
)


class _Saved(NamedTuple):
    """The state of a :class:`JogController` that a step changes (see ``_save``)."""

    kept: tuple[np.ndarray, ...]
    reference: np.ndarray | list[np.ndarray] | None
    previous: np.ndarray | list[np.ndarray] | None
    last_q: np.ndarray | None
    last_qdot: np.ndarray | None
    last_x: np.ndarray | None
    jogged: np.ndarray
    safety: tuple[np.ndarray, ...] | None


class _Solution(NamedTuple):
    """What :func:`robin_pin.solver.solve` found (the inverse is reused by the corrector),
    and the shrink factor of a too large command."""

    qdot: np.ndarray
    q_next: np.ndarray
    limited: np.ndarray
    free: np.ndarray
    inverse: np.ndarray
    sigma_min: float
    damping: float
    scale: float
    beta: float
    promised: np.ndarray
    reach: float
    movable: bool
    any_limited: bool
    shrink: float
