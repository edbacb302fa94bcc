"""The 3D truth behind the developed view: exact clearances (coal) along a scenario's run.

    python scripts/clearance_report.py --scenario seed [--out DIR]
    robin-pin clearance --scenario seed [--out DIR]

Runs the scenario's JOG script (robin_pin.runs.run_scenario), computes the exact 3D
distances between the robot's collision geometry and the pipe and every branch inlet
(robin_pin.clearance) at every instant, and prints them next to what the developed-view
objective believed (its point and link clearances to the obstacle circles), per inlet, with
the closest link. With --out, writes trajectory.csv, clearance.csv and report.txt there
(checked writable before the run, written atomically, earlier ones overwritten only with
--force). A user error is one line on stderr and exit status 2. Ctrl-C (or SIGTERM,
SIGHUP) keeps what was computed: trajectory.csv of the run so far, clearance.csv once the
3D distances are done; one line says what was kept, exit status 130.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin

from robin_pin import inlet as inlet_math
from robin_pin.checks import LENGTH
from robin_pin.clearance import PIPE, ClearanceModel, ClearanceTrace, Environment
from robin_pin.exceptions import ParameterError, RobinError
from robin_pin.output import (
    Batch,
    ProgramParser,
    check_targets,
    ending_signals,
    error_line,
    fail,
    folder_exists,
    interrupt_taken,
    interrupted,
    number_flag,
    user_errors,
    write_atomic,
    write_rows,
)
from robin_pin.plant import DEFAULT_INLET_HEIGHT, DEFAULT_PIPE_LENGTH, PIPE_LENGTH
from robin_pin.runs import (
    Run,
    RunInterrupted,
    jog_scenarios,
    load_jog_scenario,
    run_scenario,
    write_csv,
)
from robin_pin.scenario import Scenario

PROG = "clearance_report.py"
#: The files --out receives.
OUT_FILES = ("trajectory.csv", "clearance.csv", "report.txt")
#: --inlet-height: the branch pipes' height above the surface, a length (1 mm to 10 m).
INLET_HEIGHT = LENGTH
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
    after the run: :func:`save_progress`): the ``run`` (or the part of it played), the 3D
    ``trace``, the report ``text``; ``tried``: the files already saved or tried, ``batch``
    what became of them; ``duration``: the scenario's [s]."""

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


def write_outputs(report: Report, folder: Path, text: str) -> list[Path]:
    """trajectory.csv, clearance.csv and report.txt in ``folder``, each written whatever
    became of the others; returns them, or an OutputError afterwards naming what could not
    be written."""
    progress = Progress(report.run, report.trace, text)
    save_progress(progress, folder)
    progress.batch.check()
    return progress.batch.written


def save_progress(progress: Progress, folder: Path) -> None:
    """Write into ``folder`` each result ``progress`` holds and has not saved or tried yet:
    trajectory.csv (the run), clearance.csv (the run and its 3D trace), report.txt (the
    text); a failure is kept in ``progress.batch``."""
    trajectory, clearance, report_txt = (folder / name for name in OUT_FILES)
    run, trace, text = progress.run, progress.trace, progress.text
    # each write is called only when it is ready (its results are not None)
    jobs = (
        (trajectory, run is not None, lambda: write_csv(cast(Run, run), trajectory)),
        (
            clearance,
            trace is not None,
            lambda: _write_clearance(cast(Run, run), cast(ClearanceTrace, trace), clearance),
        ),
        (report_txt, text is not None, lambda: write_atomic(report_txt, cast(str, text) + "\n")),
    )
    for path, ready, write in jobs:
        if ready and path not in progress.tried:
            progress.tried.add(path)
            progress.batch.save(path, write)


def _write_clearance(run: Run, trace: ClearanceTrace, path: Path) -> None:
    header = [
        "time",
        "dv_point_clearance",
        "dv_link_clearance",
        "clearance_3d",
        "inlet_clearance_3d",
        "closest_link",
        "closest_object",
        *(f"clearance_3d_{name}" for name in trace.obstacles),
    ]
    rows = (
        [
            time_s,
            run.point_clearance[t],
            run.link_clearance[t],
            trace.distance[t],
            trace.inlet_distance[t],
            trace.link[t],
            trace.obstacle[t],
            *trace.per_obstacle[t],
        ]
        for t, time_s in enumerate(run.times)
    )
    write_rows(path, header, rows)


def _parser(prog: str) -> ProgramParser:
    parser = ProgramParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenario",
        required=True,
        help=f"shipped JOG scenario ({', '.join(jog_scenarios())}) or TOML file (weld "
        "scenarios, with [[welds]]: scripts/inspect_weld.py)",
    )
    parser.add_argument(
        "--out", type=Path, help="folder for trajectory.csv, clearance.csv, report.txt"
    )
    parser.add_argument("--force", action="store_true", help="overwrite earlier results in --out")
    parser.add_argument(
        "--null-space",
        choices=("on", "off"),
        default="on",
        help="run with the null-space objective (default on)",
    )
    parser.add_argument(
        "--inlet-height",
        type=number_flag(INLET_HEIGHT, what="a length in metres"),
        default=DEFAULT_INLET_HEIGHT,
        help=f"height of the branch pipes above the surface [m], in {INLET_HEIGHT} "
        f"(default {DEFAULT_INLET_HEIGHT})",
    )
    parser.add_argument(
        "--pipe-length",
        type=number_flag(PIPE_LENGTH, what="a length in metres"),
        default=DEFAULT_PIPE_LENGTH,
        help=f"length of the main pipe [m], centred on z = 0, in {PIPE_LENGTH} "
        f"(default {DEFAULT_PIPE_LENGTH}); it must cover every inlet's z +- its radius and "
        f"the robot's collision geometry over the run, {PIPE_MARGIN:g} m to spare at each "
        "end (checked with the start pose before the run, with the whole run after it)",
    )
    return parser


def main(argv: list[str] | None = None, *, prog: str = PROG) -> int:
    """The program (``prog``: its name in messages); a user error is one line on stderr and
    exit status 2 (a bug keeps its traceback); an interrupt keeps what was computed, exit
    status 130."""
    args = _parser(prog).parse_args(argv)
    progress = Progress()
    with ending_signals():  # Ctrl-C, SIGTERM, SIGHUP: a KeyboardInterrupt
        try:
            with user_errors(prog):
                try:
                    _main(args, progress)
                except (RobinError, OSError) as error:  # after the run: keep it first
                    kept = _keep(args, progress) if args.out is not None else ""
                    if kept:
                        fail(prog, f"{error_line(error)}; {kept}")
                    raise
        except KeyboardInterrupt:
            interrupt_taken()
            try:
                kept = _keep(args, progress)
            except KeyboardInterrupt:
                kept = "interrupted again while saving"
            return interrupted(prog, kept or "nothing computed yet to keep")
    return 0


def _main(args, progress: Progress) -> None:
    if args.out is not None:
        folder_exists(args.out, "--out")
    scenario = load_jog_scenario(args.scenario)
    if args.out is not None:  # every file of the run, checked before it starts
        check_targets([args.out / name for name in OUT_FILES], force=args.force)
    report = build_report(
        scenario,
        optimize=args.null_space == "on",
        inlet_height=args.inlet_height,
        pipe_length=args.pipe_length,
        progress=progress,
    )
    progress.text = format_report(report)
    print(progress.text)
    if args.out is not None:
        save_progress(progress, args.out)
        if progress.batch.written:
            print(f"\nwrote {', '.join(map(str, progress.batch.written))}")
        progress.batch.check()


def _keep(args, progress: Progress) -> str:
    """Save what ``progress`` holds and --out has not received yet; what was kept, in
    words ("" when nothing had been computed)."""
    run = progress.run
    if run is None:
        return ""
    if args.out is None:
        return "nothing written (no --out)"
    save_progress(progress, args.out)
    written = [str(path) for path in progress.batch.written]
    missing = [path.name for path in (args.out / name for name in OUT_FILES)]
    missing = [name for name in missing if args.out / name not in progress.batch.written]
    text = f"kept {', '.join(written)}" if written else "nothing written"
    if progress.trace is None:
        text += f" (the run to t = {run.times[-1]:.2f} s of {progress.duration:.2f} s)"
    if missing:
        text += f"; not written: {', '.join(missing)}"
    if progress.batch.failed:
        text += f"; {progress.batch.failed[0]}"
    return text
