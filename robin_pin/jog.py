"""The JOG controller: developed-view task, null-space objective, damping and limits.

One step (report eq. 11, footnote 2)::

    qdot = J^+ (xdot + K e) + (I - J^+ J) k0 dw/dq,      q_next = q + qdot dt

with J the stacked task Jacobian, J^+ = J^T (J J^T + lambda^2 I)^-1 its damped
pseudo-inverse (lambda = 0 away from singularities, so J^+ is the report's Penrose inverse),
e the error of the coordinates that are not being jogged (they are held where they were),
joints that would cross a position limit stopped at it and the rest re-solved, and, for the
joint velocity limits, the null-space part scaled down first and the task part (direction
kept) only when it alone is too fast. Newton corrections at the next configuration make the
task move as commanded to third order in the step.

How a step runs (issue 5, issue 13): one Pinocchio pass (``computeJointJacobians`` +
``updateFramePlacements``), then, for stacks of :class:`DevelopedViewTask` (the default and
the conventional controller), one call of the compiled core (:mod:`robin_pin.core`, C++:
``src/robin_core/jog.cpp``) that reads ``data.J`` and ``data.oMf`` in place and does the
rest: input checks, developed view and its Jacobian, objective gradient, damped solve with
the limits; each Newton correction is a forward-kinematics pass and another call. Other
tasks (e.g. :class:`MovingFrameTask`) take the Python path (``task.evaluate`` ...) into the
same compiled solver. Both paths give the same steps (to 1e-12 for the 13-DoF JOG:
``tests/test_compiled.py``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, NoReturn, Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from robin_pin.bodies import PROBE_LINK
from robin_pin.checks import (
    DAMPING,
    FEEDBACK,
    GAIN,
    PERIOD,
    THRESHOLD,
    WEIGHT,
    Range,
    real,
)
from robin_pin.core import core
from robin_pin.developed_view import (
    COORDINATES,
    check_radius,
    point_coordinates,
)
from robin_pin.exceptions import ConfigurationError, ParameterError
from robin_pin.kinematics import (
    LWA,
    as_vector,
    check_vector,
    frame_id,
    lwa_jacobians,
    placement_table,
    support_mask,
)
from robin_pin.model import EXTREMAL_FRAMES, extremal_frames, loaded_pipe_radius
from robin_pin.objective import Objective, ObjectiveTerms
from robin_pin.plant import Inlet
from robin_pin.safety import SafetyLayer, SafetySettings
from robin_pin.safety_report import GroupClearance, SafetyReport
from robin_pin.scene import Box, Cylinder
from robin_pin.solver import NO_GRADIENT, correction, solve
from robin_pin.tasks import (
    DevelopedViewTask,
    MovingFrameTask,
    Task,
    developed_view_arrays,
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
CORRECTOR_ITERATIONS = 3
#: Tolerance [rad] on a configuration given slightly outside its joint limits.
LIMIT_TOLERANCE = 1e-9
#: Range of the bounds of ``task_limits`` (a task coordinate is a length or an angle).
TASK_LIMIT = Range(-1e3, 1e3, "m or rad")
#: Largest task command [m/s, rad/s] the solver is given: a larger one is scaled down to it,
#: direction kept (it is far beyond every velocity limit anyway), so J^+ xdot cannot overflow.
COMMAND_LIMIT = 1e6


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


@dataclass(frozen=True)
class GuardReport:
    """What a :class:`Guard` found for one step: ``scale`` in [0, 1] applied to the whole
    joint velocity (1 = free, 0 = halted), the smallest ``clearance`` [m] and the ``closest``
    pair (e.g. ``"cell_6 - inlet_1"``) to tell the operator."""

    scale: float
    clearance: float
    closest: str


class Guard(Protocol):
    """A safety check of the planned motion from ``q`` to ``q_next`` (e.g. exact 3D
    distances, :class:`robin_pin.clearance.ClearanceGuard`)."""

    def check(self, q: np.ndarray, q_next: np.ndarray) -> GuardReport:
        """The scale to apply to the step and what limited it."""


class JogStep(NamedTuple):
    """Result of :meth:`JogController.step`.

    ``q`` (n,) next configuration [rad]; ``qdot`` (n,) = (q - q_input) / dt, the joint
    velocities [rad/s] that take the robot there; ``x`` task states at the input
    configuration (the coordinates for developed-view tasks, l unwrapped); ``error`` (m,)
    reference minus state of the held (or tracked) coordinates; ``sigma_min`` smallest
    singular value of the task Jacobian; ``damping`` lambda used (0 = the plain
    pseudo-inverse); ``velocity_scale`` <= 1, the factor applied to the task motion to
    respect the velocity limits (1 = as commanded); ``null_space_scale`` in [0, 1], the
    share of the null-space motion kept within the velocity limits (the task has
    priority); ``limited_joints`` joints stopped at a position limit; ``frame_degenerate``
    a moving frame F_f was undefined (eq. 9); ``guard`` the :class:`GuardReport` of the
    controller's guard (None without one).
    """

    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    error: np.ndarray
    sigma_min: float
    damping: float
    velocity_scale: float
    null_space_scale: float
    limited_joints: tuple[str, ...]
    frame_degenerate: bool = False
    guard: GuardReport | None = None
    safety: SafetyReport | None = None

    @property
    def guarded(self) -> bool:
        """The guard slowed or halted this step."""
        return self.guard is not None and self.guard.scale < 1.0

    @property
    def damped(self) -> bool:
        return self.damping > 0.0

    @property
    def velocity_limited(self) -> bool:
        return self.velocity_scale < 1.0

    @property
    def position_limited(self) -> bool:
        return bool(self.limited_joints)

    @property
    def acceleration_limited(self) -> bool:
        """A joint acceleration limit shortened the step (the 3D safety layer's)."""
        return self.safety is not None and self.safety.acceleration_limited

    @property
    def limited(self) -> bool:
        """A velocity, position or acceleration limit acted on the step."""
        return self.velocity_limited or self.position_limited or self.acceleration_limited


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


class JogController:
    """Developed-view JOG of ``frame`` with null-space optimisation of w(q) (eq. 11, 30).

    ``robot``: a ``pin.RobotWrapper`` or ``pin.Model`` (any robot; the pipe axis is z_0).
    ``pipe_radius`` R [m]; ``obstacles``: :class:`robin_pin.plant.Inlet` (circle or exact envelope);
    ``h_star`` h* [m];
    ``tasks``: stacked tasks (default: l, z, h, alpha of ``frame``); ``points``: frames of
    the extremal points (default :data:`EXTREMAL_FRAMES` for ROBIN); ``height_weights`` k2_i,
    ``obstacle_weights`` k1_i, ``margin`` [m] (see :class:`Objective`); ``null_space_gain``
    k0; ``feedback_gain`` K [1/s] on held coordinates; ``damping_threshold`` [-] below which
    the smallest singular value triggers damping up to ``max_damping``; ``locked_joints``
    never move; ``optimize`` switches the null-space term; ``corrector`` adds Newton
    corrections at the next configuration (one forward-kinematics pass each, at most
    :data:`CORRECTOR_ITERATIONS`) so that the task moves as commanded up to O(|qdot dt|^3)
    (a pure null-space step then leaves the task coordinates still to ~1e-11 instead of
    O(|qdot dt|^2));
    ``joint_limit_gain`` k_q adds the joint-centring term -1/2 k_q sum ((q_i - m_i) / h_i)^2
    (m_i, h_i the middle and half range of joint i) to w in the null space (0: off, as in the
    report; useful for long paths that would park a joint on its limit); ``guard`` checks
    each planned step and may slow or halt it (:class:`Guard`).

    Beyond the report (issue 11): ``safety`` the 3D safety layer's settings
    (:class:`robin_pin.safety.SafetySettings`, on by default; None switches it off), which
    keeps every body of the robot out of the pipe, the inlets (each obstacle stands for an
    inlet of its ``height``) and the ``scene`` obstacles (:mod:`robin_pin.scene`) and limits
    the joint accelerations; ``joint_weights`` (n,) of the weighted least-norm task inverse
    (default: 1, the rail :data:`RAIL_WEIGHT`, so that the rail does the circumferential
    work); ``link_heights`` the w4 term of the links' heights in w (False: the report's w);
    ``task_limits`` {label: (lower, upper)} bounds of task coordinates (e.g. ``{"ee.z": (0.1,
    0.8)}``): a command that would take a coordinate past its bound is stopped there and the
    step says so (:attr:`robin_pin.safety_report.SafetyReport.task_limited`). The default
    task is l, z, h, alpha and tilt of ``frame``; ``step`` takes the report's four-entry
    command too (tilt held).

    Issue 12: every setting is checked against its range (``docs/ranges.md``). The
    controller builds on its own copy of ``robot``'s model (and collision model): joint
    limits, frames and geometry are taken at construction, and later changes to the
    caller's ``robot.model`` do not reach it (:attr:`model` is the copy). ``copy.deepcopy``
    and ``pickle`` give a controller that steps exactly like this one (its settings and held
    state included; the guard is copied or pickled with it). A step that raises leaves the
    controller as it was. One controller is not for concurrent use from several threads
    (make one per thread); :func:`robin_pin.load` is.
    """

    # the settings a user may change between steps, checked as in the constructor
    null_space_gain = _Real(GAIN)
    feedback_gain = _Real(FEEDBACK)
    damping_threshold = _Real(THRESHOLD)
    max_damping = _Real(DAMPING)
    joint_limit_gain = _Real(GAIN)
    optimize = _Switch()
    corrector = _Switch()
    #: the compiled step's gains (core.PlanGains); None: made again at the next step
    _gains: Any = None

    def __init__(
        self,
        robot: pin.RobotWrapper | pin.Model,
        pipe_radius: float,
        obstacles: Sequence[Inlet] = (),
        h_star: float = 0.08,
        *,
        frame: str = "ee",
        tasks: Sequence[Task] | None = None,
        points: Sequence[str] | None = None,
        height_weights: float | Sequence[float] = 1.0,
        obstacle_weights: float | Sequence[float] = 1.0,
        margin: float = 0.02,
        null_space_gain: float = 1.0,
        feedback_gain: float = 10.0,
        damping_threshold: float = 0.01,
        max_damping: float = 0.05,
        locked_joints: Sequence[str] = (),
        optimize: bool = True,
        corrector: bool = True,
        joint_limit_gain: float = 0.0,
        guard: Guard | None = None,
        scene: Sequence[Box | Cylinder] = (),
        safety: SafetySettings | None = SafetySettings(),  # noqa: B008 - frozen
        joint_weights: Sequence[float] | None = None,
        link_heights: bool = True,
        task_limits: dict[str, tuple[float, float]] | None = None,
    ) -> None:
        # the constructor's arguments, for copies and pickles (__reduce__)
        self._arguments = {k: v for k, v in locals().items() if k not in ("self", "robot")}
        model = robot.model if isinstance(robot, pin.RobotWrapper) else robot
        if not isinstance(model, pin.Model):
            raise ParameterError(f"robot must be a pin.RobotWrapper or pin.Model, got {robot!r}")
        built_for = loaded_pipe_radius(robot)  # robin_pin.load records it
        # the controller works on its own copy: later changes to the caller's model (frames,
        # limits) do not reach it
        model = pin.Model(model)
        collision = getattr(robot, "collision_model", None)
        collision = collision.clone() if isinstance(collision, pin.GeometryModel) else None
        self._owned = _Owned(model, collision, isinstance(robot, pin.RobotWrapper))
        robot = self._owned.robot()
        if model.nq != model.nv:
            raise ParameterError(
                f"the JOG integrates q + qdot dt and needs nq == nv; model {model.name!r} has "
                f"nq = {model.nq}, nv = {model.nv} (continuous joints: use revolute)"
            )
        self.model = model
        self.data = model.createData()
        self.radius = check_radius(pipe_radius)
        if built_for is not None and not math.isclose(built_for, self.radius, rel_tol=1e-12):
            raise ParameterError(
                f"pipe_radius = {self.radius!r} m, but the robot was loaded for pipe_radius = "
                f"{built_for!r} m"
            )
        for name, names in (("points", points), ("locked_joints", locked_joints)):
            if isinstance(names, str):
                raise ParameterError(f"{name} must be a sequence of names, got {names!r}")
        if tasks is not None and (isinstance(tasks, str) or not isinstance(tasks, Sequence)):
            raise ParameterError(f"tasks must be a sequence of Task objects, got {tasks!r}")
        self.tasks: tuple[Task, ...] = tuple(
            tasks if tasks is not None else [DevelopedViewTask(frame, self.radius)]
        )
        if not self.tasks:
            raise ParameterError("tasks must not be empty")
        for task in self.tasks:
            if not all(hasattr(task, a) for a in ("frames", "labels", "evaluate", "measure")):
                raise ParameterError(
                    f"tasks must be Task objects (see robin_pin.tasks), got {task!r}"
                )
        if points is None:
            points = extremal_frames(model.nq) if model.existFrame("dh_4") else ()
        self.points = tuple(points)
        self._point_ids = [frame_id(model, name) for name in self.points]
        self._objective = Objective(
            self.radius,
            obstacles,
            h_star,
            n_points=max(len(self.points), 1),
            height_weights=height_weights,
            obstacle_weights=obstacle_weights,
            margin=margin,
            link_heights=link_heights,
        )
        self._safety: SafetyLayer | None = None
        if safety is not None:
            if not isinstance(robot, pin.RobotWrapper):
                raise ParameterError(
                    "the 3D safety layer needs the robot's collision bodies: pass a "
                    "pin.RobotWrapper with a collision model (robin_pin.load), or safety=None"
                )
            self._safety = SafetyLayer(
                robot, model, self.data, self.radius, self._objective.obstacles, scene, safety
            )
        elif scene:
            raise ParameterError("scene obstacles need the 3D safety layer (safety=None given)")
        self.optimize, self.corrector = optimize, corrector
        self.null_space_gain, self.feedback_gain = null_space_gain, feedback_gain
        self.damping_threshold, self.max_damping = damping_threshold, max_damping
        self.joint_limit_gain = joint_limit_gain
        self.guard = guard
        joint_names = list(model.names)[1:]
        self.joint_names = tuple(joint_names)
        self._locked = np.zeros(model.nv, dtype=bool)
        if isinstance(locked_joints, str) or not isinstance(locked_joints, Sequence):
            raise ParameterError(
                f"locked_joints must be a sequence of names, got {locked_joints!r}"
            )
        for name in locked_joints:
            if name not in joint_names:
                raise ParameterError(f"unknown joint {name!r}; joints: {', '.join(joint_names)}")
            self._locked[model.joints[model.getJointId(name)].idx_v] = True
        self._frames = tuple(dict.fromkeys(f for task in self.tasks for f in task.frames))
        self._frame_ids = [frame_id(model, name) for name in self._frames]
        self._task_index = [tuple(self._frames.index(f) for f in t.frames) for t in self.tasks]
        # data.oMf[i], its translation and rotation are views that follow every kinematics
        # pass; the step reads the task frames, then the points
        self._placements = [self.data.oMf[i] for i in self._frame_ids]
        read = self._frame_ids + self._point_ids
        self._read = [self.data.oMf[i] for i in read]
        live = placement_table(self.data)  # None: copy the placements one by one
        self._copied = live is None
        self._table = np.zeros((len(read), 12)) if live is None else live
        self._rows = np.array(range(len(read)) if self._copied else read, dtype=int)
        self._support = support_mask(model, read)
        self._first_point = len(self._frame_ids)  # the points' first row in _rows
        self._stack = developed_view_arrays(self.tasks, self._frames)
        self.labels = tuple(label for task in self.tasks for label in task.labels)
        self.dim = len(self.labels)
        self._task_limits = self._checked_limits({} if task_limits is None else task_limits)
        self._report_form = len(self.tasks) == 1 and self.labels[-1].endswith(".tilt")
        tilts = [k for k, label in enumerate(self.labels) if label.endswith(".tilt")]
        self._tilt = tilts[0] if tilts else None
        #: the heights h of the task: stopped when the probe face reaches the surface
        self._heights = tuple(x for x in self.labels if x[-2:] == ".h")
        self._on_surface = f"{PROBE_LINK} - pipe "  # the reason of a step stopped there
        self._bounds = np.cumsum([len(task.labels) for task in self.tasks])[:-1]
        lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        velocity = model.velocityLimit.copy()
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ParameterError(f"model {model.name!r} has non-finite joint position limits")
        if not np.all(velocity > 0) or not np.all(np.isfinite(velocity)):
            raise ParameterError(f"model {model.name!r} needs finite, positive velocity limits")
        # the joint data of the compiled kernels, rows _LOWER ... _JUMP (farther than two
        # steps at the velocity limits from the last output: a new start)
        self._joints = np.array(
            [
                lower,
                upper,
                velocity * VELOCITY_HEADROOM,
                velocity,
                0.5 * (upper + lower),
                (0.5 * (upper - lower)) ** 2,
                2.0 * velocity,
                _joint_metric(model, joint_weights),
            ]
        )
        self._joints.flags.writeable = False
        self._limits = self._joints[[_LOWER, _UPPER, _VMAX]]
        self._vlimit = self._joints[_VLIMIT]
        self._degenerable = tuple(t for t in self.tasks if hasattr(t, "degenerate"))
        self._q_shape, self._x_shape = (model.nq,), (self.dim,)
        m, n = self.dim, model.nv
        # what the compiled step keeps between steps (the held reference, the last state and
        # the jogged coordinates) and writes in place for the step and its corrector (the
        # Jacobian, the limited and free joints, the inverse, the promised task motion, qdot)
        self._kept = (np.zeros(m), np.zeros(m), np.zeros(m, dtype=bool))
        work = (np.zeros((m, n)), np.zeros(n, bool), np.zeros(n, bool), np.zeros((m, m)))
        self._work = (*work, np.zeros(m), np.zeros(n))
        self._static_step: tuple = ()
        self._static_correction: tuple = ()
        if self._stack is not None:
            # the arguments of the compiled kernels that stay the same objects from step to
            # step (data.J and the placement table are views that follow each kinematics pass)
            frames = (self._table, self._rows, *self._stack)
            self._static_step = (
                *self._kept, self.data.J, self._support, *frames, self._first_point,
                *self._objective.kernel_arguments, self._joints, self._locked, *self._work,
            )  # fmt: skip
            self._static_correction = (*frames, self._joints)
        self.reset()
        # the whole step in one compiled call (src/robin_core/step.cpp) for a developed-view
        # stack without a guard or task limits; it holds its own model and data, and reads
        # and writes the kept arrays and the safety layer's arrays in place
        self._core: Any = None
        if self._stack is not None:
            self._core = self._compiled_step(read)
        # what a copy is built from: the controller's own copies of the arguments, not the
        # caller's objects (which the caller may change later)
        self._arguments.update(
            obstacles=self._objective.obstacles,
            tasks=self.tasks,
            points=self.points,
            height_weights=self._objective.height_weights.copy(),
            obstacle_weights=self._objective.obstacle_weights.copy(),
            locked_joints=tuple(locked_joints),
            scene=tuple(scene),
            joint_weights=None if joint_weights is None else tuple(map(float, joint_weights)),
            task_limits=None if task_limits is None else dict(task_limits),
        )

    def _compiled_step(self, read: list[int]) -> Any:
        """The compiled step of this controller's developed-view stack (one call a step)."""
        assert self._stack is not None  # a developed-view stack
        slots, kinds, radii = self._stack
        radius, h_star, k2, table, weight, report_form, link_scale = (
            self._objective.kernel_arguments
        )
        setup = core.PlanSetup(
            slots, kinds, radii, self._first_point, self._support, radius, h_star, k2, table,
            weight, bool(report_form), link_scale, self._joints, self._locked,
        )  # fmt: skip
        compiled = core.JogCore(
            self.model.saveToString(), read, self._frame_ids, setup, *self._kept
        )
        if self._safety is not None:
            compiled.set_safety(*self._safety.core_arguments())
        return compiled

    @property
    def guard(self) -> Guard | None:
        """The :class:`Guard` that checks each planned step (None: no guard); checked when
        set."""
        return self._guard

    @guard.setter
    def guard(self, guard: Guard | None) -> None:
        if guard is not None and not callable(getattr(guard, "check", None)):
            raise ParameterError(f"guard must have a check(q, q_next) method, got {guard!r}")
        self._guard = guard

    @property
    def objective_function(self) -> Objective:
        """w(q) of eq. (30) with this controller's points and obstacles (fixed at
        construction: make a new controller for other obstacles)."""
        return self._objective

    @property
    def safety_layer(self) -> SafetyLayer | None:
        """The 3D safety layer (:mod:`robin_pin.safety`), None when it is off."""
        return self._safety

    @property
    def joint_metric(self) -> np.ndarray:
        """The inverse joint weights (n,) of the weighted least-norm inverse (read-only)."""
        return self._joints[_METRIC]

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits (n,) [rad], the model's (read-only)."""
        return self._joints[_LOWER]

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits (n,) [rad], the model's (read-only)."""
        return self._joints[_UPPER]

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits (n,) [rad/s], the model's (read-only)."""
        return self._joints[_VLIMIT]

    # -- copies --------------------------------------------------------------------------
    def __reduce__(self) -> tuple:
        """Copies and pickles are built anew from the controller's own model and its current
        settings, then given its state: they step exactly like the original."""
        arguments = {
            **self._arguments,
            **{name: getattr(self, name) for name in _SETTINGS},
            "guard": self.guard,
        }
        state = self._save()
        in_kept = (self._reference is self._kept[0], self._jogged is self._kept[2])
        return (_rebuild, (self._owned, arguments, state, in_kept))

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the held references: the next step holds the coordinates where they are."""
        # the kept arrays (dim,) for developed-view stacks, lists of task states otherwise
        self._reference: np.ndarray | list[np.ndarray] | None = None
        self._previous: np.ndarray | list[np.ndarray] | None = None
        self._last_q: np.ndarray | None = None
        self._last_qdot: np.ndarray | None = None
        self._last_x: np.ndarray | None = None
        self._jogged = self._kept[2]
        self._jogged[:] = False

    # -- kinematics ----------------------------------------------------------------------
    def _check_q(self, values: object) -> np.ndarray:
        q = check_vector(values, self.model.nq, "q")
        below, above = q < self.lower, q > self.upper
        if below.any() or above.any():
            outside = np.flatnonzero(
                (q < self.lower - LIMIT_TOLERANCE) | (q > self.upper + LIMIT_TOLERANCE)
            )
            if outside.size:
                i = outside[0]
                raise ConfigurationError(
                    f"q[{i}] = {float(q[i])!r} ({self.joint_names[i]}) is outside its limits "
                    f"[{float(self.lower[i])!r}, {float(self.upper[i])!r}]"
                )
            q = np.minimum(np.maximum(q, self.lower), self.upper)  # within LIMIT_TOLERANCE
        return q

    def _kinematics(self, q: np.ndarray) -> None:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _task_frames(self, jacobians: bool = True) -> tuple[list, list]:
        """Placements (and LWA frame Jacobians) of the task frames, in :attr:`_frames` order."""
        model, data = self.model, self.data
        placements = self._placements  # live views into data.oMf
        if not jacobians:
            return placements, []
        return placements, [pin.getFrameJacobian(model, data, i, LWA) for i in self._frame_ids]

    def _point_data(self) -> tuple[np.ndarray, np.ndarray]:
        """Origins (P, 3) and linear Jacobians (P, 3, n) of the points, after _kinematics."""
        table, rows = self._placement_table()
        origins = table[rows[self._first_point :], 9:]
        support = self._support[self._first_point :]
        return origins, lwa_jacobians(self.data.J, support, origins)[:, :3]

    def _placement_table(self) -> tuple[np.ndarray, np.ndarray]:
        """The placements (K, 12) [rotation column-major, translation] and the rows (F + P,)
        of the task frames then the points in it: data.oMf read in place where Pinocchio's
        layout allows (:func:`robin_pin.kinematics.placement_table`), else copied now."""
        if self._copied:
            for row, m in zip(self._table, self._read, strict=True):
                row[:9], row[9:] = m.rotation.ravel(order="F"), m.translation
        return self._table, self._rows

    def _measure(self, placements, previous) -> list[np.ndarray]:
        return [
            task.measure([placements[k] for k in index], prev)
            for task, index, prev in zip(self.tasks, self._task_index, previous, strict=True)
        ]

    def _evaluate(self, previous) -> tuple[list[np.ndarray], np.ndarray]:
        placements, jacobians = self._task_frames()
        states, rows = [], []
        for task, index, prev in zip(self.tasks, self._task_index, previous, strict=True):
            state, jac = task.evaluate(
                [placements[k] for k in index], [jacobians[k] for k in index], prev
            )
            states.append(state)
            rows.append(jac)
        return states, rows[0] if len(rows) == 1 else np.vstack(rows)

    def _split(self, stacked: np.ndarray) -> list[np.ndarray]:
        return [stacked] if len(self.tasks) == 1 else np.split(stacked, self._bounds)

    def task_coordinates(self, q: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        """The stacked task states at ``q``, as :attr:`JogStep.x` (the coordinates (dim,)
        for developed-view tasks; [O, x_6] (6,) for a MovingFrameTask); l in (-pi R, pi R],
        or unwrapped to within pi R of ``previous`` (the states at an earlier instant, same
        shape) when given."""
        pin.framesForwardKinematics(self.model, self.data, self._check_q(q))
        placements = self._task_frames(False)[0]
        states = self._measure(placements, [None] * len(self.tasks))
        if previous is None:
            return np.concatenate(states)
        sizes = np.cumsum([state.size for state in states])
        split = np.split(check_vector(previous, int(sizes[-1]), "previous"), sizes[:-1])
        return np.concatenate(self._measure(placements, split))

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The stacked task Jacobian at ``q``, shape ``(dim, n)`` (eq. 21 for l, z, h, alpha)."""
        self._kinematics(self._check_q(q))
        return self._evaluate([None] * len(self.tasks))[1]

    # -- objective -----------------------------------------------------------------------
    def objective_terms(self, q: np.ndarray) -> ObjectiveTerms:
        """w(q) and its parts (eq. 23-30) at ``q``."""
        if not self.points:
            raise ParameterError("this controller has no extremal points (points=())")
        pin.framesForwardKinematics(self.model, self.data, self._check_q(q))
        return self.objective_function.terms(self._point_data()[0])

    def objective(self, q: np.ndarray) -> float:
        """w(q) (eq. 30)."""
        return self.objective_terms(q).value

    def objective_gradient(self, q: np.ndarray) -> np.ndarray:
        """dw/dq, shape ``(n,)`` (eq. 24, 26, 28-30)."""
        if not self.points:
            return np.zeros(self.model.nv)
        self._kinematics(self._check_q(q))
        return self.objective_function.gradient(*self._point_data())

    # -- the step ------------------------------------------------------------------------
    def step(
        self, q: np.ndarray, xdot: np.ndarray, dt: float, target: np.ndarray | None = None
    ) -> JogStep:
        """One JOG step from ``q`` with task velocity ``xdot`` (dim,) for ``dt`` [s].

        For the default task ``xdot = [dl, dz, dh, dalpha]`` in [m/s, m/s, m/s, rad/s].
        Coordinates with a zero command are held where they are (error feedback, footnote 2).
        ``q`` may be a measured configuration near the last :attr:`JogStep.q`; one farther
        than two steps at the velocity limits (or a call after :meth:`reset`) is a new
        start, where the coordinates are held as this ``q`` puts them.
        With ``target`` (the stacked task states, as :attr:`JogStep.x`; for developed-view
        tasks the coordinates x_d), every coordinate is fed back to it instead: path
        following, qdot = J^+ (xdot_d + K (x_d - x)) + N dw/dq.

        ``dt`` must be in :data:`robin_pin.checks.PERIOD`. A step that raises (bad input, a
        singular pose, a faulty guard) leaves the controller as it was before it.
        """
        q, xdot, dt = self._inputs(q, xdot, dt)
        if self._core is not None and self._guard is None and self._task_limits is None:
            fast = self._compiled(q, xdot, dt, target)
            if fast is not None:
                return fast
        saved = self._save()
        try:
            result = self._step(q, xdot, dt, target)
        except BaseException:
            self._restore(saved)
            raise
        if not math.isfinite(result.qdot @ result.qdot + result.q @ result.q):
            self._restore(saved)
            _non_finite(result.q, result.qdot)
        return result

    def _inputs(self, q, xdot, dt) -> tuple[np.ndarray, np.ndarray, float]:
        """q (n,), xdot (dim,) as C-contiguous float vectors and dt checked (the common case
        costs three comparisons); a ConfigurationError or ParameterError naming the value."""
        if not (type(q) is np.ndarray and q.dtype is _FLOAT and q.shape == self._q_shape) or (
            not q.flags.carray
        ):
            q = _kernel_vector(q, self.model.nq, "q")
        if (
            not (type(xdot) is np.ndarray and xdot.dtype is _FLOAT and xdot.shape == self._x_shape)
            or not xdot.flags.carray
        ):
            xdot = self.command(xdot, "xdot")
        if not (type(dt) is float and PERIOD.lower <= dt <= PERIOD.upper):  # the common case
            dt = real("dt", dt, within=PERIOD)
        return q, xdot, dt

    def _compiled(self, q, xdot, dt, target) -> JogStep | None:
        """The step in one compiled call (``_core``), or None when it needs the general
        path (a failure that path raises, a q to clip): that path then runs the same step,
        the same arithmetic (to rounding where the 3D layer resolves a damper)."""
        tracking = target is not None
        if tracking:
            target = check_vector(self.command(target, "target"), self.dim, "target")
        gains = self._gains
        if gains is None:  # a setting changed since the last step
            optimize = self.optimize
            gains = self._gains = core.PlanGains(
                self.feedback_gain,
                self.null_space_gain if optimize and self.points else 0.0,
                self.joint_limit_gain if optimize else 0.0,
                self.damping_threshold,
                self.max_damping,
            )
        last_q, last_qdot = self._last_q, self._last_qdot
        n, m = self._q_shape[0], self.dim
        q_next, qdot, x, error = np.empty(n), np.empty(n), np.empty(m), np.empty(m)
        limited = np.empty(n, dtype=bool)
        status, sigma_min, damping, velocity_scale, beta, any_limited, *safe = self._core.step(
            q, xdot, dt, tracking, target if tracking else _NONE, self._reference is not None,
            _NONE if last_q is None else last_q, _NONE if last_qdot is None else last_qdot,
            gains, self.corrector, q_next, qdot, x, error, limited,
        )  # fmt: skip
        if status:
            if status == _NON_FINITE:
                _non_finite(q_next, qdot)
            return None  # the general path raises the error (or clips q)
        self._reference, self._previous = self._kept[:2]
        self._last_q, self._last_qdot = q_next.copy(), qdot.copy()
        safety = None
        if self._safety is not None:
            singular = self._tilt is not None and bool(abs(x[self._tilt]) > TILT_SINGULAR)
            scale, binding, closest, nearest, *clearance, accelerated = safe
            safety = self._safety.report_of(
                scale, binding if scale < 1.0 else -1, closest, nearest,
                GroupClearance(*clearance), accelerated, singular,
            )  # fmt: skip
            if safety.reason.startswith(self._on_surface):  # the probe face on the surface
                safety = safety._replace(task_limited=self._heights)
        degenerate = bool(self._degenerable) and any(t.degenerate for t in self._degenerable)
        limited_joints = (
            tuple(self.joint_names[i] for i in np.flatnonzero(limited)) if any_limited else ()
        )
        return JogStep(
            q_next, qdot, x, error, sigma_min, damping, velocity_scale, beta, limited_joints,
            degenerate, None, safety,
        )  # fmt: skip

    def _save(self) -> _Saved:
        """What a step changes, to undo a step that raised (:meth:`_restore`)."""
        return _Saved(
            tuple(a.copy() for a in self._kept),
            self._reference,
            self._previous,
            self._last_q,
            self._last_qdot,
            self._last_x,
            self._jogged,
            None if self._safety is None else self._safety.save(),
        )

    def _restore(self, saved: _Saved) -> None:
        for array, values in zip(self._kept, saved.kept, strict=True):
            array[:] = values
        self._reference, self._previous = saved.reference, saved.previous
        self._last_q, self._last_qdot, self._last_x = saved.last_q, saved.last_qdot, saved.last_x
        self._jogged = saved.jogged
        if saved.safety is not None:
            assert self._safety is not None  # saved.safety is its state
            self._safety.restore(saved.safety)

    def _step(self, q, xdot, dt, target) -> JogStep:
        plan = self._plan if self._stack is None else self._plan_developed_view
        last = self._last_qdot  # the velocity the robot has, when q continues the last step
        if last is None or not _continues(q, self._last_q, self._joints[_JUMP], dt):
            last = _NONE
        previous_qdot = last
        xdot, task_limited = self._limit_command(xdot, dt)
        was_jogged = self._jogged.copy() if self._safety is not None else None
        q, states, x, error, jac, solution = plan(q, xdot, dt, target)
        safety = None
        if self._safety is not None:  # data holds the kinematics at q
            solution, safety = self._make_safe(q, jac, solution, previous_qdot, dt)
            singular = self._tilt is not None and bool(abs(x[self._tilt]) > TILT_SINGULAR)
            if task_limited or singular:
                safety = safety._replace(
                    task_limited=task_limited + safety.task_limited, heading_singular=singular
                )
        if self._task_limits is not None:
            self._last_x = x + solution.promised
        degenerate = bool(self._degenerable) and any(t.degenerate for t in self._degenerable)
        if self.corrector and solution.movable:  # else every joint is stopped or locked
            q_next, qdot = self._correct(q, jac, states, solution, dt)
        else:
            q_next, qdot = solution.q_next, solution.qdot.copy()
        report = None
        if self.guard is not None:
            report = self.guard.check(q.copy(), q_next.copy())  # the guard cannot edit them
            if (
                not isinstance(report, GuardReport)
                or isinstance(report.scale, bool)
                or not isinstance(report.scale, numbers.Real)
                or not 0.0 <= report.scale <= 1.0
            ):
                raise ParameterError(
                    f"guard {self.guard!r} must return a GuardReport with a scale in [0, 1], "
                    f"got {report!r}"
                )
            if report.scale < 1.0:  # slow down along the same direction (or halt)
                qdot = qdot * report.scale
                q_next = np.minimum(np.maximum(q + qdot * dt, self.lower), self.upper)
        if safety is not None:
            assert self._safety is not None  # safety is its report
            qdot, shortened = self._safety.limit_acceleration(
                qdot, previous_qdot, dt, jac, solution.free, self._vlimit
            )
            if shortened:
                q_next = np.minimum(np.maximum(q + qdot * dt, self.lower), self.upper)
                qdot = (q_next - q) / dt
                safety = safety._replace(acceleration_limited=True)
                # a coordinate released while the joints still brake is held where it comes
                # to rest, not pulled back to where it was released
                self._jogged |= was_jogged
        self._last_q = q_next.copy()
        self._last_qdot = qdot.copy()
        limited = solution.limited
        return JogStep(
            q_next,
            qdot,
            x,
            error,
            solution.sigma_min,
            solution.damping,
            solution.scale * solution.shrink,
            solution.beta,
            tuple(self.joint_names[i] for i in np.flatnonzero(limited))
            if solution.any_limited
            else (),
            degenerate,
            report,
            safety,
        )

    def _checked_limits(self, limits: dict[str, tuple[float, float]]) -> np.ndarray | None:
        """``task_limits`` as bounds (2, dim), or None without any."""
        if not isinstance(limits, dict):
            raise ParameterError(
                f"task_limits must be a dict {{label: (lower, upper)}}, got {limits!r}"
            )
        if not limits:
            return None
        bounds = np.array([[-math.inf] * self.dim, [math.inf] * self.dim])
        for label, pair in limits.items():
            if label not in self.labels:
                raise ParameterError(
                    f"task_limits: unknown coordinate {label!r}; coordinates: "
                    f"{', '.join(self.labels)}"
                )
            if not isinstance(pair, Sequence) or len(pair) != 2:
                raise ParameterError(f"task_limits[{label!r}] must be (lower, upper), got {pair!r}")
            lower, upper = (real(f"task_limits[{label!r}]", v, within=TASK_LIMIT) for v in pair)
            if lower >= upper:
                raise ParameterError(
                    f"task_limits[{label!r}]: lower {lower!r} must be below upper {upper!r}"
                )
            bounds[:, self.labels.index(label)] = lower, upper
        return bounds

    def _limit_command(self, xdot: np.ndarray, dt: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """``xdot`` with the coordinates that would pass a task limit in this step stopped at
        it (from the last step's state and command), and their labels."""
        if self._task_limits is None or self._last_x is None:
            return xdot, ()
        x = self._last_x
        lower, upper = self._task_limits
        low, high = (lower - x) / dt, (upper - x) / dt
        limited = (xdot < np.minimum(low, 0.0)) | (xdot > np.maximum(high, 0.0))
        if not limited.any():
            return xdot, ()
        xdot = np.where(limited, np.clip(xdot, np.minimum(low, 0.0), np.maximum(high, 0.0)), xdot)
        return xdot, tuple(self.labels[i] for i in np.flatnonzero(limited))

    def command(self, values: npt.ArrayLike, name: str = "xdot") -> np.ndarray:
        """A command, target or state (dim,) of this controller as a float vector (a
        ConfigurationError naming ``name`` otherwise); for the default task (l, z, h, alpha,
        tilt) the report's four coordinates are taken too, with tilt rate 0 (a command:
        tilt held) or tilt 0 (a target: the probe flat)."""
        if self._report_form and np.shape(values) == (self.dim - 1,):
            padded = np.zeros(self.dim)
            padded[:-1] = as_vector(values, self.dim - 1, name)
            values = padded
        return _kernel_vector(values, self.dim, name)

    def _make_safe(self, q, jac, solution, previous_qdot, dt):
        """The plan's solution made safe by the 3D layer (:meth:`SafetyLayer.constrain`)."""
        qdot, report = self._safety.constrain(
            q, solution.qdot, previous_qdot, dt, jac, solution.free, self._limits,
        )  # fmt: skip
        if report.reason.startswith(self._on_surface):  # the probe face on the surface
            report = report._replace(task_limited=self._heights)
        if qdot is solution.qdot:
            return solution, report
        step = qdot * dt
        q_next = np.minimum(np.maximum(q + step, self.lower), self.upper)
        safe = solution._replace(
            qdot=qdot, q_next=q_next, promised=jac @ step, reach=float(np.abs(step).max()),
            movable=bool(np.any(step != 0.0)) and solution.movable,
        )  # fmt: skip
        return safe, report

    def _checked(self, q: np.ndarray, xdot: np.ndarray, dt: float) -> np.ndarray:
        """``q`` checked and clipped to the limits (:func:`_check_inputs`), after a
        :meth:`reset` when it is a new start."""
        last = _NONE if self._last_q is None else self._last_q
        status, checked, new_start = _check_inputs(q, xdot, LIMIT_TOLERANCE, last, self._joints, dt)
        if status:  # raise the error that names the bad value
            self._check_q(q)
            check_vector(xdot, self.dim, "xdot")
        if new_start:
            self.reset()  # a new start: hold the coordinates where this q puts them
        return checked

    def _plan_developed_view(self, q, xdot, dt, target):
        """:meth:`_plan` for a stack of developed-view tasks, compiled in one kernel (the
        same arithmetic, input checks included); the states are the kept array (dim,)."""
        tracking = target is not None
        target = (
            check_vector(self.command(target, "target"), self.dim, "target").copy()
            if tracking
            else _NONE
        )
        pin.computeJointJacobians(self.model, self.data, q)  # as _kinematics, inline
        pin.updateFramePlacements(self.model, self.data)
        status, x, error, q_next, *scalars = self._developed_view_kernel(
            q, xdot, dt, tracking, target
        )
        if status == _CLIPPED:  # the kernel asks for q clipped to the limits first
            q = self._checked(q, xdot, dt)
            self._kinematics(q)
            result = self._developed_view_kernel(q, xdot, dt, tracking, target)
            status, x, error, q_next, *scalars = result
        if status:
            self._raise(status, q, xdot, dt, error)
        self._reference, self._previous = self._kept[:2]
        jac, limited, free, inverse, promised, qdot = self._work
        sigma_min, damping, scale, beta, reach, movable, any_limited, shrink = scalars
        solution = _Solution(
            qdot, q_next, limited, free, inverse, sigma_min, damping, scale, beta, promised,
            reach, movable, any_limited, shrink,
        )  # fmt: skip
        return q, self._previous, x, error, jac, solution

    def _raise(
        self, status: int, q: np.ndarray, xdot: np.ndarray, dt: float, error: np.ndarray
    ) -> None:
        """The error of a failed compiled step, naming the bad value."""
        if status == _BAD_INPUT:
            self._checked(q, xdot, dt)
        elif status == _OVERFLOW:
            _overflow(xdot, error)
        elif status == _POINT_ON_AXIS:
            point_coordinates(self._point_data()[0], self.radius)  # names the point
        else:
            self._evaluate([None] * len(self.tasks))  # the SingularityError of a task frame
        raise AssertionError(f"status {status} of the compiled step raised nothing")

    def _developed_view_kernel(self, q, xdot, dt, tracking, target):
        """:func:`_developed_view_step` with this controller's arrays."""
        if self._copied:
            self._placement_table()
        optimize = self._optimize
        return _developed_view_step(
            q, xdot, dt, _NONE if self._last_q is None else self._last_q, tracking, target,
            self._reference is not None, self._feedback_gain,
            self._null_space_gain if optimize and self.points else 0.0,
            self._joint_limit_gain if optimize else 0.0, self._damping_threshold,
            self._max_damping, *self._static_step,
        )  # fmt: skip

    def _plan(self, q, xdot, dt, target):
        """The step up to the corrector for any tasks: their states (list) and stacked
        (x), the error (dim,), the stacked Jacobian (dim, n) and the :class:`_Solution` (with
        the shrink factor of a too large command), after the input checks (q returned
        clipped)."""
        q = self._checked(q, xdot, dt)
        self._kinematics(q)
        previous = [None] * len(self.tasks) if self._previous is None else self._previous
        states, jac = self._evaluate(previous)
        if target is not None:
            sizes = np.cumsum([state.size for state in states])
            target = check_vector(target, int(sizes[-1]), "target").copy()
            references = np.split(target, sizes[:-1])
        elif self._reference is None:
            references = [state.copy() for state in states]
        else:  # a coordinate released now is held where this step finds it (after its jog)
            jogged = self._split((xdot != 0.0) | self._jogged)
            references = [
                task.slide(reference, state, mask)
                for task, reference, state, mask in zip(
                    self.tasks, self._reference, states, jogged, strict=True
                )
            ]
        errors = [
            task.error(r, x) for task, r, x in zip(self.tasks, references, states, strict=True)
        ]
        error = errors[0] if len(errors) == 1 else np.concatenate(errors)
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            command = xdot + self.feedback_gain * error
        size = float(np.abs(command).max())
        if not math.isfinite(size):
            _overflow(xdot, error)
        self._reference, self._jogged = references, xdot != 0.0
        shrink = COMMAND_LIMIT / size if size > COMMAND_LIMIT else 1.0
        gradient = NO_GRADIENT
        if self.optimize and self.points and self.null_space_gain > 0.0:
            gradient = self.null_space_gain * self.objective_function.gradient(*self._point_data())
        if self.optimize and self.joint_limit_gain > 0.0:
            middle, half_range2 = self._joints[_MIDDLE], self._joints[_HALF_RANGE2]
            centring = -self.joint_limit_gain * (q - middle) / half_range2
            gradient = centring if gradient is NO_GRADIENT else gradient + centring
        solved = solve(
            q, jac, command * shrink, gradient, self._locked, self.lower, self.upper,
            self._joints[_VMAX], dt, self.damping_threshold, self.max_damping,
            self._joints[_METRIC],
        )  # fmt: skip
        self._previous = states
        solution = _Solution(*solved, shrink)
        return q, states, np.concatenate(states), error, jac, solution

    def _correct(self, q, jac, states, solution, dt) -> tuple[np.ndarray, np.ndarray]:
        """Newton corrections at ``q_next`` so that the task moves by what the linear model
        promised (``solution.promised`` = J dq): a null-space step then leaves the task still
        and a jogged coordinate moves as commanded, up to O(|dq|^3) after one correction;
        another one is made while |last correction| |dq| > 1e-11 (three at most: the
        Jacobian at q is reused, so each one gains a factor ~|dq|). A correction that would
        cross a position or velocity limit is not applied
        (:func:`robin_pin.solver.correction`). Returns q_next and qdot = (q_next - q) / dt."""
        model, data = self.model, self.data
        fixed = (q, jac, solution.free, solution.inverse, solution.promised)
        q_next, qdot = solution.q_next, None
        for _ in range(CORRECTOR_ITERATIONS):
            pin.forwardKinematics(model, data, q_next)
            for i in self._frame_ids:
                pin.updateFramePlacement(model, data, i)
            if self._stack is None:
                moved = self._measure(self._placements, states)
                errors = [
                    task.error(a, b) for task, a, b in zip(self.tasks, states, moved, strict=True)
                ]
                error = errors[0] if len(errors) == 1 else np.concatenate(errors)
                q_next, again = correction(
                    q, q_next, jac, solution.free, solution.inverse, solution.promised + error,
                    self.lower, self.upper, self.velocity_limit, dt, solution.reach,
                    self._joints[_METRIC],
                )  # fmt: skip
            else:
                if self._copied:
                    self._placement_table()
                status, q_next, qdot, again = _developed_view_correction(
                    states, q_next, *fixed, dt, solution.reach, *self._static_correction
                )
                if status:
                    self._measure(self._placements, [None] * len(self.tasks))  # raises it
                    raise AssertionError(f"status {status} of the correction raised nothing")
            if not again:
                break
        return q_next, (q_next - q) / dt if qdot is None else qdot


#: The settings of a controller that may change after construction (the _Real properties).
_SETTINGS = (
    "null_space_gain", "feedback_gain", "damping_threshold", "max_damping", "joint_limit_gain",
    "optimize", "corrector",
)  # fmt: skip


class _Owned(NamedTuple):
    """The controller's own copy of the robot: its model, collision model (or None) and
    whether it was given as a ``pin.RobotWrapper`` (a model and a geometry model pickle, a
    wrapper does not)."""

    model: pin.Model
    collision: pin.GeometryModel | None
    wrapper: bool

    def robot(self) -> pin.RobotWrapper | pin.Model:
        if not self.wrapper:
            return self.model
        return pin.RobotWrapper(self.model, self.collision, None)


def _rebuild(owned: _Owned, arguments: dict, state: _Saved, in_kept: tuple[bool, bool]):
    """A controller built from ``owned`` and ``arguments`` with the state of another
    (:meth:`JogController.__reduce__`); ``in_kept``: whether its held reference and its
    jogged mask were its kept arrays (the compiled path) rather than arrays of their own."""
    controller = JogController(owned.robot(), **arguments)
    kept = controller._kept
    if in_kept[0]:
        state = state._replace(reference=kept[0], previous=kept[1])
    if in_kept[1]:
        state = state._replace(jogged=kept[2])
    controller._restore(state)
    return controller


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
#: Status codes of the compiled step beyond those of the developed view (1, 2).
_OVERFLOW, _POINT_ON_AXIS, _BAD_INPUT, _CLIPPED, _NON_FINITE = 3, 4, 5, 6, 7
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


__all__ = [
    "COORDINATES",
    "EXTREMAL_FRAMES",
    "JogController",
    "JogStep",
    "alternative_controller",
    "conventional_controller",
    "extremal_frames",
]
