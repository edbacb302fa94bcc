"""Scenarios as data: a TOML file with the pipe, the robot, the controller, obstacles, 3D
scene obstacles, the start pose and a JOG script. The format is documented in
``docs/scenario-format.md``.

``load_scenario("seed")`` loads a shipped scenario by name; any other string or path is a
file. Every key is checked: a missing or unknown key, a wrong type, a non-finite value or one
outside its documented physical range (:data:`CONTROLLER_RANGES` and the others, from
:mod:`robin_pin.checks`) raises :class:`ScenarioError` naming the key, the value, the range
and the file; so does a file that cannot be read or parsed (too large, not UTF-8, not TOML,
nested too deeply) and any error of the library while the scenario's robot, controller and
start are built.
"""

from __future__ import annotations

import math
import re
import reprlib
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.checks import (
    ANGLE,
    DAMPING,
    DURATION,
    FEEDBACK,
    GAIN,
    HEIGHT,
    LENGTH,
    MARGIN,
    PERIOD,
    POSITION,
    THRESHOLD,
    Range,
)
from robin_pin.exceptions import RobinError, ScenarioError, SingularityError
from robin_pin.jog import JogController, alternative_controller, conventional_controller
from robin_pin.model import PARAMETERS, VARIANTS, check_parameters, load
from robin_pin.model import RANGES as ROBOT_PARAMETER_RANGES
from robin_pin.plant import ENVELOPES, Inlet
from robin_pin.scene import DIRECTION, Box, Cylinder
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
    "envelope": str,
    "shape": str,
    "height": float,
}
#: An obstacle's ``shape``, the older key of its ``envelope`` (still read): the report's
#: circle or the exact inlet envelope (:attr:`robin_pin.plant.Inlet.envelope`).
SHAPES = {"circle": "circle", "inlet": "exact"}
#: Most control steps a scenario's script may take (its planned steps, :attr:`Scenario.steps`;
#: a scripted run takes exactly these): 20 min at dt = 4 ms. A scripted run keeps about 2.3 kB
#: per step (the runs with and without the null-space term, the CSV and the plots: measured
#: with /usr/bin/time on ``jog_demo.py --script``; 0.3 GB without steps), so that the longest
#: run stays under about 1 GB (a script of 300,000 steps peaked at 0.97 GB).
MAX_STEPS = 300_000
#: Largest scenario file read [bytes] (10,000 obstacles take about 0.6 MB).
MAX_FILE_BYTES = 16 * 1024 * 1024
#: Most ``[[obstacles]]``, ``[[scene]]`` tables and ``[[script]]`` segments of a scenario.
MAX_OBSTACLES = 10_000
MAX_SCENE = 1_000
MAX_SEGMENTS = 100_000
#: Range of a script command's entries: linear rates [m/s] and angular rates [rad/s].
COMMAND = Range(-10.0, 10.0, "m/s or rad/s")
#: The documented physical range of every number of a scenario file (docs/scenario-format.md).
#: The robot's: those of :func:`robin_pin.load` (``cells``: 1 .. 20, checked there).
ROBOT_RANGES: dict[str, Range] = dict(ROBOT_PARAMETER_RANGES)
#: Controller ranges; ``margin`` may also be 0 (the report's terms exactly).
CONTROLLER_RANGES: dict[str, Range] = {
    "h_star": HEIGHT,
    "height_weights": GAIN,
    "obstacle_weights": GAIN,
    "margin": MARGIN,
    "null_space_gain": GAIN,
    "feedback_gain": FEEDBACK,
    "damping_threshold": THRESHOLD,
    "max_damping": DAMPING,
    "dt": PERIOD,
    "joint_limit_gain": GAIN,
}
#: Obstacle ranges (checked by :class:`robin_pin.plant.Inlet`, named ``inlet <key>``).
OBSTACLE_RANGES: dict[str, Range] = {
    "l": POSITION,
    "z": POSITION,
    "radius": LENGTH,
    "weight": GAIN,
    "height": LENGTH,
}
#: Ranges of the entries of the ``[[scene]]`` vectors and numbers, and of ``robot.base``.
SCENE_RANGES: dict[str, Range] = {
    "center": POSITION,
    "size": LENGTH,
    "rpy": ANGLE,
    "axis": DIRECTION,
    "radius": LENGTH,
    "length": LENGTH,
}
BASE_RANGES: dict[str, Range] = {"xyz": POSITION, "rpy": ANGLE}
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
    obstacles: tuple[Inlet, ...]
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

    @property
    def steps(self) -> int:
        """The control steps of the script, its plan: each segment is played as
        ``round(duration / dt)`` steps (at most :data:`MAX_STEPS`, checked at load)."""
        return sum(round(segment.duration / self.dt) for segment in self.script)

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
        return start_for(controller, parameters, self.start, f"{self.source}: start", self.variant)


def _where(source: str, key: str) -> str:
    return f"{source}: {key}"


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 3, 8, 8
_SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 80, 80, 40


def show(value: Any) -> str:
    """``repr(value)`` cut short for a message (deep nesting, long strings, 400-digit ints)."""
    return _SHORT.repr(value)


def typed(
    source: str,
    key: str,
    value: Any,
    kind: type | tuple[type, ...],
    element: type | None = float,
    within: Range | None = None,
    *,
    zero: bool = False,
    check_range: bool = True,
) -> Any:
    """``value`` of ``key`` in file ``source`` checked to be of ``kind`` (an int is a float;
    a bool is not), finite if a float, a list's items of ``element`` (unchecked if None);
    a float (or each float item) in ``within`` when given (also exactly 0 with ``zero``;
    with ``check_range=False`` the range only names what an int too large for a float
    misses, and the caller checks it)."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        try:
            value = float(value)
        except OverflowError:  # an int of 400 digits
            limits = f"its range {within}" if within is not None else "the range of a float"
            raise ScenarioError(
                f"{_where(source, key)} = {show(value)} is outside {limits}"
            ) from None
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise ScenarioError(f"{_where(source, key)} must be {names}, got {show(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{_where(source, key)} must be finite, got {value!r}")
    if (
        isinstance(value, float)
        and within is not None
        and check_range
        and not (zero and value == 0.0)
        and not within.lower <= value <= within.upper
    ):
        also = " (or 0)" if zero else ""
        raise ScenarioError(
            f"{_where(source, key)} = {value!r} is outside its range {within}{also}"
        )
    if isinstance(value, list) and element is not None:
        return [
            typed(source, f"{key}[{i}]", v, element, None, within, zero=zero,
                  check_range=check_range)
            for i, v in enumerate(value)
        ]  # fmt: skip
    return value


def _table(source: str, key: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{_where(source, key)} must be a table, got {show(value)}")
    return value


def _no_unknown(source: str, key: str, table: dict, allowed) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"{_where(source, key)}: unknown key {show(unknown[0])}; valid: {', '.join(allowed)}"
        )


def _required(source: str, key: str, table: dict, name: str) -> Any:
    if name not in table:
        raise ScenarioError(f"{_where(source, key)}: missing key {name!r}")
    return table[name]


def _vector3(
    source: str, key: str, value: Any, within: Range | None = None, check_range: bool = True
) -> list[float]:
    """3 finite floats of ``key`` (each in ``within`` when given)."""
    if isinstance(value, list) and len(value) != 3:
        raise ScenarioError(f"{_where(source, key)} must have 3 values, got {len(value)}")
    return typed(source, key, value, list, within=within, check_range=check_range)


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
        np.array(_vector3(source, f"robot.base.{k}", table.get(k, [0.0, 0.0, 0.0]), BASE_RANGES[k]))
        for k in BASE_KEYS
    )
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _robot(source: str, raw: dict) -> tuple[str, dict[str, Any]]:
    table = dict(_table(source, "robot", raw))
    _no_unknown(source, "robot", table, ("variant", *PARAMETERS))
    variant = typed(source, "robot.variant", table.pop("variant", "full"), str)
    if variant not in VARIANTS:
        raise ScenarioError(f"{source}: robot.variant {show(variant)} is not one of {VARIANTS}")
    _required(source, "robot", table, "pipe_radius")
    base = _base(source, variant, table.pop("base")) if "base" in table else None
    params = {
        k: typed(source, f"robot.{k}", v, int if k == "cells" else float, None, ROBOT_RANGES.get(k))
        for k, v in table.items()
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
    options = {
        k: typed(
            source, f"controller.{k}", v, CONTROLLER_KEYS[k], float, CONTROLLER_RANGES.get(k),
            zero=k == "margin",
        )
        for k, v in table.items()
    }  # fmt: skip
    mode = options.pop("mode", "developed_view")
    if mode not in MODES:
        raise ScenarioError(
            f"{source}: controller.mode {show(mode)} is not one of {', '.join(MODES)}"
        )
    dt = options.pop("dt", 0.004)
    return mode, options, dt


def _envelope(source: str, key: str, table: dict[str, Any]) -> str:
    """The ``envelope`` of obstacle ``key``: its own (one of :data:`ENVELOPES`), or that
    of its ``shape`` (:data:`SHAPES`), or ``"circle"``; a ScenarioError if both keys are
    given and disagree."""
    found = []
    for name, choices in (("envelope", {e: e for e in ENVELOPES}), ("shape", SHAPES)):
        if name in table:
            value = typed(source, f"{key}.{name}", table[name], str)
            if value not in choices:
                raise ScenarioError(
                    f"{_where(source, key)}.{name} {show(value)} is not one of {', '.join(choices)}"
                )
            found.append(choices[value])
    if len(set(found)) > 1:
        raise ScenarioError(
            f"{_where(source, key)}: shape {show(table['shape'])} and envelope "
            f"{show(table['envelope'])} disagree (shape 'inlet' is envelope 'exact')"
        )
    return found[0] if found else "circle"


def _obstacles(source: str, raw: Any) -> tuple[Inlet, ...]:
    if not isinstance(raw, list):
        raise ScenarioError(f"{source}: obstacles must be an array of tables ([[obstacles]])")
    if len(raw) > MAX_OBSTACLES:
        raise ScenarioError(f"{source}: {len(raw)} obstacles; at most {MAX_OBSTACLES}")
    out = []
    for i, item in enumerate(raw):
        key = f"obstacles[{i}]"
        table = _table(source, key, item)
        _no_unknown(source, key, table, OBSTACLE_KEYS)
        values = {
            k: typed(
                source, f"{key}.{k}", _required(source, key, table, k), float, None,
                OBSTACLE_RANGES[k], check_range=False,
            )
            for k in ("l", "z", "radius")
        }  # fmt: skip
        for name in ("weight", "height"):  # the defaults of Inlet
            default = getattr(Inlet, name)
            values[name] = typed(
                source, f"{key}.{name}", table.get(name, default), float, None,
                OBSTACLE_RANGES[name], check_range=False,
            )  # fmt: skip
        envelope = _envelope(source, key, table)
        try:
            out.append(Inlet(**values, envelope=envelope))
        except RobinError as error:
            raise ScenarioError(f"{_where(source, key)}: {error}") from error
    return tuple(out)


def _scene(source: str, raw: Any) -> tuple[Box | Cylinder, ...]:
    """``[[scene]]`` tables: boxes and cylinders in frame 0, named ``<type>_<index>`` by
    default; names are unique and not those of the pipe and the inlets."""
    if not isinstance(raw, list):
        raise ScenarioError(f"{source}: scene must be an array of tables ([[scene]])")
    if len(raw) > MAX_SCENE:
        raise ScenarioError(f"{source}: {len(raw)} scene obstacles; at most {MAX_SCENE}")
    out: list[Box | Cylinder] = []
    names: dict[str, int] = {}
    for i, item in enumerate(raw):
        key = f"scene[{i}]"
        table = _table(source, key, item)
        kind = typed(source, f"{key}.type", _required(source, key, table, "type"), str)
        if kind not in SCENE_KEYS:
            raise ScenarioError(
                f"{_where(source, key)}.type {show(kind)} is not one of {', '.join(SCENE_KEYS)}"
            )
        required, optional = SCENE_KEYS[kind]
        _no_unknown(source, key, table, ("type", *required, *optional))
        for name in required:
            _required(source, key, table, name)
        values: dict[str, Any] = {}
        for name in (n for n in (*required, *optional) if n in table):
            where = f"{key}.{name}"
            within = SCENE_RANGES.get(name)  # checked by the scene classes
            if name in SCENE_VECTORS:
                values[name] = tuple(_vector3(source, where, table[name], within, False))
            elif name == "name":
                values[name] = typed(source, where, table[name], str)
            else:
                values[name] = typed(source, where, table[name], float, None, within,
                                     check_range=False)  # fmt: skip
        name = values.setdefault("name", f"{kind}_{i}")
        if not name or RESERVED_NAME.fullmatch(name):
            raise ScenarioError(
                f"{_where(source, key)}.name {show(name)} is not allowed: a non-empty name other "
                "than 'pipe' and 'inlet_<k>' (the main pipe and the inlets)"
            )
        if name in names:
            raise ScenarioError(
                f"{_where(source, key)}.name {show(name)} is already the name of "
                f"scene[{names[name]}]"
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
    if len(raw) > MAX_SEGMENTS:
        raise ScenarioError(f"{source}: {len(raw)} script segments; at most {MAX_SEGMENTS}")
    out = []
    for i, item in enumerate(raw):
        key = f"script[{i}]"
        table = _table(source, key, item)
        _no_unknown(source, key, table, ("duration", "xdot"))
        duration = typed(
            source, f"{key}.duration", _required(source, key, table, "duration"), float, None,
            DURATION, check_range=False,
        )  # fmt: skip
        if duration <= 0:
            raise ScenarioError(f"{_where(source, key)}.duration must be > 0, got {duration!r}")
        typed(source, f"{key}.duration", duration, float, None, DURATION)
        xdot = _required(source, key, table, "xdot")
        if isinstance(xdot, list) and not dim <= len(xdot) <= dim + extra:
            takes = f"{dim} or {dim + extra}" if extra else f"{dim}"
            raise ScenarioError(
                f"{_where(source, key)}.xdot has {len(xdot)} values; this mode takes {takes}"
            )
        xdot = typed(source, f"{key}.xdot", xdot, list, float, COMMAND)
        out.append(Segment(duration, np.array(xdot)))
    return tuple(out)


def _start(source: str, raw: Any) -> str | np.ndarray:
    table = _table(source, "start", raw)
    _no_unknown(source, "start", table, ("q",))
    q = _required(source, "start", table, "q")
    if isinstance(q, str) and q == "home":
        return "home"
    return np.array(typed(source, "start.q", q, list, float, ANGLE))


def read_scenario_file(path: str | Path) -> tuple[dict[str, Any], str]:
    """The parsed TOML tables of a shipped scenario name or a file, and its source name.
    Every way a file can fail to be a scenario's text is a :class:`ScenarioError` naming it:
    missing, a directory or device, unreadable, larger than :data:`MAX_FILE_BYTES`, not
    UTF-8, not TOML, nested too deeply, or holding an integer too long to read."""
    if not isinstance(path, str | PathLike):
        raise ScenarioError(f"scenario must be a name or a path, got {show(path)}")
    if isinstance(path, str) and path in shipped_scenarios():
        source = f"{path}.toml"
        data = resources.files("robin_pin.scenarios").joinpath(source).read_bytes()
    else:
        try:
            file = Path(path)
            source = str(file)
            regular = file.is_file()
        except (OSError, ValueError) as error:  # a NUL byte, a name too long
            raise ScenarioError(
                f"scenario {show(str(path))}: not a readable file: {error}"
            ) from None
        if not regular:
            raise ScenarioError(
                f"scenario {show(source)} is not a file nor a shipped scenario "
                f"({', '.join(shipped_scenarios())})"
            )
        try:
            with file.open("rb") as stream:
                data = stream.read(MAX_FILE_BYTES + 1)
        except OSError as error:
            raise ScenarioError(f"{source}: cannot be read: {error.strerror or error}") from None
        if len(data) > MAX_FILE_BYTES:
            raise ScenarioError(
                f"{source}: larger than {MAX_FILE_BYTES} bytes, the most a scenario file may have"
            )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{source}: not UTF-8 text (TOML is UTF-8): {error}") from None
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: not valid TOML: {error}") from None
    except RecursionError:
        raise ScenarioError(
            f"{source}: not valid TOML: arrays or tables nested too deeply"
        ) from None
    except (ValueError, OverflowError, MemoryError) as error:  # an int of over 4300 digits
        raise ScenarioError(f"{source}: not valid TOML: {show(str(error))}") from None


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


def overlap(a: Inlet, b: Inlet, pipe_radius: float) -> bool:
    """The two circles overlap on the pipe of radius ``pipe_radius`` [m] (l the short way
    round; touching is not overlapping)."""
    R = pipe_radius
    dl = (b.l - a.l + math.pi * R) % (2 * math.pi * R) - math.pi * R
    return math.hypot(dl, b.z - a.z) < b.radius + a.radius


#: More circles of a size class than this in one cell of its grid must overlap (their
#: areas, pi r^2 >= pi (r_c / 2)^2 each, would not fit in the cell grown by r_c: 24 r_c^2).
_CROWD = 40


class _Grid:
    """Circles of radius in (r_c / 2, r_c] hashed into cells of 2 r_c (a little more) in z
    and at least that in l (a whole number of columns round the pipe)."""

    def __init__(self, reach: float, circumference: float) -> None:
        self.size = 2.0 * reach * (1.0 + 1e-6)
        self.reach = reach
        self.columns = max(1, int(circumference // self.size))
        self.width = circumference / self.columns
        self.cells: dict[tuple[int, int], list[int]] = {}

    def column(self, shifted_l: float) -> int:
        return math.floor(shifted_l / self.width) % self.columns

    def add(self, index: int, shifted_l: float, z: float) -> bool:
        """Insert; False when the cell is now too crowded for disjoint circles."""
        cell = self.cells.setdefault((self.column(shifted_l), math.floor(z / self.size)), [])
        cell.append(index)
        return len(cell) <= _CROWD

    def near(self, shifted_l: float, z: float, radius: float):
        """Indices of the circles of this grid that a circle of ``radius`` at (l, z) may
        overlap (a superset)."""
        rho = (radius + self.reach) * (1.0 + 1e-6) + 1e-12
        c0 = math.floor((shifted_l - rho) / self.width)
        c1 = math.floor((shifted_l + rho) / self.width)
        columns = (
            range(self.columns)
            if c1 - c0 + 1 >= self.columns
            else [c % self.columns for c in range(c0, c1 + 1)]
        )
        rows = range(math.floor((z - rho) / self.size), math.floor((z + rho) / self.size) + 1)
        for c in columns:
            for r in rows:
                yield from self.cells.get((c, r), ())


def _overlapping_pairs(obstacles: Sequence[Inlet], R: float) -> list[tuple[int, int]] | None:
    """Every overlapping pair (j, i), j < i, of circles no wider than the pipe, or None when
    some grid cell is too crowded for the circles to be disjoint (so some pair overlaps).
    Each circle looks for partners among the circles of its own size class and the larger
    ones only, in a few cells: near-linear when no pair overlaps."""
    if not obstacles:
        return []
    largest = max(o.radius for o in obstacles)
    circumference = 2.0 * math.pi * R
    grids: dict[int, _Grid] = {}
    classes = []
    for i, o in enumerate(obstacles):
        k = max(0, math.floor(math.log2(largest / o.radius)))
        while largest / 2.0 ** (k + 1) >= o.radius and k < 1100:  # rounding of log2
            k += 1
        while k > 0 and largest / 2.0**k < o.radius:
            k -= 1
        classes.append(k)
        grid = grids.get(k)
        if grid is None:
            grid = grids[k] = _Grid(largest / 2.0**k, circumference)
        if not grid.add(i, o.l + math.pi * R, o.z):
            return None
    pairs = []
    for i, o in enumerate(obstacles):
        for k, grid in grids.items():
            if k > classes[i]:  # a smaller class: its circles look for this one
                continue
            for j in grid.near(o.l + math.pi * R, o.z, o.radius):
                if (k < classes[i] or j < i) and overlap(obstacles[j], o, R):
                    pairs.append((min(i, j), max(i, j)))
    return pairs


def first_overlap(obstacles: Sequence[Inlet], pipe_radius: float) -> tuple[int, int] | None:
    """The first pair (j, i) of overlapping circles (:func:`overlap`) in the order of a check
    of each obstacle i against the earlier ones j = 0 .. i - 1: the smallest i, then the
    smallest j; None if no two overlap. The circles must be no wider than the pipe.

    Near-linear: the circles are hashed into a grid per size class (a factor 2 in radius),
    each looks only at its neighbours of its own or a larger class. When the circles are so
    crowded that some pair must overlap, the first one is found by bisecting on the number
    of obstacles checked (n log n)."""
    R = float(pipe_radius)
    pairs = _overlapping_pairs(obstacles, R)
    if pairs is not None:
        return min(pairs, key=lambda p: (p[1], p[0])) if pairs else None
    lo, hi = 1, len(obstacles)  # obstacles[:hi] has an overlap, obstacles[:lo] has none
    while hi - lo > 1:
        mid = (lo + hi) // 2
        found = _overlapping_pairs(obstacles[:mid], R)
        if found is None or found:
            hi = mid
        else:
            lo = mid
    i = hi - 1
    j = next(j for j in range(i) if overlap(obstacles[j], obstacles[i], R))
    return j, i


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
