"""Running a scenario's JOG script headless: trajectory, CSV and summary; which shipped
scenarios a JOG program plays (:func:`jog_scenarios`) and which hold welds
(:func:`weld_scenarios`, for ``scripts/inspect_weld.py``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.exceptions import ScenarioError
from robin_pin.jog import JogController
from robin_pin.output import write_rows
from robin_pin.safety_report import UNKNOWN_CLEARANCE, GroupClearance, SafetyReport
from robin_pin.scenario import Scenario, parse_scenario, read_scenario_file, shipped_scenarios
from robin_pin.tasks import MovingFrameTask, moving_frame

_GROUP_COUNT = len(GroupClearance._fields)
#: Names of the state of a :class:`MovingFrameTask` after its frame: the tool position O
#: and its jogged axis (x_6), both in frame b.
MOVING_FRAME_STATE = ("x", "y", "z", "axis_x", "axis_y", "axis_z")


@dataclass(frozen=True)
class Run:
    """A played JOG script, one row per control instant (T rows).

    ``times`` (T,) [s]; ``q`` (T, n) [rad]; ``x`` (T, S) the task states (as
    :attr:`JogStep.x`: the task coordinates, l unwrapped, for developed-view tasks; the tool
    position and axis in frame b for the alternative part's task); ``commanded`` (T, S) the
    states the command leads to from x(0) (:func:`commanded_states`); ``labels`` (S,) their
    names (:func:`state_labels`); ``point_clearance``, ``link_clearance`` (T,) smallest
    developed-view clearance [m] of the extremal points / links to the obstacles (inf
    without obstacles, nan without extremal points); ``height_error`` (T,) largest |h_i - h*| [m];
    ``sigma_min`` (T,); ``limited`` (T,) a velocity, position or acceleration limit acted;
    ``clearance`` (T, 4) the 3D clearance [m] of the body groups (arm, holder, probe and the
    probe's contact with the pipe, :class:`GroupClearance`) at each instant, from every
    control step's safety layer (nan without one); ``safety_scale`` (T,) the share of the
    commanded motion the 3D layer kept (1 free, 0 halted); ``safety_reason`` (T,) why it
    slowed or halted ("" when free).
    """

    times: np.ndarray
    q: np.ndarray
    x: np.ndarray
    commanded: np.ndarray
    labels: tuple[str, ...]
    point_clearance: np.ndarray
    link_clearance: np.ndarray
    height_error: np.ndarray
    sigma_min: np.ndarray
    limited: np.ndarray
    optimize: bool
    clearance: np.ndarray | None = None
    safety_scale: np.ndarray | None = None
    safety_reason: tuple[str, ...] = ()


@dataclass(frozen=True)
class RunSummary:
    """Largest task error per coordinate, smallest developed-view clearances [m], largest
    height error [m], steps at a limit; the smallest 3D clearance per body group [m] over
    every step (:class:`GroupClearance`, nan without the safety layer), the steps the 3D
    layer slowed and halted, and the distinct reasons it gave (first seen first)."""

    task_error: dict[str, float]
    min_point_clearance: float
    min_link_clearance: float
    max_height_error: float
    limited_steps: int
    optimize: bool
    clearance: GroupClearance = UNKNOWN_CLEARANCE
    slowed_steps: int = 0
    halted_steps: int = 0
    reasons: tuple[str, ...] = ()

    @property
    def min_clearance(self) -> float:
        return min(self.min_point_clearance, self.min_link_clearance)


def _objective_row(controller: JogController, q: np.ndarray) -> tuple[float, float, float]:
    if not controller.points:
        return math.nan, math.nan, math.nan
    terms = controller.objective_terms(q)
    h_star = controller.objective_function.h_star
    points = float(terms.point_clearance.min()) if terms.point_clearance.size else math.inf
    links = float(terms.link_clearance.min()) if terms.link_clearance.size else math.inf
    return points, links, float(np.abs(terms.heights - h_star).max())


def safety_row(report: SafetyReport | None) -> tuple:
    """What a run records of a step's 3D safety report: the groups' clearances [m]
    (:class:`GroupClearance`), the scale kept and the reason (nan, 1 and "" without a
    safety layer)."""
    if report is None:
        return (*UNKNOWN_CLEARANCE, 1.0, "")
    return (*report.clearance, report.scale, report.reason)


def final_safety_row(controller: JogController, q: np.ndarray) -> tuple:
    """:func:`safety_row` of the configuration a run ends at (no step from it)."""
    layer = controller.safety_layer
    if layer is None:
        return safety_row(None)
    return (*layer.clearance_at(q), 1.0, "")


def state_labels(controller: JogController) -> tuple[str, ...]:
    """Names of the stacked task states of ``controller`` (:attr:`JogStep.x`): its labels
    for developed-view tasks (one state value per coordinate); ``<frame>.x``, ``.y``, ``.z``,
    ``.axis_x``, ``.axis_y``, ``.axis_z`` for a :class:`MovingFrameTask`, whose state is
    the tool position and its jogged axis in frame b (its command is in the moving frame)."""
    labels: list[str] = []
    for task in controller.tasks:
        if isinstance(task, MovingFrameTask):
            labels += (f"{task.frames[0]}.{name}" for name in MOVING_FRAME_STATE)
        else:
            labels += task.labels
    return tuple(labels)


def task_states(
    controller: JogController, q: np.ndarray, previous: np.ndarray | None = None
) -> np.ndarray:
    """The task states (S,) of ``controller`` at ``q``, as :attr:`JogStep.x` gives them, l
    unwrapped near the ``previous`` states (S,). ``JogController.task_coordinates`` takes a
    ``previous`` of one value per coordinate (dim,) only: with larger states (a
    :class:`MovingFrameTask`, which does not use it) it is left out."""
    if previous is not None and np.shape(previous) != (controller.dim,):
        previous = None
    return controller.task_coordinates(q, previous=previous)


def _moving_frame_rate(state: np.ndarray, command: np.ndarray) -> np.ndarray:
    """d/dt of a :class:`MovingFrameTask` state [O, a] under ``command`` [v (3), w (2)] in
    F_f: O' = R_f v, a' = (R_f [w, 0]) x a."""
    rotation = moving_frame(state[3:])[0]
    turn = rotation @ np.array([command[3], command[4], 0.0])
    return np.concatenate([rotation @ command[:3], np.cross(turn, state[3:])])


def _moving_frame_path(start: np.ndarray, commands: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The states (T, 6) from ``start`` moved by each command (T - 1, 5) in F_f for its
    step [s] (one Runge-Kutta 4 step each, the axis kept a unit vector)."""
    out = np.empty((len(commands) + 1, 6))
    out[0] = state = np.array(start, dtype=float)
    for k, (command, h) in enumerate(zip(commands, steps, strict=True)):
        if command.any():
            k1 = _moving_frame_rate(state, command)
            k2 = _moving_frame_rate(state + 0.5 * h * k1, command)
            k3 = _moving_frame_rate(state + 0.5 * h * k2, command)
            k4 = _moving_frame_rate(state + h * k3, command)
            state = state + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            state[3:] /= np.linalg.norm(state[3:])
        out[k + 1] = state
    return out


def commanded_states(
    controller: JogController,
    x0: np.ndarray,
    commands: np.ndarray | list[np.ndarray],
    dt: float | np.ndarray,
) -> np.ndarray:
    """The task states (T, S) that the ``commands`` (T - 1, dim), each held for ``dt`` [s]
    (one period, or one per command), lead to from the states ``x0`` (S,): x0 plus the
    integral of the command for developed-view coordinates (and any task whose state has
    one value per coordinate); for a :class:`MovingFrameTask` the tool moved and turned in
    the moving frame F_f as commanded (eq. 7-10); nan where the states of ``x0`` do not
    fit the tasks. A command with fewer than dim values has rate 0 for the coordinates it
    leaves out (as a controller that takes the report's four coordinates for a task with
    more: the last ones are held)."""
    x0 = np.asarray(x0, dtype=float)
    rates = np.zeros((len(commands), controller.dim))
    for row, command in zip(rates, commands, strict=True):
        command = np.ravel(command)
        row[: command.size] = command  # a shorter command leaves the last coordinates still
    steps = np.broadcast_to(np.asarray(dt, dtype=float), (len(rates),))
    out = np.empty((len(rates) + 1, x0.size))
    column = offset = 0  # of the task's states in x0, of its coordinates in the commands
    for task in controller.tasks:
        dim = len(task.labels)
        size = 6 if isinstance(task, MovingFrameTask) else dim
        if column + size > x0.size:
            break
        start, rate = x0[column : column + size], rates[:, offset : offset + dim]
        if isinstance(task, MovingFrameTask):
            part = _moving_frame_path(start, rate, steps)
        else:
            part = start + np.vstack([np.zeros(dim), np.cumsum(rate * steps[:, None], axis=0)])
        out[:, column : column + size] = part
        column, offset = column + size, offset + dim
    if column != x0.size:  # states of tasks of unknown size
        out[:] = np.nan
    return out


class RunInterrupted(KeyboardInterrupt):
    """A :func:`run_scenario` interrupted (Ctrl-C, or a signal a program maps to it):
    ``run`` is what was played up to then (:class:`Run`, the instants whose step was
    finished), None when no instant was."""

    def __init__(self, run: Run | None) -> None:
        super().__init__()
        self.run = run


def run_scenario(
    scenario: Scenario, optimize: bool = True, robot: pin.RobotWrapper | None = None
) -> Run:
    """Play the scenario's script from its start pose (null-space term on or off). A
    KeyboardInterrupt during the play is a :class:`RunInterrupted` holding the run so far."""
    robot = robot or scenario.load_robot()
    controller = scenario.controller(robot, optimize=optimize)
    q = scenario.start_configuration(robot)
    dt = scenario.dt
    commands = [
        segment.xdot for segment in scenario.script for _ in range(round(segment.duration / dt))
    ]
    rows_q = [q]
    rows_x: list[np.ndarray] = []
    rows_obj: list[tuple[float, float, float]] = []
    sigma: list[float] = []
    limited: list[bool] = []
    rows_safety: list[tuple] = []
    rows: tuple[list, list, list, list, list] = (rows_x, rows_obj, sigma, limited, rows_safety)
    try:
        for xdot in commands:
            step = controller.step(q, xdot, dt)
            rows_safety.append(safety_row(step.safety))
            rows_x.append(step.x)
            rows_obj.append(_objective_row(controller, q))
            sigma.append(step.sigma_min)
            limited.append(step.limited)
            q = step.q
            rows_q.append(q)
    except KeyboardInterrupt:
        # the instants whose step is complete (the interrupt may fall between two appends)
        done = min(len(rows_q) - 1, *map(len, rows))
        partial = None
        if done:
            del rows_q[done:]
            for column in rows:
                del column[done:]
            partial = _run(controller, rows_q, *rows, commands[: done - 1], dt, optimize)
        raise RunInterrupted(partial) from None
    rows_x.append(task_states(controller, q, rows_x[-1] if rows_x else None))
    rows_obj.append(_objective_row(controller, q))
    sigma.append(sigma[-1] if sigma else math.nan)
    limited.append(False)
    rows_safety.append(final_safety_row(controller, q))
    return _run(controller, rows_q, *rows, commands, dt, optimize)


def _run(controller, rows_q, rows_x, rows_obj, sigma, limited, rows_safety, commands, dt, optimize):
    """The :class:`Run` of T recorded instants (every list of T rows; ``commands``: the
    T - 1 between them)."""
    x = np.array(rows_x)
    obj = np.array(rows_obj)
    return Run(
        times=dt * np.arange(len(rows_q)),
        q=np.array(rows_q),
        x=x,
        commanded=commanded_states(controller, x[0], commands, dt),
        labels=state_labels(controller),
        point_clearance=obj[:, 0],
        link_clearance=obj[:, 1],
        height_error=obj[:, 2],
        sigma_min=np.array(sigma),
        limited=np.array(limited),
        optimize=optimize,
        **safety_columns(rows_safety),
    )


def _holds_welds(name: str) -> bool:
    return "welds" in read_scenario_file(name)[0]


def jog_scenarios() -> tuple[str, ...]:
    """The shipped scenarios with a JOG script and no welds: those ``jog_demo.py`` and
    ``clearance_report.py`` play (:func:`load_jog_scenario`)."""
    return tuple(name for name in shipped_scenarios() if not _holds_welds(name))


def weld_scenarios() -> tuple[str, ...]:
    """The shipped scenarios with ``[[welds]]``: those ``inspect_weld.py`` inspects."""
    return tuple(name for name in shipped_scenarios() if _holds_welds(name))


def load_jog_scenario(path: str | Path) -> Scenario:
    """:func:`robin_pin.scenario.load_scenario` for a program that plays the JOG script: a
    weld scenario is refused naming ``scripts/inspect_weld.py``, the program for it."""
    raw, source = read_scenario_file(path)
    if "welds" in raw:
        raise ScenarioError(
            f"{source} is a weld scenario ([[welds]]): inspect its welds with "
            "scripts/inspect_weld.py; the JOG scenarios shipped: " + ", ".join(jog_scenarios())
        )
    return parse_scenario(raw, source)


def safety_columns(rows: list[tuple]) -> dict[str, Any]:
    """The :class:`Run` fields ``clearance``, ``safety_scale``, ``safety_reason`` from the
    :func:`safety_row` of each instant."""
    return {
        "clearance": np.array([row[:_GROUP_COUNT] for row in rows], dtype=float).reshape(
            -1, _GROUP_COUNT
        ),
        "safety_scale": np.array([row[_GROUP_COUNT] for row in rows], dtype=float),
        "safety_reason": tuple(row[_GROUP_COUNT + 1] for row in rows),
    }


def summarize(run: Run) -> RunSummary:
    """The numbers an operator checks after a run."""
    error = np.abs(run.x - run.commanded)
    clearance = UNKNOWN_CLEARANCE
    scale = np.ones(len(run.times)) if run.safety_scale is None else run.safety_scale
    if run.clearance is not None and run.clearance.size:
        clearance = GroupClearance(*(float(v) for v in np.min(run.clearance, axis=0)))
    return RunSummary(
        clearance=clearance,
        slowed_steps=int(np.sum(scale < 1.0)),
        halted_steps=int(np.sum(scale == 0.0)),
        reasons=tuple(dict.fromkeys(r.rsplit(" ", 2)[0] for r in run.safety_reason if r)),
        task_error={label: float(e) for label, e in zip(run.labels, error.max(0), strict=True)},
        min_point_clearance=float(np.min(run.point_clearance)),
        min_link_clearance=float(np.min(run.link_clearance)),
        max_height_error=float(np.max(run.height_error)),
        limited_steps=int(np.sum(run.limited)),
        optimize=run.optimize,
    )


def format_summaries(summaries: list[RunSummary]) -> str:
    """A small text table, one column per run (with / without the null-space term)."""
    heads = ["null-space on" if s.optimize else "null-space off" for s in summaries]
    rows = [
        (f"max task error {k}", [s.task_error[k] for s in summaries])
        for k in summaries[0].task_error
    ]
    rows += [
        ("min point clearance [m]", [s.min_point_clearance for s in summaries]),
        ("min link clearance [m]", [s.min_link_clearance for s in summaries]),
        ("max height error [m]", [s.max_height_error for s in summaries]),
        ("steps with a limit active", [s.limited_steps for s in summaries]),
        *(
            (f"min 3D clearance {group} [m]", [s.clearance[k] for s in summaries])
            for k, group in enumerate(GroupClearance._fields)
        ),
        ("steps slowed by the 3D layer", [s.slowed_steps for s in summaries]),
        ("steps halted by the 3D layer", [s.halted_steps for s in summaries]),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"{'':{width}}  " + "  ".join(f"{h:>15}" for h in heads)]
    for name, values in rows:
        cells = "  ".join(f"{v:>15d}" if isinstance(v, int) else f"{v:>15.3e}" for v in values)
        lines.append(f"{name:{width}}  {cells}")
    for s, head in zip(summaries, heads, strict=True):
        if s.reasons:
            lines.append(f"{head}: slowed or halted by {', '.join(s.reasons)}")
    return "\n".join(lines)


def write_csv(run: Run, path: str | Path) -> None:
    """time, every joint, the task coordinates, the clearances; one row per instant.
    Written atomically (:func:`robin_pin.output.write_rows`: a temporary file renamed over
    ``path``, a symlink there replaced, not followed); an :class:`OutputError` when it
    cannot be written."""
    n = run.q.shape[1]
    names = [label.split(".", 1)[1] if label.startswith("ee.") else label for label in run.labels]
    header = [
        "time",
        *(f"joint_{i + 1}" for i in range(n)),
        *names,
        "point_clearance",
        "link_clearance",
        *(f"clearance_{group}" for group in GroupClearance._fields),
        "safety_scale",
        "safety_reason",
    ]
    count = len(run.times)
    clearance = (
        run.clearance if run.clearance is not None else np.full((count, _GROUP_COUNT), np.nan)
    )
    scale = run.safety_scale if run.safety_scale is not None else np.ones(count)
    reasons = run.safety_reason or ("",) * count
    rows = (
        [
            run.times[i],
            *run.q[i],
            *run.x[i],
            run.point_clearance[i],
            run.link_clearance[i],
            *clearance[i],
            scale[i],
            reasons[i],
        ]
        for i in range(count)
    )
    write_rows(path, header, rows)
