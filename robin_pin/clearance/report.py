"""The clearance report of a scenario's run (the program :mod:`robin_pin.programs.clearance`):
the exact 3D distances along the run next to what the developed-view objective believed,
per inlet, with the closest link (:func:`build_report`), and its text
(:func:`format_report`)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from robin_pin import inlet as inlet_math
from robin_pin.clearance.environment import PIPE, Environment
from robin_pin.clearance.model import ClearanceModel
from robin_pin.clearance.results import ClearanceTrace
from robin_pin.exceptions import ParameterError
from robin_pin.output import Batch
from robin_pin.plant import DEFAULT_INLET_HEIGHT, DEFAULT_PIPE_LENGTH
from robin_pin.runs import Run, RunInterrupted, run_scenario
from robin_pin.scenario import Scenario

#: How far [m] the main pipe must reach beyond every inlet (z +- its radius) and the robot's
#: collision geometry (:func:`needed_span`) at both ends.
PIPE_MARGIN = 0.05


@dataclass(frozen=True)
class Report:
    """Everything the report prints: the run, the 3D trace and the developed-view beliefs.

    ``dv_point`` / ``dv_link`` (T, obstacles): smallest developed-view clearance [m] of the
    extremal points / links to each circle; ``envelope_point`` (T, obstacles): the same
    points against the exact inlet envelope on the surface (robin_pin.inlet.clearance);
    ``lifted_point`` (T, obstacles): the points' exact 3D distance from the branch
    cylinder at their height h (the lifted envelope; link thickness not included);
    ``dv_tool`` / ``envelope_tool`` (T, obstacles): the jogged frame's origin (the tool,
    not one of the objective's points) to the circles / the exact envelopes.
    """

    scenario: Scenario
    run: Run
    trace: ClearanceTrace
    environment: Environment
    model: ClearanceModel
    dv_point: np.ndarray
    dv_link: np.ndarray
    envelope_point: np.ndarray
    lifted_point: np.ndarray
    dv_tool: np.ndarray
    envelope_tool: np.ndarray
    seconds_run: float
    seconds_3d: float


@dataclass
class Progress:
    """What a run of the program has computed so far (kept when it is interrupted or fails
    after the run: :func:`robin_pin.programs.clearance.save_progress`): the ``run`` (or the
    part of it played), the 3D ``trace``, the report ``text``; ``tried``: the files already
    saved or tried, ``batch`` what became of them; ``duration``: the scenario's [s]."""

    run: Run | None = None
    trace: ClearanceTrace | None = None
    text: str | None = None
    tried: set[Path] = field(default_factory=set)
    batch: Batch = field(default_factory=Batch)
    duration: float = math.nan


def needed_span(scenario: Scenario, robot: pin.RobotWrapper, qs) -> tuple[float, float]:
    """The z range [m] the main pipe must cover for the 3D distances to mean something:
    every inlet's z +- its radius and the robot's collision geometry (each geometry's
    bounding sphere) at the configurations ``qs`` (Q, n), widened by :data:`PIPE_MARGIN` at
    both ends."""
    lows = [o.z - o.radius for o in scenario.obstacles]
    highs = [o.z + o.radius for o in scenario.obstacles]
    model, geometry = robot.model, robot.collision_model
    data, geometry_data = model.createData(), pin.GeometryData(geometry)
    centres, radii = [], []
    for g in geometry.geometryObjects:
        g.geometry.computeLocalAABB()
        centres.append(np.asarray(g.geometry.aabb_center, dtype=float))
        radii.append(float(g.geometry.aabb_radius))
    for q in np.atleast_2d(qs):
        pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
        for placement, centre, radius in zip(geometry_data.oMg, centres, radii, strict=True):
            z = float((placement.act(centre))[2])
            lows.append(z - radius)
            highs.append(z + radius)
    return min(lows) - PIPE_MARGIN, max(highs) + PIPE_MARGIN


def check_pipe_length(pipe_length: float, span: tuple[float, float], what: str) -> None:
    """A ParameterError naming --pipe-length when the pipe, centred on z = 0, does not
    cover ``span`` (:func:`needed_span`; ``what``: of what it was computed)."""
    low, high = span
    needed = 2.0 * max(-low, high)
    if pipe_length < needed:
        raise ParameterError(
            f"--pipe-length {pipe_length:g} m: the pipe (centred on z = 0, z from "
            f"{-pipe_length / 2:g} to {pipe_length / 2:g} m) must cover z from {low:.3f} to "
            f"{high:.3f} m ({what}, {PIPE_MARGIN:g} m to spare): at least {needed:.3f} m"
        )


def build_report(
    scenario: Scenario,
    *,
    optimize: bool = True,
    inlet_height: float = DEFAULT_INLET_HEIGHT,
    pipe_length: float = DEFAULT_PIPE_LENGTH,
    progress: Progress | None = None,
) -> Report:
    """The report of ``scenario``'s run; ``progress`` (when given) receives the run and the
    3D trace as soon as they are computed (the part of the run played when it is
    interrupted). A pipe too short for the inlets and the start pose is refused before the
    run, one too short for the robot's geometry over the run after it (ParameterError)."""
    progress = Progress() if progress is None else progress
    progress.duration = scenario.duration
    robot = scenario.load_robot()
    environment = Environment.from_scenario(
        scenario, inlet_height=inlet_height, pipe_length=pipe_length
    )
    start_pose = scenario.start_configuration(robot)
    check_pipe_length(
        pipe_length,
        needed_span(scenario, robot, start_pose),
        "every inlet's z +- its radius and the robot's geometry at the start",
    )
    start = time.perf_counter()
    try:
        run = run_scenario(scenario, optimize=optimize, robot=robot)
    except RunInterrupted as interrupt:
        progress.run = interrupt.run
        raise
    progress.run = run
    seconds_run = time.perf_counter() - start
    check_pipe_length(
        pipe_length,
        needed_span(scenario, robot, run.q),
        "every inlet's z +- its radius and the robot's geometry over the run",
    )
    start = time.perf_counter()
    model = ClearanceModel(robot, environment)
    trace = model.along(run.q)
    progress.trace = trace
    seconds_3d = time.perf_counter() - start

    controller = scenario.controller(robot, optimize=optimize)
    m, T = len(scenario.obstacles), len(run.q)
    dv_point = np.full((T, m), math.inf)
    dv_link = np.full((T, m), math.inf)
    env_point = np.full((T, m), math.inf)
    lifted = np.full((T, m), math.inf)
    dv_tool = np.full((T, m), math.inf)
    env_tool = np.full((T, m), math.inf)
    labels = [label.split(".")[-1] for label in run.labels]
    if m and labels[:2] == ["l", "z"]:
        tool_l, tool_z = run.x[:, 0], run.x[:, 1]
        for j, o in enumerate(scenario.obstacles):
            dv_tool[:, j] = inlet_math.circle_clearance(
                tool_l, tool_z, o.l, o.z, o.radius, scenario.pipe_radius
            )
            env_tool[:, j] = inlet_math.clearance(
                tool_l, tool_z, o.l, o.z, o.radius, scenario.pipe_radius
            )
    if controller.points and m:
        R = scenario.pipe_radius
        for t, q in enumerate(run.q):
            terms = controller.objective_terms(q)
            dv_point[t] = terms.point_clearance.min(axis=0)
            if terms.link_clearance.size:
                dv_link[t] = terms.link_clearance.min(axis=0)
            l, z, h = terms.points.T
            for j, o in enumerate(scenario.obstacles):
                # on the surface, and at the points' own heights
                env_point[t, j] = inlet_math.clearance(l, z, o.l, o.z, o.radius, R).min()
                lifted[t, j] = inlet_math.clearance(l, z, o.l, o.z, o.radius, R, h).min()
    return Report(
        scenario,
        run,
        trace,
        environment,
        model,
        dv_point,
        dv_link,
        env_point,
        lifted,
        dv_tool,
        env_tool,
        seconds_run,
        seconds_3d,
    )


def _mm(value: float) -> str:
    return f"{1e3 * value:.1f}" if math.isfinite(value) else "-"


def format_report(report: Report) -> str:
    sc, run, trace = report.scenario, report.run, report.trace
    R = sc.pipe_radius
    lines = [
        f"scenario {sc.name!r} ({sc.source}): {len(run.times)} instants, {run.times[-1]:.2f} s, "
        f"dt {sc.dt} s, null-space {'on' if run.optimize else 'off'}",
        f"pipe R = {R} m; {len(sc.obstacles)} inlet(s), modelled in 3D as cylinders of height "
        f"{report.environment.inlets[0].height if sc.obstacles else DEFAULT_INLET_HEIGHT} m "
        "above the surface",
        f"run {report.seconds_run:.2f} s, 3D distances {report.seconds_3d:.2f} s "
        f"({1e6 * report.seconds_3d / len(run.times):.0f} us per instant)",
        "",
    ]
    if sc.obstacles:
        lines += [
            "inlets: circle model against the exact envelope (surface, z = z0)",
            f"{'':8} {'l [m]':>7} {'z [m]':>7} {'r [m]':>7} {'r/R':>5} "
            f"{'circle misses [mm]':>19} {'missed area':>11} {'circle safe above h [mm]':>25}",
        ]
        for j, o in enumerate(sc.obstacles):
            if o.radius > R:
                lines.append(f"inlet_{j}  r > R: no perpendicular branch")
                continue
            c = inlet_math.compare_circle(R, o.radius)
            lines.append(
                f"inlet_{j}  {o.l:7.3f} {o.z:7.3f} {o.radius:7.3f} {c.ratio:5.2f} "
                f"{1e3 * c.max_error:19.2f} {100 * c.missed_fraction:10.1f}% "
                f"{1e3 * c.crossover_height:25.1f}"
            )
        lines.append("")
    lines += [
        "smallest clearance over the run [mm]",
        "  dv: the developed view with circles; point / link: the objective's extremal points",
        "  and links (what it believed); tool: the jogged frame (not one of its points)",
        "  env: the same points / tool against the exact envelope on the surface (3D distance",
        "  of their foot on the surface from the branch); env h: the points at their height",
        "  (exact 3D distance of the point from the branch, link thickness not included)",
        "  3D: coal, every collision geometry of the robot; the closest link, and when",
        f"{'':10} {'dv point':>8} {'dv link':>8} {'dv tool':>8} {'env point':>9} "
        f"{'env h':>8} {'env tool':>8} {'3D':>8}  {'closest link':<18} {'t [s]':>6}",
    ]

    def row(name, j, d3, t, link):
        cols = slice(None) if j is None else j
        values = [
            report.dv_point[:, cols],
            report.dv_link[:, cols],
            report.dv_tool[:, cols],
            report.envelope_point[:, cols],
            report.lifted_point[:, cols],
            report.envelope_tool[:, cols],
        ]
        cells = [_mm(float(np.min(v)) if v.size else math.inf) for v in values]
        return (
            f"{name:10} {cells[0]:>8} {cells[1]:>8} {cells[2]:>8} {cells[3]:>9} {cells[4]:>8} "
            f"{cells[5]:>8} {_mm(d3[t]):>8}  {link:<18} {run.times[t]:6.2f}"
        )

    for j in range(len(sc.obstacles)):
        name = f"inlet_{j}"
        d3 = trace.to(name)
        t = int(np.argmin(d3))
        lines.append(row(name, j, d3, t, _closest_link(report, name, t)))
    if sc.obstacles:
        d3 = trace.inlet_distance
        t = int(np.argmin(d3))
        lines.append(row("all inlets", None, d3, t, _closest_link(report, None, t, inlets=True)))
    if PIPE in trace.obstacles:
        d3 = trace.to(PIPE)
        t = int(np.argmin(d3))
        lines.append(
            f"{PIPE:10} {'':62} {_mm(d3[t]):>8}  "
            f"{_closest_link(report, PIPE, t):<18} {run.times[t]:6.2f}"
        )
    t = int(np.argmin(trace.distance))
    lines += [
        "",
        f"smallest 3D clearance: {1e3 * trace.distance[t]:.1f} mm, link {trace.link[t]} to "
        f"{trace.obstacle[t]} at t = {run.times[t]:.2f} s"
        + ("  ** CONTACT **" if trace.distance[t] <= 0 else ""),
    ]
    if sc.obstacles:
        dv = min(float(np.min(run.point_clearance)), float(np.min(run.link_clearance)))
        d3_inlets = float(trace.inlet_distance.min())
        lines.append(
            f"inlets: the objective believed {1e3 * dv:.1f} mm (tool in the developed view "
            f"{1e3 * float(report.dv_tool.min()):.1f} mm), the 3D truth is {1e3 * d3_inlets:.1f} mm"
        )
    return "\n".join(lines)


def _closest_link(report: Report, obstacle: str | None, t: int, *, inlets: bool = False) -> str:
    """The link closest to ``obstacle`` (or to any inlet) at instant t (recomputed)."""
    c = report.model.distances(report.run.q[t])
    if inlets:
        names = [n for n in c.per_obstacle if n != PIPE]
        best = min(names, key=lambda n: c.per_obstacle[n])
        link, _ = c.closest_to(best)
        return f"{link} ({best})"
    assert obstacle is not None  # named unless inlets
    link, _ = c.closest_to(obstacle)
    return link
