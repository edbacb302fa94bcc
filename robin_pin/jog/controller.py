"""The JOG controller (:class:`JogController`): its construction (every argument checked
and the arrays of both paths built), its settings, copies and pickles, the task and
objective queries, and :meth:`JogController.step`, which runs the whole step in one
compiled call (:mod:`robin_pin.core`) or the general path (:mod:`robin_pin.jog.general`).
It is over 500 lines because the constructor (about 250 lines: the checks of every
argument and the arrays the compiled step reads) belongs with the object it builds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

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
    real,
)
from robin_pin.core import core
from robin_pin.developed_view import (
    check_radius,
)
from robin_pin.exceptions import ConfigurationError, ParameterError
from robin_pin.jog.general import GeneralPath
from robin_pin.jog.results import Guard, JogStep
from robin_pin.jog.settings import (
    _FLOAT,
    _LOWER,
    _METRIC,
    _SETTINGS,
    _UPPER,
    _VLIMIT,
    _VMAX,
    LIMIT_TOLERANCE,
    TASK_LIMIT,
    TILT_SINGULAR,
    VELOCITY_HEADROOM,
    _joint_metric,
    _kernel_vector,
    _non_finite,
    _Real,
    _Saved,
    _Switch,
)
from robin_pin.kinematics import (
    LWA,
    as_vector,
    check_vector,
    frame_id,
    lwa_jacobians,
    placement_table,
    support_mask,
)
from robin_pin.model import extremal_frames, loaded_pipe_radius
from robin_pin.objective import Objective, ObjectiveTerms
from robin_pin.plant import Inlet
from robin_pin.safety import SafetyLayer, SafetySettings
from robin_pin.safety_report import GroupClearance
from robin_pin.scene import Box, Cylinder
from robin_pin.tasks import (
    DevelopedViewTask,
    Task,
    developed_view_arrays,
)


class JogController(GeneralPath):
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
        # the arrays it writes each step's result into: q_next, qdot, x, error, limited
        n, m = self.model.nv, self.dim
        self._outputs = (np.empty(n), np.empty(n), np.empty(m), np.empty(m), np.empty(n, bool))
        compiled.set_outputs(*self._outputs)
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
        if target is not None:
            target = check_vector(self.command(target, "target"), self.dim, "target")
        settings = self._gains  # the step's gains and corrector switch
        if settings is None:  # a setting changed since the last step
            optimize = self.optimize
            gains = core.PlanGains(
                self.feedback_gain,
                self.null_space_gain if optimize and self.points else 0.0,
                self.joint_limit_gain if optimize else 0.0,
                self.damping_threshold,
                self.max_damping,
            )
            settings = self._gains = (gains, self.corrector)
        gains, corrector = settings
        last_q, last_qdot = self._last_q, self._last_qdot
        out_q, out_qdot, out_x, out_error, limited = self._outputs
        own = last_q is out_q  # the core's last step: it reads its output arrays
        status, sigma_min, damping, velocity_scale, beta, any_limited, *safe = self._core.step(
            q, xdot, dt, target, self._reference is not None, own, None if own else last_q,
            None if own else last_qdot, gains, corrector,
        )  # fmt: skip
        if status:
            return None  # the general path raises the error (or clips q)
        self._reference, self._previous, _ = self._kept
        self._last_q, self._last_qdot = out_q, out_qdot  # until the next step writes them
        q_next, qdot, x, error = out_q.copy(), out_qdot.copy(), out_x.copy(), out_error.copy()
        safety = None
        if self._safety is not None:
            tilt = self._tilt
            singular = tilt is not None and abs(out_x.item(tilt)) > TILT_SINGULAR
            scale, binding, closest, nearest, *clearance, accelerated = safe
            binding = binding if scale < 1.0 else -1
            safety = self._safety.report_of(
                scale, binding, closest, nearest, GroupClearance._make(clearance), accelerated,
                singular,
            )  # fmt: skip
            if binding >= 0 and safety.reason.startswith(self._on_surface):  # the probe face
                safety = safety._replace(task_limited=self._heights)  # on the surface
        degenerate = bool(self._degenerable) and any(t.degenerate for t in self._degenerable)
        limited_joints = (
            tuple(self.joint_names[i] for i in np.flatnonzero(limited)) if any_limited else ()
        )
        return JogStep._make((
            q_next, qdot, x, error, sigma_min, damping, velocity_scale, beta, limited_joints,
            degenerate, None, safety,
        ))  # fmt: skip

    def _save(self) -> _Saved:
        """What a step changes, to undo a step that raised (:meth:`_restore`)."""
        return _Saved(
            tuple(a.copy() for a in self._kept),
            self._reference,
            self._previous,
            # copies: after a compiled step they are its output arrays, which the next one
            # overwrites
            None if self._last_q is None else self._last_q.copy(),
            None if self._last_qdot is None else self._last_qdot.copy(),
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
