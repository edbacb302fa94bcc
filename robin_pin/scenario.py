"""Scenarios as data: a TOML file with the pipe, the robot, the controller, obstacles, 3D
scene obstacles, the start pose and a JOG script. The format is documented in
``docs/scenario-format.md``.

``load_scenario("seed")`` loads a shipped scenario by name; any other string or path is a
file. Every key is checked: a missing or unknown key, a wrong type or a non-finite value
raises :class:`ScenarioError` naming the key and the file.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import tomllib

from robin_pin.description import PARAMETERS, VARIANTS, check_parameters, load
from robin_pin.exceptions import RobinError, ScenarioError
from robin_pin.jog import JogController, alternative_controller, conventional_controller
from robin_pin.objective import CircularObstacle, InletObstacle
from robin_pin.scene import Box, Cylinder
from robin_pin.start import start_for

MODES: tuple[str, ...] = ("developed_view", "conventional", "alternative")
#: Task dimension of each controller mode.
MODE_DIMENSIONS = {"developed_view": 4, "conventional": 6, "alternative": 5}
#: Script commands of a mode may have these extra entries: developed_view's fifth, the tilt
#: rate [rad/s] (four entries: the report's command, tilt held).
MODE_EXTRA = {"developed_view": 1, "conventional": 0, "alternative": 0}
CONTROLLER_KEYS: dict[str, type | tuple[type, ...]] = {
    "mode": str,
    "frame": str,
    "h_star": float,
    "height_weights": (float, list),
    "obstacle_weights": (float, list),
    "margin": float,
    "null_space_gain": float,
    "feedback_gain": float,
    "damping_threshold": float,
    "max_damping": float,
    "dt": float,
    "joint_limit_gain": float,
}
OBSTACLE_KEYS = {
    "l": float,
    "z": float,
    "radius": float,
    "weight": float,
    "shape": str,
    "height": float,
}
#: Obstacle shapes of a scenario file: the report's circle or the exact inlet envelope.
SHAPES = {"circle": CircularObstacle, "inlet": InletObstacle}
#: Most control steps a scenario's script may take.
MAX_STEPS = 10_000_000
SECTIONS = (
    "name",
    "description",
    "robot",
    "controller",
    "obstacles",
    "scene",
    "start",
    "script",
)
#: Keys of ``[robot] base``: T_0^b, the alternative chain's base dh_0 in the world frame b.
BASE_KEYS = ("xyz", "rpy")
#: Keys of a ``[[scene]]`` table of each ``type``: (required, optional); vectors are 3 floats.
SCENE_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "box": (("center", "size"), ("rpy", "name")),
    "cylinder": (("center", "axis", "radius", "length"), ("name",)),
}
SCENE_TYPES = {"box": Box, "cylinder": Cylinder}
SCENE_VECTORS = ("center", "size", "rpy", "axis")
#: Names of the 3D environment objects that are not scene obstacles (robin_pin.clearance):
#: the main pipe and the inlets of the developed-view obstacles.
RESERVED_NAME = re.compile(r"pipe|inlet_\d+")


def shipped_scenarios() -> tuple[str, ...]:
    """Names of the scenarios that ship with robin_pin."""
    folder = resources.files("robin_pin.scenarios")
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


@dataclass(frozen=True)
class Segment:
    """One part of a JOG script: the command ``xdot`` (dim,) held for ``duration`` [s]."""

    duration: float
    xdot: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """A checked scenario. ``robot_parameters`` go to :func:`robin_pin.load` (``base`` as a
    ``pin.SE3``), ``controller_options`` to the controller of ``mode``; ``start`` is
    ``"home"`` or a configuration (n,) [rad]; ``dt`` the control period [s]; ``scene`` the
    3D-only obstacles (:class:`robin_pin.scene.Box`, :class:`robin_pin.scene.Cylinder`) in
    frame 0, given to the controller when it takes a ``scene`` keyword."""

    name: str
    description: str
    variant: str
    robot_parameters: dict[str, Any]
    mode: str
    controller_options: dict[str, Any]
    obstacles: tuple[CircularObstacle, ...]
    start: str | np.ndarray
    dt: float
    script: tuple[Segment, ...]
    source: str = field(default="")
    scene: tuple[Box | Cylinder, ...] = ()

    @property
    def pipe_radius(self) -> float:
        return float(self.robot_parameters["pipe_radius"])

    @property
    def duration(self) -> float:
        return float(sum(segment.duration for segment in self.script))

    def load_robot(self) -> pin.RobotWrapper:
        """The robot of this scenario."""
        return load(self.variant, **self.robot_parameters)

    def controller(self, robot: pin.RobotWrapper, **overrides: Any) -> JogController:
        """The controller of this scenario for ``robot`` (options may be overridden), with the
        :attr:`scene` obstacles."""
        options = {**self.controller_options, **overrides}
        if self.mode == "developed_view":
            factory: Callable[..., JogController] = JogController
            arguments: tuple = (robot, self.pipe_radius, self.obstacles)
        elif self.mode == "conventional":
            factory, arguments = conventional_controller, (robot, self.pipe_radius)
        else:  # the pipe of the scenario, not alternative_controller's placeholder
            factory, arguments = alternative_controller, (robot,)
            options.setdefault("pipe_radius", self.pipe_radius)
        options.setdefault("scene", self.scene)
        return factory(*arguments, **options)

    def start_configuration(
        self, robot: pin.RobotWrapper, controller: JogController | None = None
    ) -> np.ndarray:
        """The start configuration (n,) [rad], checked against the joint limits and in 3D
        (:func:`robin_pin.start.start_for`): ``start.q = "home"`` is the SRDF's home for the
        default robot and a computed start for any other pipe radius or lengths. The 3D
        check uses ``controller`` (default: this scenario's) and its safety layer."""
        model = robot.model
        if not isinstance(self.start, str):
            q = np.array(self.start)
            if q.shape != (model.nq,):
                raise ScenarioError(
                    f"{self.source}: start.q has {q.size} values, the robot {model.nq}"
                )
            bad = np.flatnonzero((q < model.lowerPositionLimit) | (q > model.upperPositionLimit))
            if bad.size:
                i = bad[0]
                raise ScenarioError(
                    f"{self.source}: start.q[{i}] = {float(q[i])!r} is outside the limits of "
                    f"joint_{i + 1} [{float(model.lowerPositionLimit[i])!r}, "
                    f"{float(model.upperPositionLimit[i])!r}]"
                )
        controller = self.controller(robot) if controller is None else controller
        parameters = {}
        if self.variant == "full":  # the robot may have other cells than the scenario says
            parameters = {**self.robot_parameters, "cells": (model.nq - 7) // 2}
        return start_for(controller, parameters, self.start, f"{self.source}: start")


def _where(source: str, key: str) -> str:
    return f"{source}: {key}"


def typed(
    source: str, key: str, value: Any, kind: type | tuple[type, ...], element: type | None = float
) -> Any:
    """``value`` of ``key`` in file ``source`` checked to be of ``kind`` (an int is a float;
    a bool is not), finite if a float, a list's items of ``element`` (unchecked if None)."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise ScenarioError(f"{_where(source, key)} must be {names}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{_where(source, key)} must be finite, got {value!r}")
    if isinstance(value, list) and element is not None:
        return [typed(source, f"{key}[{i}]", v, element) for i, v in enumerate(value)]
    return value


def _table(source: str, key: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{_where(source, key)} must be a table, got {value!r}")
    return value


def _no_unknown(source: str, key: str, table: dict, allowed) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"{_where(source, key)}: unknown key {unknown[0]!r}; valid: {', '.join(allowed)}"
        )


def _required(source: str, key: str, table: dict, name: str) -> Any:
    if name not in table:
        raise ScenarioError(f"{_where(source, key)}: missing key {name!r}")
    return table[name]


def _vector3(source: str, key: str, value: Any) -> list[float]:
    """3 finite floats of ``key``."""
    vector = typed(source, key, value, list)
    if len(vector) != 3:
        raise ScenarioError(f"{_where(source, key)} must have 3 values, got {len(vector)}")
    return vector


def _base(source: str, variant: str, raw: Any) -> pin.SE3:
    """``[robot] base = { xyz = [x, y, z], rpy = [r, p, y] }`` (both optional, zeros by
    default): T_0^b of the alternative chain (its base dh_0 in the world frame b), as the
    ``pin.SE3`` :func:`load` takes."""
    if variant != "alternative":
        raise ScenarioError(
            f"{source}: robot.base applies to robot.variant 'alternative' only (frame 0 of "
            f"{variant!r} is the world frame on the pipe axis)"
        )
    table = _table(source, "robot.base", raw)
    _no_unknown(source, "robot.base", table, BASE_KEYS)
    xyz, rpy = (
        np.array(_vector3(source, f"robot.base.{k}", table.get(k, [0.0, 0.0, 0.0])))
        for k in BASE_KEYS
    )
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _robot(source: str, raw: dict) -> tuple[str, dict[str, Any]]:
    table = dict(_table(source, "robot", raw))
    _no_unknown(source, "robot", table, ("variant", *PARAMETERS))
    variant = typed(source, "robot.variant", table.pop("variant", "full"), str)
    if variant not in VARIANTS:
        raise ScenarioError(f"{source}: robot.variant {variant!r} is not one of {VARIANTS}")
    _required(source, "robot", table, "pipe_radius")
    base = _base(source, variant, table.pop("base")) if "base" in table else None
    params = {
        k: typed(source, f"robot.{k}", v, int if k == "cells" else float) for k, v in table.items()
    }
    if base is not None:
        params["base"] = base
    try:
        check_parameters(variant, **params)
    except RobinError as error:
        raise ScenarioError(f"{source}: robot: {error}") from None
    return variant, params


def _controller(source: str, raw: dict) -> tuple[str, dict[str, Any], float]:
    table = dict(_table(source, "controller", raw))
    _no_unknown(source, "controller", table, CONTROLLER_KEYS)
    options = {k: typed(source, f"controller.{k}", v, CONTROLLER_KEYS[k]) for k, v in table.items()}
    mode = options.pop("mode", "developed_view")
    if mode not in MODES:
        raise ScenarioError(f"{source}: controller.mode {mode!r} is not one of {', '.join(MODES)}")
    dt = options.pop("dt", 0.004)
    if dt <= 0:
        raise ScenarioError(f"{source}: controller.dt must be > 0, got {dt!r}")
    return mode, options, dt


def _obstacles(source: str, raw: Any) -> tuple[CircularObstacle, ...]:
    if not isinstance(raw, list):
        raise ScenarioError(f"{source}: obstacles must be an array of tables ([[obstacles]])")
    out = []
    for i, item in enumerate(raw):
        key = f"obstacles[{i}]"
        table = _table(source, key, item)
        _no_unknown(source, key, table, OBSTACLE_KEYS)
        values = {
            k: typed(source, f"{key}.{k}", _required(source, key, table, k), float)
            for k in ("l", "z", "radius")
        }
        for name in ("weight", "height"):  # the defaults of CircularObstacle
            default = getattr(CircularObstacle, name)
            values[name] = typed(source, f"{key}.{name}", table.get(name, default), float)
        shape = typed(source, f"{key}.shape", table.get("shape", "circle"), str)
        if shape not in SHAPES:
            raise ScenarioError(
                f"{_where(source, key)}.shape {shape!r} is not one of {', '.join(SHAPES)}"
            )
        try:
            out.append(SHAPES[shape](**values))
        except RobinError as error:
            raise ScenarioError(f"{_where(source, key)}: {error}") from error
    return tuple(out)


def _scene(source: str, raw: Any) -> tuple[Box | Cylinder, ...]:
    """``[[scene]]`` tables: boxes and cylinders in frame 0, named ``<type>_<index>`` by
    default; names are unique and not those of the pipe and the inlets."""
    if not isinstance(raw, list):
        raise ScenarioError(f"{source}: scene must be an array of tables ([[scene]])")
    out: list[Box | Cylinder] = []
    names: dict[str, int] = {}
    for i, item in enumerate(raw):
        key = f"scene[{i}]"
        table = _table(source, key, item)
        kind = typed(source, f"{key}.type", _required(source, key, table, "type"), str)
        if kind not in SCENE_KEYS:
            raise ScenarioError(
                f"{_where(source, key)}.type {kind!r} is not one of {', '.join(SCENE_KEYS)}"
            )
        required, optional = SCENE_KEYS[kind]
        _no_unknown(source, key, table, ("type", *required, *optional))
        for name in required:
            _required(source, key, table, name)
        values: dict[str, Any] = {}
        for name in (n for n in (*required, *optional) if n in table):
            where = f"{key}.{name}"
            if name in SCENE_VECTORS:
                values[name] = tuple(_vector3(source, where, table[name]))
            else:
                values[name] = typed(source, where, table[name], str if name == "name" else float)
        name = values.setdefault("name", f"{kind}_{i}")
        if not name or RESERVED_NAME.fullmatch(name):
            raise ScenarioError(
                f"{_where(source, key)}.name {name!r} is not allowed: a non-empty name other "
                "than 'pipe' and 'inlet_<k>' (the main pipe and the inlets)"
            )
        if name in names:
            raise ScenarioError(
                f"{_where(source, key)}.name {name!r} is already the name of scene[{names[name]}]"
            )
        names[name] = i
        try:
            out.append(SCENE_TYPES[kind](**values))
        except RobinError as error:
            raise ScenarioError(f"{_where(source, key)}: {error}") from error
    return tuple(out)


def _script(source: str, raw: Any, dim: int, extra: int = 0) -> tuple[Segment, ...]:
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"{source}: script must be a non-empty array of tables ([[script]])")
    out = []
    for i, item in enumerate(raw):
        key = f"script[{i}]"
        table = _table(source, key, item)
        _no_unknown(source, key, table, ("duration", "xdot"))
        duration = typed(
            source, f"{key}.duration", _required(source, key, table, "duration"), float
        )
        if duration <= 0:
            raise ScenarioError(f"{_where(source, key)}.duration must be > 0, got {duration!r}")
        xdot = typed(source, f"{key}.xdot", _required(source, key, table, "xdot"), list)
        if not dim <= len(xdot) <= dim + extra:
            takes = f"{dim} or {dim + extra}" if extra else f"{dim}"
            raise ScenarioError(
                f"{_where(source, key)}.xdot has {len(xdot)} values; this mode takes {takes}"
            )
        out.append(Segment(duration, np.array(xdot)))
    return tuple(out)


def _start(source: str, raw: Any) -> str | np.ndarray:
    table = _table(source, "start", raw)
    _no_unknown(source, "start", table, ("q",))
    q = _required(source, "start", table, "q")
    if q == "home":
        return "home"
    return np.array(typed(source, "start.q", q, list))


def read_scenario_file(path: str | Path) -> tuple[dict[str, Any], str]:
    """The parsed TOML tables of a shipped scenario name or a file, and its source name."""
    if not isinstance(path, str | PathLike):
        raise ScenarioError(f"scenario must be a name or a path, got {path!r}")
    if isinstance(path, str) and path in shipped_scenarios():
        source = f"{path}.toml"
        text = resources.files("robin_pin.scenarios").joinpath(source).read_text()
    else:
        file = Path(path)
        source = str(file)
        if not file.is_file():
            raise ScenarioError(
                f"scenario {source!r} is not a file nor a shipped scenario "
                f"({', '.join(shipped_scenarios())})"
            )
        try:
            text = file.read_text(encoding="utf-8")
        except UnicodeDecodeError as error:
            raise ScenarioError(f"{source}: not UTF-8 text (TOML is UTF-8): {error}") from None
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: not valid TOML: {error}") from error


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
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario must be a table, got {raw!r}")
    _no_unknown(source, "top level", raw, SECTIONS)
    variant, robot = _robot(source, _required(source, "top level", raw, "robot"))
    mode, options, dt = _controller(source, raw.get("controller", {}))
    if mode == "developed_view" and variant != "full":
        raise ScenarioError(f"{source}: mode 'developed_view' needs robot.variant 'full'")
    if mode != "developed_view" and mode != variant:
        raise ScenarioError(f"{source}: mode {mode!r} needs robot.variant {mode!r}")
    obstacles = _obstacles(source, raw.get("obstacles", []))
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
        start=_start(source, raw.get("start", {"q": "home"})),
        dt=dt,
        script=_script(
            source,
            _required(source, "top level", raw, "script"),
            MODE_DIMENSIONS[mode],
            MODE_EXTRA[mode],
        ),
        source=source,
        scene=_scene(source, raw.get("scene", [])),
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
            f"{scenario.dt!r} s; at most {MAX_STEPS} steps"
        )


def _check_obstacles(source: str, scenario: Scenario) -> None:
    R = scenario.pipe_radius
    obstacles = scenario.obstacles
    for i, o in enumerate(obstacles):
        if o.radius > R:
            raise ScenarioError(
                f"{source}: obstacles[{i}].radius = {o.radius!r} m exceeds the pipe radius "
                f"{R!r} m (a branch inlet cannot be wider than the pipe)"
            )
        if abs(o.l) > math.pi * R * (1 + 1e-12):
            raise ScenarioError(
                f"{source}: obstacles[{i}].l = {o.l!r} m is outside [-pi R, pi R] = "
                f"[{-math.pi * R!r}, {math.pi * R!r}]"
            )
        for j in range(i):
            p = obstacles[j]
            dl = (o.l - p.l + math.pi * R) % (2 * math.pi * R) - math.pi * R
            if math.hypot(dl, o.z - p.z) < o.radius + p.radius:
                raise ScenarioError(f"{source}: obstacles[{j}] and obstacles[{i}] overlap")


def _check_start(source: str, scenario: Scenario) -> None:
    """The robot and the controller can be built, and the start pose is feasible: within
    the limits, its extremal points and its tool outside every obstacle."""
    try:
        robot = scenario.load_robot()
        controller = scenario.controller(robot)
    except RobinError as error:
        raise ScenarioError(f"{source}: {error}") from None
    q = scenario.start_configuration(robot)
    if not scenario.obstacles:
        return
    terms = controller.objective_terms(q)
    x = controller.task_coordinates(q)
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
