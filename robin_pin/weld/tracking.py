"""Tracking a path with the JOG controller and the online time law: :func:`follow` and the
:class:`Tracking` it records, cut off when it is not done in time."""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from robin_pin.checks import (
    DISTANCE,
    DURATION,
    PERIOD,
    real,
)
from robin_pin.exceptions import ParameterError
from robin_pin.jog import JogController
from robin_pin.runs import final_safety_row, safety_columns, safety_row
from robin_pin.scenario import show
from robin_pin.weld.bounds import MAX_PLANNED_STEPS, MAX_STRETCH, MAX_TRACKED_STEPS, SHARE, STRETCH
from robin_pin.weld.path import WeldPath

#: Phases of a tracked trajectory.
PHASES: tuple[str, ...] = ("startup", "inspect", "transit")
#: Control steps between two Jacobians of the online time law's look-ahead.
PREDICTION_PERIOD = 5


@dataclass(frozen=True)
class Tracking:
    """A tracked trajectory, T rows, one per control instant ``dt`` apart.

    ``times`` (T,) [s]; ``q`` (T, n) [rad]; ``qdot`` (T, n) [rad/s] applied from this row to
    the next (0 on the last); ``target`` (T, 4) and ``achieved`` (T, 4) [l, z, h, alpha] of
    the probe (l unwrapped; alpha of ``achieved`` in (-pi, pi]); ``s`` (T,) path parameter
    [m]; ``phase`` (T,) index into :data:`PHASES`; ``velocity_scale``,
    ``null_space_scale``, ``sigma_min``, ``damping`` (T,) of the JOG step; ``position_limited``
    (T,) a joint was stopped at its limit; ``slowdown`` (T,) the online time-law factor in
    (0, 1]; ``planned_duration`` [s] at the nominal time law; ``wall_time`` [s] computing it;
    ``clearance`` (T, 4) the 3D clearance [m] of the body groups (arm, holder, probe, the
    probe's contact with the pipe: :class:`robin_pin.safety_report.GroupClearance`) from every
    control step's safety layer (nan without one), ``safety_scale`` (T,) the share of the
    motion it kept and ``safety_reason`` (T,) the pair that made it slow or halt ("" free);
    ``cut_off`` why the trajectory was cut off before the end of its path ("" when it was
    done): it was not done after ``max_stretch`` (:data:`MAX_STRETCH`) times its planned
    duration.
    """

    times: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    target: np.ndarray
    achieved: np.ndarray
    s: np.ndarray
    phase: np.ndarray
    velocity_scale: np.ndarray
    null_space_scale: np.ndarray
    sigma_min: np.ndarray
    damping: np.ndarray
    position_limited: np.ndarray
    slowdown: np.ndarray
    planned_duration: float
    wall_time: float
    clearance: np.ndarray
    safety_scale: np.ndarray
    safety_reason: tuple[str, ...]
    cut_off: str = ""

    @property
    def error(self) -> np.ndarray:
        """target - achieved (T, 4), alpha wrapped to (-pi, pi]."""
        e = self.target - self.achieved
        e[:, 3] = np.remainder(e[:, 3] + math.pi, 2.0 * math.pi) - math.pi
        return e

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0]) if len(self.times) else 0.0


def _phases(path: WeldPath, s: np.ndarray, startup: bool) -> np.ndarray:
    if startup:
        return np.zeros(len(s), dtype=int)
    index = np.clip(np.searchsorted(path.s, s, side="right") - 1, 0, len(path) - 1)
    return np.where(path.inspect[index], 1, 2)


def follow(
    controller: JogController,
    q: np.ndarray,
    path: WeldPath,
    times: np.ndarray,
    dt: float,
    *,
    start_time: float = 0.0,
    startup: bool = False,
    joint_speed_share: float = 0.3,
    min_slowdown: float = 0.05,
    recovery: float = 1.0,
    lost_error: float = 1e-3,
    max_stretch: float = MAX_STRETCH,
    max_steps: int | None = None,
) -> Tracking:
    """Track ``path`` with its planned ``times`` (N,) [s] from configuration ``q`` with the
    controller's closed-loop following, one ``controller.step(q, xdot_d, dt, target=x_d)``
    per control period ``dt`` [s]; x_d at the path parameter, xdot_d the secant to the next
    one.

    Online time law, a factor g in [``min_slowdown``, 1] on the planned speed: (1) ahead of
    each step, the joint velocities J^+ xdot_d of the planned motion (damped like the
    controller's) may use at most ``joint_speed_share`` of each joint's velocity limit, and
    change from one step to the next by at most that share of its acceleration limit (with
    the 3D safety layer's limits), the rest is left to the feedback and the null-space
    obstacle avoidance; (2) where a step
    still had to scale the task down (velocity_scale < 1, or the 3D safety layer's scale <
    1), the path parameter advances only by that share of its step and g drops to 90 % of
    it; (3) where the velocity limits cut the null-space motion (null_space_scale < 1)
    while the planned motion takes over half its share of some joint's limit, g drops by up
    to half, to leave the obstacle avoidance room; g recovers within ``recovery`` [s].
    Slowing down cannot bring back a path that is out of reach: with a position error above
    ``lost_error`` [m] rules (2) and (3) are off. The trajectory ends after ``max_stretch``
    times the planned duration (at least one control period; rounded up to whole periods)
    even if the path is not done, and after ``max_steps`` control steps (default and at most
    :data:`MAX_TRACKED_STEPS`, which bounds its memory) at the latest: :attr:`Tracking.s` then
    ends short of it and :attr:`Tracking.cut_off` says why. The plan may have at most
    :data:`MAX_PLANNED_STEPS` control steps."""
    start = _time.perf_counter()
    if not isinstance(path, WeldPath):
        raise ParameterError(f"path must be a WeldPath, got {show(path)}")
    dt = real("dt", dt, within=PERIOD)
    joint_speed_share = real("joint_speed_share", joint_speed_share, positive=True, within=SHARE)
    min_slowdown = real("min_slowdown", min_slowdown, positive=True, within=SHARE)
    recovery = real("recovery", recovery, within=DURATION)
    lost_error = real("lost_error", lost_error, positive=True, within=DISTANCE)
    max_stretch = real("max_stretch", max_stretch, within=STRETCH)
    start_time = real("start_time", start_time, non_negative=True)
    max_steps = MAX_TRACKED_STEPS if max_steps is None else max_steps
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer):
        raise ParameterError(f"max_steps must be an int, got {show(max_steps)}")
    if not 0 <= max_steps <= MAX_TRACKED_STEPS:
        raise ParameterError(
            f"max_steps = {max_steps!r} is outside its range [0, {MAX_TRACKED_STEPS}]"
        )
    times = np.asarray(times, dtype=float)
    if times.shape != path.s.shape or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
        raise ParameterError(
            f"times must be {len(path)} finite non-decreasing planned times, one per path sample"
        )
    duration = float(times[-1])
    planned = duration / dt
    if not planned <= MAX_PLANNED_STEPS:
        raise ParameterError(
            f"the planned {duration:.6g} s is {planned:.3g} control steps of dt = {dt!r} s; at "
            f"most {MAX_PLANNED_STEPS}"
        )
    tau, g = 0.0, 1.0
    # one row per control instant: q, qdot, target, achieved, s, step diagnostics, slowdown
    rows: list[tuple] = []

    def target_at(t):
        s = np.interp(t, times, path.s)
        return s, path.at(s)

    # a plan shorter than a control period counts as one period
    stretched = math.ceil(max_stretch * max(planned, 1.0) - 1e-9)
    limit = min(stretched, int(max_steps))
    vmax = controller.velocity_limit
    threshold, max_damping = controller.damping_threshold, controller.max_damping
    layer = controller.safety_layer
    room = None if layer is None else joint_speed_share * layer.joint_acceleration * dt
    previous = np.zeros_like(vmax)  # the planned joint velocities of the last step
    while tau < duration - 1e-12 and len(rows) < limit:
        ahead_s, ahead_x = target_at(np.array([tau, min(duration, tau + dt)]))
        if len(rows) % PREDICTION_PERIOD == 0:  # the Jacobian changes slowly
            jac = controller.task_jacobian(q)
            gram = jac @ jac.T
            sigma = math.sqrt(max(float(np.linalg.eigvalsh(gram)[0]), 0.0))
            damping2 = max_damping**2 * max(0.0, 1.0 - (sigma / threshold) ** 2)
            inverse = jac.T @ np.linalg.inv(gram + (damping2 + 1e-12) * np.eye(len(jac)))
        planned = inverse @ controller.command((ahead_x[1] - ahead_x[0]) / dt)
        ratio = float(np.max(np.abs(planned) / vmax))
        use = max(min_slowdown, min(g, joint_speed_share / ratio if ratio > 0 else 1.0))
        if room is not None:  # and their change at most the share of the acceleration limits
            with np.errstate(divide="ignore", invalid="ignore"):
                top = np.where(planned > 0.0, (previous + room) / planned, np.inf)
                top = np.minimum(top, np.where(planned < 0.0, (previous - room) / planned, np.inf))
            use = max(min_slowdown, min(use, float(top.min())))
        previous = use * planned
        tau_next = min(duration, tau + use * dt)
        xd = ahead_x[0]
        step = controller.step(
            q, (path.at(np.interp(tau_next, times, path.s)) - xd) / dt, dt, target=xd
        )
        rows.append(
            (q, step.qdot, xd, step.x[:4], float(ahead_s[0]), step.velocity_scale,
             step.null_space_scale, step.sigma_min, step.damping, step.position_limited, use,
             safety_row(step.safety))
        )  # fmt: skip
        lost = float(np.max(np.abs(step.error[:3]))) > lost_error
        kept = step.velocity_scale * (1.0 if step.safety is None else step.safety.scale)
        scale = 1.0 if lost else kept
        tau += scale * (tau_next - tau)
        # the null space is cut and the planned motion takes a good part of the limits
        crowded = step.null_space_scale < 1.0 and ratio * use > 0.5 * joint_speed_share
        if not lost and (scale < 1.0 or crowded):
            cut = min(scale, 0.5 + 0.5 * step.null_space_scale if crowded else 1.0)
            g = max(min_slowdown, 0.9 * cut * use)
        else:
            g = min(1.0, g + dt / recovery)
        q = step.q
    cut_off = ""
    if tau < duration - 1e-12:
        what = "the start-up move" if startup else "the path"
        at = f"cut off at {float(np.interp(tau, times, path.s)):.4g} of {float(path.s[-1]):.4g} m"
        if len(rows) < stretched:  # the step cap came first
            cut_off = (
                f"{what} was not done after {len(rows)} steps of {dt:g} s, the most it was "
                f"given (an inspection tracks at most {MAX_TRACKED_STEPS} in all; planned "
                f"{duration:.3g} s): {at}"
            )
        else:
            cut_off = (
                f"{what} was not done after {max_stretch:g} times its planned {duration:.3g} s "
                f"({len(rows)} steps of {dt:g} s): {at}"
            )
    # the last row: where the trajectory ends, at rest
    end_s, end_x = target_at(np.array([min(tau, duration)]))
    last_state = rows[-1][3] if rows else None
    sigma = rows[-1][7] if rows else math.nan
    if last_state is not None:
        last_state = controller.command(last_state, "previous")
    achieved = controller.task_coordinates(q, previous=last_state)[:4]
    rows.append(
        (q, np.zeros_like(q), end_x[0], achieved, float(end_s[0]), 1.0, 1.0, sigma, 0.0, False, g,
         final_safety_row(controller, q))
    )  # fmt: skip
    cols = [np.array(c) for c in zip(*rows, strict=True)]
    return Tracking(
        times=start_time + dt * np.arange(len(rows)),
        q=cols[0],
        qdot=cols[1],
        target=cols[2],
        achieved=cols[3],
        s=cols[4],
        phase=_phases(path, cols[4], startup),
        velocity_scale=cols[5],
        null_space_scale=cols[6],
        sigma_min=cols[7],
        damping=cols[8],
        position_limited=cols[9].astype(bool),
        slowdown=cols[10],
        planned_duration=duration,
        wall_time=_time.perf_counter() - start,
        **safety_columns([row[11] for row in rows]),
        cut_off=cut_off,
    )


def _concat(first: Tracking, second: Tracking) -> Tracking:
    """``first`` then ``second``, which starts where ``first`` ends (its last row dropped)."""
    keep = slice(0, len(first.times) - 1)
    return Tracking(
        **{
            name: np.concatenate([getattr(first, name)[keep], getattr(second, name)])
            for name in (
                "times",
                "q",
                "qdot",
                "target",
                "achieved",
                "s",
                "phase",
                "velocity_scale",
                "null_space_scale",
                "sigma_min",
                "damping",
                "position_limited",
                "slowdown",
                "clearance",
                "safety_scale",
            )
        },
        safety_reason=first.safety_reason[: len(first.times) - 1] + second.safety_reason,
        planned_duration=first.planned_duration + second.planned_duration,
        wall_time=first.wall_time + second.wall_time,
        cut_off="; ".join(reason for reason in (first.cut_off, second.cut_off) if reason),
    )
