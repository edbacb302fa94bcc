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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from numba import njit

from robin_pin.checks import real
from robin_pin.developed_view import COORDINATES, check_radius
from robin_pin.exceptions import ConfigurationError, ParameterError
from robin_pin.kinematics import LWA, check_vector, frame_id
from robin_pin.objective import CircularObstacle, Objective, ObjectiveTerms
from robin_pin.tasks import DevelopedViewTask, MovingFrameTask, Task

#: Extremal points of the 13-DoF robot (eq. 22): origins of these D-H frames.
EXTREMAL_FRAMES: tuple[str, ...] = ("dh_4", "dh_6", "dh_8", "dh_10", "dh_13")
#: Share of the velocity limits the solver plans with; the rest is room for the corrector.
VELOCITY_HEADROOM = 0.999
#: Most Newton corrections of one step (see JogController._correct).
CORRECTOR_ITERATIONS = 3
#: Tolerance [rad] on a configuration given slightly outside its joint limits.
LIMIT_TOLERANCE = 1e-9
#: Largest task command [m/s, rad/s] the solver is given: a larger one is scaled down to it,
#: direction kept (it is far beyond every velocity limit anyway), so J^+ xdot cannot overflow.
COMMAND_LIMIT = 1e6


def extremal_frames(nq: int) -> tuple[str, ...]:
    """Extremal points of a full ROBIN with ``nq = 7 + 2 cells`` joints: the ends of L2, L3,
    L4 and of every snake cell but the last, and dh_n (eq. 22 for ``nq = 13``)."""
    cells = (nq - 7) // 2
    if nq < 9 or nq != 7 + 2 * cells:
        raise ParameterError(f"no ROBIN extremal points for nq = {nq}; pass points=(...)")
    return ("dh_4", "dh_6", *(f"dh_{8 + 2 * k}" for k in range(cells - 1)), f"dh_{nq}")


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


@dataclass(frozen=True)
class JogStep:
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


class JogController:
    """Developed-view JOG of ``frame`` with null-space optimisation of w(q) (eq. 11, 30).

    ``robot``: a ``pin.RobotWrapper`` or ``pin.Model`` (any robot; the pipe axis is z_0).
    ``pipe_radius`` R [m]; ``obstacles``: :class:`CircularObstacle` or :class:`InletObstacle`;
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
    """

    def __init__(
        self,
        robot: pin.RobotWrapper | pin.Model,
        pipe_radius: float,
        obstacles: Sequence[CircularObstacle] = (),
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
    ) -> None:
        model = robot.model if isinstance(robot, pin.RobotWrapper) else robot
        if not isinstance(model, pin.Model):
            raise ParameterError(f"robot must be a pin.RobotWrapper or pin.Model, got {robot!r}")
        if model.nq != model.nv:
            raise ParameterError(
                f"the JOG integrates q + qdot dt and needs nq == nv; model {model.name!r} has "
                f"nq = {model.nq}, nv = {model.nv} (continuous joints: use revolute)"
            )
        self.model = model
        self.data = model.createData()
        self.radius = check_radius(pipe_radius)
        built_for = getattr(robot, "pipe_radius", None)  # robin_pin.load records it
        if built_for is not None and not math.isclose(built_for, self.radius, rel_tol=1e-12):
            raise ParameterError(
                f"pipe_radius = {self.radius!r} m, but the robot was loaded for pipe_radius = "
                f"{built_for!r} m"
            )
        for name, names in (("points", points), ("locked_joints", locked_joints)):
            if isinstance(names, str):
                raise ParameterError(f"{name} must be a sequence of names, got {names!r}")
        for name, switch in (("optimize", optimize), ("corrector", corrector)):
            if not isinstance(switch, bool | np.bool_):
                raise ParameterError(f"{name} must be True or False, got {switch!r}")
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
        self.objective_function = Objective(
            self.radius,
            obstacles,
            h_star,
            n_points=max(len(self.points), 1),
            height_weights=height_weights,
            obstacle_weights=obstacle_weights,
            margin=margin,
        )
        self.null_space_gain = real("null_space_gain", null_space_gain, non_negative=True)
        self.feedback_gain = real("feedback_gain", feedback_gain, non_negative=True)
        self.damping_threshold = real("damping_threshold", damping_threshold, positive=True)
        self.max_damping = real("max_damping", max_damping, non_negative=True)
        self.optimize = bool(optimize)
        self.corrector = bool(corrector)
        self.joint_limit_gain = real("joint_limit_gain", joint_limit_gain, non_negative=True)
        if guard is not None and not callable(getattr(guard, "check", None)):
            raise ParameterError(f"guard must have a check(q, q_next) method, got {guard!r}")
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
        # data.oMf[i] and its translation are views that follow every kinematics pass
        self._placements = [self.data.oMf[i] for i in self._frame_ids]
        self._point_origins = [self.data.oMf[i].translation for i in self._point_ids]
        self.labels = tuple(label for task in self.tasks for label in task.labels)
        self.dim = len(self.labels)
        self._bounds = np.cumsum([len(task.labels) for task in self.tasks])[:-1]
        self.lower = model.lowerPositionLimit.copy()
        self.upper = model.upperPositionLimit.copy()
        self.velocity_limit = model.velocityLimit.copy()
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))):
            raise ParameterError(f"model {model.name!r} has non-finite joint position limits")
        if not np.all(self.velocity_limit > 0) or not np.all(np.isfinite(self.velocity_limit)):
            raise ParameterError(f"model {model.name!r} needs finite, positive velocity limits")
        # farther than two steps at the velocity limits from the last output: a new start
        self._jump = 2.0 * self.velocity_limit
        self._middle = 0.5 * (self.upper + self.lower)
        self._half_range2 = (0.5 * (self.upper - self.lower)) ** 2
        self.reset()

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the held references: the next step holds the coordinates where they are."""
        self._reference: list[np.ndarray] | None = None
        self._previous: list[np.ndarray | None] = [None] * len(self.tasks)
        self._last_q: np.ndarray | None = None
        self._jogged = np.zeros(self.dim, dtype=bool)

    # -- kinematics ----------------------------------------------------------------------
    def _check_q(self, q: object) -> np.ndarray:
        q = check_vector(q, self.model.nq, "q")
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
        model, data = self.model, self.data
        origins = np.array(self._point_origins)  # live views into data.oMf
        jacobians = np.array(
            [pin.getFrameJacobian(model, data, i, LWA)[:3] for i in self._point_ids]
        )
        return origins.reshape(-1, 3), jacobians.reshape(-1, 3, model.nv)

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
        """The stacked task coordinates at ``q``, shape ``(dim,)``; l in (-pi R, pi R], or
        unwrapped to within pi R of ``previous`` (dim,) when given."""
        pin.framesForwardKinematics(self.model, self.data, self._check_q(q))
        if previous is None:
            split = [None] * len(self.tasks)
        else:
            split = self._split(check_vector(previous, self.dim, "previous"))
        return np.concatenate(self._measure(self._task_frames(False)[0], split))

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
        """
        q = self._check_q(q)
        xdot = check_vector(xdot, self.dim, "xdot")
        dt = real("dt", dt, positive=True)
        if self._last_q is None or (np.abs(q - self._last_q) > self._jump * dt).any():
            self.reset()  # a new start: hold the coordinates where this q puts them
        self._kinematics(q)
        states, jac = self._evaluate(self._previous)
        if target is not None:
            sizes = np.cumsum([state.size for state in states])
            target = check_vector(target, int(sizes[-1]), "target")
            self._reference = np.split(target, sizes[:-1])
        elif self._reference is None:
            self._reference = [state.copy() for state in states]
        # a coordinate released now is held where this step finds it (after its last jog)
        jogged = self._split((xdot != 0.0) | self._jogged)
        self._jogged = xdot != 0.0
        errors = []
        for i, task in enumerate(self.tasks):
            if target is None:
                self._reference[i] = task.slide(self._reference[i], states[i], jogged[i])
            errors.append(task.error(self._reference[i], states[i]))
        error = errors[0] if len(errors) == 1 else np.concatenate(errors)
        degenerate = any(getattr(task, "degenerate", False) for task in self.tasks)
        command = xdot + self.feedback_gain * error
        size = float(np.abs(command).max())
        if not math.isfinite(size):
            raise ConfigurationError(f"xdot = {xdot.tolist()} is too large (the command overflows)")
        shrink = COMMAND_LIMIT / size if size > COMMAND_LIMIT else 1.0
        if self.optimize and self.points and self.null_space_gain > 0.0:
            gradient = self.null_space_gain * self.objective_function.gradient(*self._point_data())
        else:
            gradient = None
        if self.optimize and self.joint_limit_gain > 0.0:
            centring = -self.joint_limit_gain * (q - self._middle) / self._half_range2
            gradient = centring if gradient is None else gradient + centring
        solution = self._solve(q, jac, command * shrink, gradient, dt)
        qdot, limited = solution.qdot, solution.limited
        q_next = np.minimum(np.maximum(q + qdot * dt, self.lower), self.upper)  # rounding guard
        if self.corrector:
            q_next = self._correct(q, q_next, jac, qdot * dt, states, solution, dt)
            qdot = (q_next - q) / dt
        report = None
        if self.guard is not None:
            report = self.guard.check(q, q_next)
            if not isinstance(report, GuardReport) or not 0.0 <= report.scale <= 1.0:
                raise ParameterError(
                    f"guard {self.guard!r} must return a GuardReport with a scale in [0, 1], "
                    f"got {report!r}"
                )
            if report.scale < 1.0:  # slow down along the same direction (or halt)
                qdot = qdot * report.scale
                q_next = np.minimum(np.maximum(q + qdot * dt, self.lower), self.upper)
        self._previous = states
        self._last_q = q_next.copy()
        return JogStep(
            q=q_next,
            qdot=qdot,
            x=states[0].copy() if len(states) == 1 else np.concatenate(states),
            error=error,
            sigma_min=solution.sigma_min,
            damping=solution.damping,
            velocity_scale=solution.scale * shrink,
            null_space_scale=solution.beta,
            limited_joints=tuple(self.joint_names[i] for i in np.flatnonzero(limited))
            if limited.any()
            else (),
            frame_degenerate=degenerate,
            guard=report,
        )

    def _correct(self, q, q_next, jac, dq, states, solution: _Solution, dt) -> np.ndarray:
        """Newton corrections at ``q_next`` so that the task moves by ``jac @ dq`` (what the
        linear model promised): a null-space step then leaves the task still and a jogged
        coordinate moves as commanded, up to O(|dq|^3) after one correction; another one is
        made while |last correction| |dq| > 1e-11 (three at most: the Jacobian at q is
        reused, so each one gains a factor ~|dq|). A correction that would cross a position
        or velocity limit is not applied."""
        model, data = self.model, self.data
        free, inverse = solution.free, solution.inverse
        if not free.any():  # every joint stopped at a limit or locked: nothing to correct
            return q_next
        all_free = free.all()
        jf = jac if all_free else jac[:, free]
        goal = jac @ dq
        reach = float(np.abs(dq).max())
        for _ in range(CORRECTOR_ITERATIONS):
            pin.forwardKinematics(model, data, q_next)
            placements = [pin.updateFramePlacement(model, data, i) for i in self._frame_ids]
            moved = self._measure(placements, states)
            errors = [
                task.error(a, b) for task, a, b in zip(self.tasks, states, moved, strict=True)
            ]
            residual = goal + (errors[0] if len(errors) == 1 else np.concatenate(errors))
            change = jf.T @ (inverse @ residual)
            if all_free:
                corrected = q_next + change
            else:
                corrected = q_next.copy()
                corrected[free] += change
            step = np.abs(corrected - q)
            if (
                (corrected > self.upper).any()
                or (corrected < self.lower).any()
                or (step > self.velocity_limit * dt).any()
            ):
                return q_next
            q_next = corrected
            # the Jacobian at q is reused: the next residual is about |change| |dq|
            if np.abs(change).max() * reach <= 1e-11:
                break
        return q_next

    def _solve(self, q, jac, command, gradient, dt) -> _Solution:
        """Damped pseudo-inverse and null-space term, within the limits.

        The null-space motion is scaled first (beta), the task motion only when it alone
        exceeds a velocity limit (s, direction kept); joints that would cross a position
        limit are stopped at it and the remaining joints re-solved.
        """
        n = self.model.nv
        fixed = self._locked.copy()
        limited = np.zeros(n, dtype=bool)
        qdot = np.zeros(n)
        vmax = self.velocity_limit * VELOCITY_HEADROOM
        g = _NO_GRADIENT if gradient is None else gradient
        for _ in range(n + 1):
            free = ~fixed
            qdot, inverse, sigma_min, damping, scale, beta = _solve_kernel(
                jac, free, qdot, command, g, vmax, self.damping_threshold, self.max_damping
            )
            q_next = q + qdot * dt
            over = (q_next > self.upper) | (q_next < self.lower)
            if not over.any():
                break
            over &= free
            qdot[over] = (np.clip(q_next[over], self.lower[over], self.upper[over]) - q[over]) / dt
            fixed |= over
            limited |= over
        return _Solution(qdot, limited, free, inverse, sigma_min, damping, scale, beta)


_NO_GRADIENT = np.zeros(0)


@njit(cache=True)
def _solve_kernel(
    jac, free, fixed_qdot, command, gradient, vmax, threshold, max_damping
):  # pragma: no cover - compiled
    """qdot = s J^+ v + beta (I - J^+ J) g over the ``free`` joints, the others keeping
    ``fixed_qdot``: J^+ = J^T (J J^T + lambda^2 I)^-1 with lambda = max_damping
    sqrt(1 - (sigma_min / threshold)^2) below the threshold (else 0), s <= 1 the largest
    scale of the task part within ``vmax``, beta in [0, 1] the largest share of the
    null-space part within it. Returns qdot, (J J^T + lambda^2 I)^-1, sigma_min, lambda,
    s, beta."""
    m, n = jac.shape
    columns = np.flatnonzero(free)
    jf = np.empty((m, columns.size))
    for k in range(columns.size):
        jf[:, k] = jac[:, columns[k]]
    rhs = command.copy()
    for col in range(n):
        if not free[col]:
            rhs -= jac[:, col] * fixed_qdot[col]
    values, vectors = np.linalg.eigh(jf @ jf.T)
    sigma_min = math.sqrt(max(values[0], 0.0))
    damping = 0.0
    if sigma_min < threshold:
        damping = max_damping * math.sqrt(1.0 - (sigma_min / threshold) ** 2)
    shifted = values + damping * damping
    for k in range(m):  # exactly singular and no damping allowed: drop that direction
        if shifted[k] <= 0.0:
            shifted[k] = np.inf
    inverse = (vectors / shifted) @ vectors.T
    task = fixed_qdot.copy()
    part = jf.T @ (inverse @ rhs)
    for k in range(columns.size):
        task[columns[k]] = part[k]
    scale = 1.0
    for col in range(n):
        if abs(task[col]) * scale > vmax[col]:
            scale = vmax[col] / abs(task[col])
    task *= scale
    beta = 0.0
    if gradient.size == 0:
        return task, inverse, sigma_min, damping, scale, beta
    g = np.empty(columns.size)
    for k in range(columns.size):
        g[k] = gradient[columns[k]]
    projected = g - jf.T @ (inverse @ (jf @ g))
    beta = 1.0
    for k in range(columns.size):  # |task + beta null| <= vmax, |task| <= vmax already
        col = columns[k]
        if projected[k] > 0.0:
            beta = min(beta, (vmax[col] - task[col]) / projected[k])
        elif projected[k] < 0.0:
            beta = min(beta, (vmax[col] + task[col]) / -projected[k])
    beta = max(beta, 0.0)
    qdot = task.copy()
    for k in range(columns.size):
        qdot[columns[k]] += beta * projected[k]
    return qdot, inverse, sigma_min, damping, scale, beta


@dataclass
class _Solution:
    """What :meth:`JogController._solve` found (the inverse is reused by the corrector)."""

    qdot: np.ndarray
    limited: np.ndarray
    free: np.ndarray
    inverse: np.ndarray
    sigma_min: float
    damping: float
    scale: float
    beta: float


def conventional_controller(
    robot: pin.RobotWrapper | pin.Model, pipe_radius: float, **options: object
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
    options.setdefault("locked_joints", ("joint_7",))
    # the heights of O3 and O5 move little per radian (L2 is short): sigma_min is about
    # 0.003-0.01 at typical poses, so damping starts lower than for the 13-DoF JOG
    options.setdefault("damping_threshold", 1e-3)
    return JogController(robot, radius, tasks=tasks, points=(), **options)


def alternative_controller(
    robot: pin.RobotWrapper | pin.Model, frame: str = "ee", **options: object
) -> JogController:
    """The 6-DoF alternative part alone (report section 2): 5-DoF JOG of the tool position
    and its x_6 direction in the moving frame F_f (eq. 7-10), minimal-norm joint velocities
    (eq. 12). Command ``xdot = [x, y, z, rot_x, rot_y]`` in [m/s] and [rad/s], in F_f."""
    options.setdefault("pipe_radius", 1.0)  # unused: no developed-view task, no points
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
