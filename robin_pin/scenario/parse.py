"""A scenario from its file (:func:`load_scenario`) or its tables (:func:`parse_scenario`):
the sections parsed (:mod:`robin_pin.scenario.sections`), then checked together: the
script against ``dt`` and :data:`MAX_STEPS`, the obstacles against the pipe and each other,
and the robot, controller and start pose built and feasible."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from robin_pin.exceptions import RobinError, ScenarioError, SingularityError
from robin_pin.scenario.file import read_scenario_file
from robin_pin.scenario.overlaps import first_overlap
from robin_pin.scenario.scenario import Scenario
from robin_pin.scenario.schema import MAX_STEPS, MODE_DIMENSIONS, MODE_EXTRA, SECTIONS
from robin_pin.scenario.sections import (
    parse_controller,
    parse_obstacles,
    parse_robot,
    parse_scene,
    parse_script,
    parse_start,
)
from robin_pin.scenario.values import no_unknown, required_key, show, typed


def load_scenario(path: str | Path) -> Scenario:
    """Load and check a scenario: a shipped name (:func:`shipped_scenarios`) or a TOML file.
    A file with ``[[welds]]`` is a weld scenario: load it with
    :func:`robin_pin.weld.load_weld_scenario`."""
    raw, source = read_scenario_file(path)
    if "welds" in raw:
        raise ScenarioError(
            f"{source} is a weld scenario ([[welds]]): load it with "
            "robin_pin.weld.load_weld_scenario"
        )
    return parse_scenario(raw, source)


def parse_scenario(raw: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Check and build a scenario from its parsed TOML tables ``raw`` (what
    ``tomllib.loads`` gives); ``source`` names it in the errors and is the default name."""
    try:
        return _parse(raw, source)
    except RecursionError:
        raise ScenarioError(f"{source}: values nested too deeply") from None


def _parse(raw: dict[str, Any], source: str) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario must be a table, got {show(raw)}")
    no_unknown(source, "top level", raw, SECTIONS)
    variant, robot = parse_robot(source, required_key(source, "top level", raw, "robot"))
    mode, options, dt = parse_controller(source, raw.get("controller", {}))
    if mode == "developed_view" and variant != "full":
        raise ScenarioError(f"{source}: mode 'developed_view' needs robot.variant 'full'")
    if mode != "developed_view" and mode != variant:
        raise ScenarioError(f"{source}: mode {mode!r} needs robot.variant {mode!r}")
    obstacles = parse_obstacles(source, raw.get("obstacles", []))
    if obstacles and mode != "developed_view":
        raise ScenarioError(f"{source}: obstacles apply to mode 'developed_view' only")
    scenario = Scenario(
        name=typed(source, "name", raw.get("name", Path(source).stem), str),
        description=typed(source, "description", raw.get("description", ""), str),
        variant=variant,
        robot_parameters={"pipe_radius": robot.pop("pipe_radius"), **robot},
        mode=mode,
        controller_options=options,
        obstacles=obstacles,
        start=parse_start(source, raw.get("start", {"q": "home"})),
        dt=dt,
        script=parse_script(
            source,
            required_key(source, "top level", raw, "script"),
            MODE_DIMENSIONS[mode],
            MODE_EXTRA[mode],
        ),
        source=source,
        scene=parse_scene(source, raw.get("scene", [])),
    )
    _check_script(source, scenario)
    _check_obstacles(source, scenario)
    _check_start(source, scenario)
    return scenario


def _check_script(source: str, scenario: Scenario) -> None:
    """Each segment is played as round(duration / dt) steps (runs.run_scenario): refuse a
    segment that would be dropped or whose length would change by more than 1 %."""
    total = 0.0
    for i, segment in enumerate(scenario.script):
        steps = segment.duration / scenario.dt
        played = round(steps) * scenario.dt
        if round(steps) < 1 or abs(played - segment.duration) > 0.01 * segment.duration:
            raise ScenarioError(
                f"{source}: script[{i}].duration = {segment.duration!r} s would be played as "
                f"{played!r} s in steps of dt = {scenario.dt!r} s"
            )
        total += steps
    if total > MAX_STEPS:
        raise ScenarioError(
            f"{source}: script duration {scenario.duration!r} s is {total:.3g} steps of "
            f"controller.dt = {scenario.dt!r} s; at most {MAX_STEPS} steps "
            f"({MAX_STEPS * scenario.dt:g} s at this dt)"
        )


def _check_obstacles(source: str, scenario: Scenario) -> None:
    """Each obstacle no wider than the pipe, its l within [-pi R, pi R], and no two of them
    overlapping: the first obstacle (in file order) that fails is named, with the first
    earlier one it overlaps (:func:`first_overlap`)."""
    R = scenario.pipe_radius
    obstacles = scenario.obstacles
    bad = len(obstacles)  # the first obstacle too wide or off the pipe
    for i, o in enumerate(obstacles):
        if o.radius > R or abs(o.l) > math.pi * R * (1 + 1e-12):
            bad = i
            break
    pair = first_overlap(obstacles[:bad], R)
    if pair is not None:
        j, i = pair
        raise ScenarioError(f"{source}: obstacles[{j}] and obstacles[{i}] overlap")
    if bad < len(obstacles):
        o = obstacles[bad]
        if o.radius > R:
            raise ScenarioError(
                f"{source}: obstacles[{bad}].radius = {o.radius!r} m exceeds the pipe radius "
                f"{R!r} m (a branch inlet cannot be wider than the pipe)"
            )
        raise ScenarioError(
            f"{source}: obstacles[{bad}].l = {o.l!r} m is outside [-pi R, pi R] = "
            f"[{-math.pi * R!r}, {math.pi * R!r}]"
        )


def _check_start(source: str, scenario: Scenario) -> None:
    """The robot and the controller can be built, the task is defined at the start and the
    start pose is feasible: within the limits, its extremal points and its tool outside
    every obstacle. Any error of the library on the way is a ScenarioError naming the file
    (and the controller key it is about, where one is named in it)."""
    try:
        robot = scenario.load_robot()
    except RobinError as error:
        raise ScenarioError(f"{source}: robot: {error}") from None
    try:
        controller = scenario.controller(robot)
    except RobinError as error:
        raise ScenarioError(f"{source}: {_controller_key(scenario, error)}: {error}") from None
    try:
        q = scenario.start_configuration(robot, controller)
        x = controller.task_coordinates(q)
    except ScenarioError:
        raise
    except RobinError as error:
        if isinstance(error, SingularityError) and "task frame" in str(error):
            frame = scenario.controller_options.get("frame", "ee")
            raise ScenarioError(
                f"{source}: controller.frame = {show(frame)}: the task is undefined at the "
                f"start ({error})"
            ) from None
        raise ScenarioError(f"{source}: start: {error}") from None
    if not scenario.obstacles:
        return
    try:
        terms = controller.objective_terms(q)
    except RobinError as error:
        raise ScenarioError(f"{source}: start: {error}") from None
    R = scenario.pipe_radius
    for j, o in enumerate(scenario.obstacles):
        inside = np.flatnonzero(terms.point_clearance[:, j] < 0)
        if inside.size:
            raise ScenarioError(
                f"{source}: start: extremal point {controller.points[inside[0]]} is inside "
                f"obstacles[{j}]"
            )
        dl = (x[0] - o.l + math.pi * R) % (2 * math.pi * R) - math.pi * R
        if math.hypot(dl, x[1] - o.z) < o.radius:
            raise ScenarioError(f"{source}: start: the tool is inside obstacles[{j}]")


def _controller_key(scenario: Scenario, error: Exception) -> str:
    """``controller.<key>`` of the first key of the scenario's controller that ``error``
    names, else ``controller``."""
    message = str(error)
    for key in scenario.controller_options:
        if re.search(rf"\b{re.escape(key)}\b", message):
            return f"controller.{key}"
    return "controller"
