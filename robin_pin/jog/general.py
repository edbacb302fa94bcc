"""The general path of a JOG step: the Python orchestration of the compiled pieces
(input checks, the plan of any task stack, the 3D layer's resolution, the Newton corrector,
a guard, task limits), which :class:`robin_pin.jog.JogController` takes when its one-call
compiled step does not apply (a guard, task limits, tasks that are not developed-view
coordinates, a failure it raises). :class:`GeneralPath` holds those methods of the
controller; the controller's state is set up in :mod:`robin_pin.jog.controller`."""

from __future__ import annotations

import math
import numbers

import numpy as np
import pinocchio as pin

from robin_pin.developed_view import (
    point_coordinates,
)
from robin_pin.exceptions import ParameterError
from robin_pin.jog.results import GuardReport, JogStep
from robin_pin.jog.settings import (
    _BAD_INPUT,
    _CLIPPED,
    _HALF_RANGE2,
    _JUMP,
    _METRIC,
    _MIDDLE,
    _NONE,
    _OVERFLOW,
    _POINT_ON_AXIS,
    _VMAX,
    COMMAND_LIMIT,
    CORRECTOR_ITERATIONS,
    LIMIT_TOLERANCE,
    TILT_SINGULAR,
    _check_inputs,
    _continues,
    _developed_view_correction,
    _developed_view_step,
    _overflow,
    _Solution,
)
from robin_pin.kinematics import (
    check_vector,
)
from robin_pin.solver import NO_GRADIENT, correction, solve


class GeneralPath:
    """The general-path methods of :class:`robin_pin.jog.JogController` (a mixin: they
    read the controller's state)."""

    _last_q: np.ndarray | None
    _last_qdot: np.ndarray | None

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
