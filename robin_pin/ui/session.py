"""What the keyboard JOG runs and records: :class:`JogSession` (one robot state jogged by
the report's three controllers), :class:`ScriptPlayer` (a scenario's JOG script played step
by step) and the :class:`Recorder` that turns their steps into a :class:`~robin_pin.runs.Run`.
No terminal is needed here."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from robin_pin.exceptions import ParameterError, RobinError, ScenarioError
from robin_pin.jog import (
    Guard,
    JogController,
    JogStep,
    alternative_controller,
    conventional_controller,
)
from robin_pin.model import load
from robin_pin.runs import (
    Run,
    commanded_states,
    final_safety_row,
    safety_columns,
    safety_row,
    state_labels,
    task_states,
)
from robin_pin.safety_report import SafetyReport
from robin_pin.scenario import Scenario
from robin_pin.ui.keys import MODES, Keyboard
from robin_pin.ui.status import Status, _coordinates, _status


def _clearances(controller: JogController, q: np.ndarray) -> tuple[float, float, float]:
    """(smallest point clearance, smallest link clearance, largest |h_i - h*|) [m]."""
    if not controller.points:
        return math.nan, math.nan, math.nan
    terms = controller.objective_terms(q)
    points = float(terms.point_clearance.min()) if terms.point_clearance.size else math.inf
    links = float(terms.link_clearance.min()) if terms.link_clearance.size else math.inf
    h_star = controller.objective_function.h_star
    return points, links, float(np.abs(terms.heights - h_star).max())


class Recorder:
    """Rows of a run, one per recorded instant, measured with ``monitor`` (a controller of
    the recorded robot): its task coordinates and the clearances of its extremal points."""

    def __init__(self, monitor: JogController, optimize: bool = True) -> None:
        self.monitor = monitor
        self.optimize = optimize
        self.rows: list[tuple] = []

    @property
    def last_time(self) -> float:
        return self.rows[-1][0] if self.rows else -math.inf

    def add(
        self,
        t: float,
        q: np.ndarray,
        x: np.ndarray | None = None,
        sigma_min: float = math.nan,
        limited: bool = False,
        safety: SafetyReport | None = None,
    ) -> None:
        """Record instant ``t`` [s] at configuration ``q``; ``x`` its task coordinates
        (measured by the monitor when None), ``sigma_min``, ``limited`` and the 3D
        ``safety`` report of its step (measured by the monitor when None)."""
        if x is None:
            previous = self.rows[-1][2] if self.rows else None
            x = task_states(self.monitor, q, previous)
        row = (t, q.copy(), np.array(x, dtype=float), *_clearances(self.monitor, q))
        measured = safety_row(safety) if safety is not None else final_safety_row(self.monitor, q)
        self.rows.append((*row, sigma_min, limited, measured))  # one append: Ctrl-C safe

    def run(
        self,
        t: float,
        q: np.ndarray,
        commands: list[np.ndarray] | None = None,
        dt: float | None = None,
    ) -> Run:
        """The :class:`~robin_pin.runs.Run` of the rows plus a last one at (``t``, ``q``).
        ``commands`` (one per row, each held ``dt`` [s]) give ``Run.commanded`` = x(0) +
        their integral, as :func:`~robin_pin.runs.run_scenario` does; without them it is
        nan."""
        rows = list(self.rows)
        if commands is not None:
            commands = commands[: len(rows)]
        last_sigma = rows[-1][6] if rows else math.nan
        previous = rows[-1][2] if rows else None
        x_end = task_states(self.monitor, q, previous)
        end = (t, q.copy(), x_end, *_clearances(self.monitor, q), last_sigma, False)
        rows.append((*end, final_safety_row(self.monitor, q)))
        times, qs, xs, points, links, heights, sigma, limited, safety = (
            list(c) for c in zip(*rows, strict=True)
        )
        x = np.array(xs)
        if commands is not None:
            steps = np.diff(np.array(times)) if dt is None else dt
            commanded = commanded_states(self.monitor, x[0], commands, steps)
        else:
            commanded = np.full_like(x, math.nan)
        return Run(
            times=np.array(times),
            q=np.array(qs),
            x=x,
            commanded=commanded,
            labels=state_labels(self.monitor),
            point_clearance=np.array(points),
            link_clearance=np.array(links),
            height_error=np.array(heights),
            sigma_min=np.array(sigma),
            limited=np.array(limited, dtype=bool),
            optimize=self.optimize,
            **safety_columns(safety),
        )


class JogSession:
    """One robot state (the full 13-DoF ROBIN of a developed-view ``scenario``) jogged by
    the report's three controllers, switched with :meth:`set_mode`:

    - ``developed_view``: the scenario's controller on the full robot, command
      [dl, dz, dh, dalpha] of the probe, null-space optimisation of w(q);
    - ``alternative``: :func:`~robin_pin.jog.alternative_controller` on
      ``load("alternative")`` mounted where the conventional part holds it (its base at
      frame dh_7 of the current pose); it moves the snake joints 8..13, command
      [x, y, z, rot_x, rot_y] in F_f;
    - ``conventional``: :func:`~robin_pin.jog.conventional_controller` on
      ``load("conventional")``; it moves joints 1..6 (q7 locked), the snake carried
      along, command [dl, dz, dh of O7, dalpha, dh3, dh5].

    Every step is recorded (idle instants at 10 Hz) for :meth:`run`. A ``guard``
    (e.g. :class:`robin_pin.clearance.ClearanceGuard`) checks the developed-view
    controller's steps.
    """

    IDLE_RECORD_PERIOD = 0.1
    MOVED = 1e-9  # [rad] a smaller step counts as idle

    def __init__(
        self,
        scenario: Scenario,
        robot: pin.RobotWrapper | None = None,
        guard: Guard | None = None,
    ) -> None:
        if scenario.variant != "full" or scenario.mode != "developed_view":
            raise ScenarioError(
                f"{scenario.source or scenario.name}: the keyboard JOG needs a scenario of "
                f"mode 'developed_view' on robot.variant 'full' (got mode {scenario.mode!r}, "
                f"variant {scenario.variant!r}); play it with --script"
            )
        self.scenario = scenario
        self.robot = robot or scenario.load_robot()
        self.dt = scenario.dt
        self.start = scenario.start_configuration(self.robot)
        self.q = self.start.copy()
        self.time = 0.0
        options = scenario.controller_options
        self._generic = {
            k: options[k]
            for k in ("feedback_gain", "damping_threshold", "max_damping")
            if k in options
        }
        self._params = dict(scenario.robot_parameters)
        self._controllers: dict[str, JogController] = {
            "developed_view": scenario.controller(self.robot, guard=guard)
        }
        conventional = load(
            "conventional", **{k: v for k, v in self._params.items() if k != "cells"}
        )
        self._controllers["conventional"] = conventional_controller(
            conventional, scenario.pipe_radius, **self._generic
        )
        self._conventional_joints = conventional.model.nq
        self._alternative_base: np.ndarray | None = None
        self.monitor = scenario.controller(self.robot)
        self.recorder = Recorder(self.monitor, optimize=True)
        self.last_step: JogStep | None = None
        #: (time [s], message) of the last step that failed (the JOG loop stops it), or None.
        self.last_error: tuple[float, str] | None = None
        #: How many times :meth:`reset` brought the robot back to the start pose.
        self.resets = 0
        self._previous: dict[str, np.ndarray] = {}  # last status coordinates per mode
        self._shown: tuple[tuple[str, ...], np.ndarray] | None = None
        self.mode = "developed_view"

    # -- modes ---------------------------------------------------------------------------
    def _slice(self, mode: str) -> slice:
        n = self._conventional_joints
        return {"developed_view": slice(None), "conventional": slice(0, n)}.get(
            mode, slice(n, None)
        )

    def _mount_alternative(self) -> None:
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, self.q)
        base = data.oMf[model.getFrameId(f"dh_{self._conventional_joints}")].homogeneous.copy()
        if self._alternative_base is not None and np.allclose(base, self._alternative_base):
            return
        robot = load("alternative", base=pin.SE3(base), **self._params)
        self._controllers["alternative"] = alternative_controller(robot, **self._generic)
        self._alternative_base = base

    def set_mode(self, mode: str) -> None:
        """Switch to ``mode`` (``developed_view``, ``alternative``, ``conventional``) at the
        current pose; the new controller holds where the robot is."""
        if not isinstance(mode, str) or mode not in MODES:
            raise ParameterError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        if mode == "alternative":
            self._mount_alternative()
        self._controllers[mode].reset()
        self.mode = mode
        self.last_step = None

    @property
    def controller(self) -> JogController:
        return self._controllers[self.mode]

    @property
    def null_space(self) -> bool:
        """The null-space optimisation of the developed-view controller."""
        return self._controllers["developed_view"].optimize

    @null_space.setter
    def null_space(self, on: bool) -> None:
        self._controllers["developed_view"].optimize = bool(on)

    # -- motion --------------------------------------------------------------------------
    def step(self, xdot: np.ndarray) -> JogStep:
        """One control period ``dt`` with command ``xdot`` of the current mode."""
        part = self._slice(self.mode)
        try:
            step = self.controller.step(self.q[part], xdot, self.dt)
        except RobinError as error:
            self.last_error = (self.time, str(error))
            raise
        q_next = self.q.copy()
        q_next[part] = step.q
        moved = float(np.max(np.abs(q_next - self.q))) > self.MOVED
        if moved or self.time - self.recorder.last_time >= self.IDLE_RECORD_PERIOD - 1e-9:
            self.recorder.add(
                self.time,
                self.q,
                sigma_min=step.sigma_min,
                limited=step.limited,
                safety=step.safety if self.mode == "developed_view" else None,
            )
        self.q = q_next
        self.time += self.dt
        self.last_step = step
        return step

    def reset(self) -> None:
        """Back to the start pose, every controller holding there."""
        self.resets += 1
        self.q = self.start.copy()
        for controller in self._controllers.values():
            controller.reset()
        self.set_mode(self.mode)

    # -- output --------------------------------------------------------------------------
    def status(self, keyboard: Keyboard, t: float) -> Status:
        """The status line at time ``t``: l, z, h, alpha of the probe, or in the
        conventional mode of O7 (alpha of z_6), the jogged frame there."""
        if self.mode == "conventional":
            controller, q = self.controller, self.q[self._slice(self.mode)]
        else:
            controller, q = self.monitor, self.q
        x = _coordinates(controller, q, self._previous.get(self.mode))
        if x is not None:
            self._previous[self.mode] = x
        self._shown = None if x is None else (controller.labels, x)
        return _status(
            MODES[self.mode].tag,
            x,
            self.monitor,
            self.q,
            self.last_step,
            keyboard.jogging(t),
            self.null_space if self.mode == "developed_view" else None,
            keyboard.speed,
            self._conventional_joints if self.mode == "alternative" else 0,
        )

    @property
    def shown(self) -> tuple[tuple[str, ...], np.ndarray] | None:
        """The labels and values of the task coordinates the last :meth:`status` showed
        (l, z, h, alpha first: the probe's, or in the conventional mode those of O7 and
        z_6), None before the first status or where they are not known."""
        return self._shown

    def run(self) -> Run:
        """What was run so far, the current pose last (Run.commanded is nan)."""
        return self.recorder.run(self.time, self.q)


class ScriptPlayer:
    """Plays a scenario's JOG script step by step with the scenario's controller (any mode),
    as :func:`robin_pin.runs.run_scenario` does; :meth:`run` gives what was played so far,
    so an interrupted script still leaves its trajectory; ``guard`` checks its steps."""

    def __init__(
        self,
        scenario: Scenario,
        robot: pin.RobotWrapper | None = None,
        optimize: bool = True,
        guard: Guard | None = None,
    ) -> None:
        self.scenario = scenario
        self.robot = robot or scenario.load_robot()
        self.dt = scenario.dt
        self.controller = scenario.controller(self.robot, optimize=optimize, guard=guard)
        self.q = scenario.start_configuration(self.robot)
        self.commands = [
            seg.xdot for seg in scenario.script for _ in range(round(seg.duration / self.dt))
        ]
        self.index = 0
        self.recorder = Recorder(self.controller, optimize=optimize)
        self.last_step: JogStep | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.commands)

    @property
    def time(self) -> float:
        return self.index * self.dt

    def step(self) -> JogStep:
        xdot = self.commands[self.index]
        step = self.controller.step(self.q, xdot, self.dt)
        self.recorder.add(
            self.time,
            self.q,
            step.x,
            step.sigma_min,
            step.limited,
            step.safety,
        )
        self.q = step.q
        self.index += 1
        self.last_step = step
        return step

    def play(self) -> Run:
        """Play the rest of the script as fast as possible."""
        while not self.done:
            self.step()
        return self.run()

    def status(self) -> Status:
        jog = "-"
        if self.index:
            labels = [label.split(".")[-1] for label in self.controller.labels]
            xdot = self.commands[self.index - 1]
            # a script of the report's four coordinates leaves the tilt (held) out
            signs = zip(labels[: len(xdot)], xdot, strict=True)
            jog = "".join(f"{'+' if v > 0 else '-'}{k}" for k, v in signs if v) or "-"
        previous = self.recorder.rows[-1][2] if self.recorder.rows else None
        mode = MODES[self.scenario.mode].tag
        ns = self.controller.optimize if self.controller.points else None
        x = _coordinates(self.controller, self.q, previous)
        return _status(mode, x, self.controller, self.q, self.last_step, jog, ns, 1.0)

    def run(self) -> Run:
        return self.recorder.run(self.time, self.q, self.commands, self.dt)
