"""Running a scenario's JOG script headless: trajectory, CSV and summary."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from robin_pin.jog import JogController
from robin_pin.scenario import Scenario


@dataclass(frozen=True)
class Run:
    """A played JOG script, one row per control instant (T rows).

    ``times`` (T,) [s]; ``q`` (T, n) [rad]; ``x`` (T, dim) task coordinates (l unwrapped);
    ``commanded`` (T, dim) x(0) + the integral of the command; ``labels`` the task
    coordinates; ``point_clearance``, ``link_clearance`` (T,) smallest developed-view
    clearance [m] of the extremal points / links to the obstacles (inf without obstacles,
    nan without extremal points); ``height_error`` (T,) largest |h_i - h*| [m];
    ``sigma_min`` (T,); ``limited`` (T,) a velocity or position limit acted.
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


@dataclass(frozen=True)
class RunSummary:
    """Largest task error per coordinate, smallest clearances [m], largest height error [m]."""

    task_error: dict[str, float]
    min_point_clearance: float
    min_link_clearance: float
    max_height_error: float
    limited_steps: int
    optimize: bool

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


def run_scenario(
    scenario: Scenario, optimize: bool = True, robot: pin.RobotWrapper | None = None
) -> Run:
    """Play the scenario's script from its start pose (null-space term on or off)."""
    robot = robot or scenario.load_robot()
    controller = scenario.controller(robot, optimize=optimize)
    q = scenario.start_configuration(robot)
    dt = scenario.dt
    commands = [
        segment.xdot for segment in scenario.script for _ in range(round(segment.duration / dt))
    ]
    rows_q, rows_x, rows_obj, sigma, limited = [q], [], [], [], []
    for xdot in commands:
        step = controller.step(q, xdot, dt)
        rows_x.append(step.x)
        rows_obj.append(_objective_row(controller, q))
        sigma.append(step.sigma_min)
        limited.append(step.velocity_limited or step.position_limited)
        q = step.q
        rows_q.append(q)
    rows_x.append(controller.task_coordinates(q, previous=rows_x[-1] if rows_x else None))
    rows_obj.append(_objective_row(controller, q))
    sigma.append(sigma[-1] if sigma else math.nan)
    limited.append(False)
    x = np.array(rows_x)
    integral = np.vstack([np.zeros(controller.dim), np.cumsum(np.array(commands) * dt, axis=0)])
    obj = np.array(rows_obj)
    return Run(
        times=dt * np.arange(len(rows_q)),
        q=np.array(rows_q),
        x=x,
        commanded=x[0] + integral,
        labels=controller.labels,
        point_clearance=obj[:, 0],
        link_clearance=obj[:, 1],
        height_error=obj[:, 2],
        sigma_min=np.array(sigma),
        limited=np.array(limited),
        optimize=optimize,
    )


def summarize(run: Run) -> RunSummary:
    """The numbers an operator checks after a run."""
    error = np.abs(run.x - run.commanded)
    return RunSummary(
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
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"{'':{width}}  " + "  ".join(f"{h:>15}" for h in heads)]
    for name, values in rows:
        cells = "  ".join(f"{v:>15d}" if isinstance(v, int) else f"{v:>15.3e}" for v in values)
        lines.append(f"{name:{width}}  {cells}")
    return "\n".join(lines)


def write_csv(run: Run, path: str | Path) -> None:
    """time, every joint, the task coordinates, the clearances; one row per instant."""
    n = run.q.shape[1]
    names = [label.split(".", 1)[1] if label.startswith("ee.") else label for label in run.labels]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "time",
                *(f"joint_{i + 1}" for i in range(n)),
                *names,
                "point_clearance",
                "link_clearance",
            ]
        )
        for i in range(len(run.times)):
            writer.writerow(
                [
                    repr(float(run.times[i])),
                    *map(repr, map(float, run.q[i])),
                    *map(repr, map(float, run.x[i])),
                    repr(float(run.point_clearance[i])),
                    repr(float(run.link_clearance[i])),
                ]
            )
