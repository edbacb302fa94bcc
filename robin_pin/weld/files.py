"""Weld files: weld scenarios read from TOML (:func:`load_weld_scenario`, with ``[[welds]]``
and ``[inspection]`` tables, format in ``docs/weld-format.md``) and the joint trajectory
written as CSV (:func:`write_trajectory`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robin_pin.checks import (
    DEGREES,
    DURATION,
    HEIGHT,
    LENGTH,
    PERIOD,
    POSITION,
    SPEED,
    Range,
)
from robin_pin.exceptions import ParameterError, RobinError, ScenarioError
from robin_pin.output import write_rows
from robin_pin.plant import Inlet
from robin_pin.scenario import parse_scenario, read_scenario_file, show, typed
from robin_pin.weld.bounds import (
    HEADING_TOLERANCE_DEG,
    MAX_APPROACH,
    MAX_PLANNED_STEPS,
    MAX_SAMPLES,
    _count,
)
from robin_pin.weld.geometry import (
    KINDS,
    PATTERNS,
    CircumferentialWeld,
    LongitudinalWeld,
    SaddleWeld,
    ScanPattern,
    Weld,
)
from robin_pin.weld.inspection import SETTINGS_RANGES, Inspection, InspectionSettings
from robin_pin.weld.path import _raster_samples
from robin_pin.weld.timing import heading_turn
from robin_pin.weld.tracking import PHASES


def write_trajectory(inspection: Inspection, path: str | Path) -> None:
    """The joint trajectory as CSV, one row per control instant: ``time`` [s], ``phase``
    (startup / inspect / transit), path parameter ``s`` [m], the joint positions [rad]
    and velocities [rad/s] (applied until the next row), the planned probe pose
    ``l_d, z_d, h_d, alpha_d`` and the achieved ``l, z, h, alpha`` [m, rad] (l unwrapped),
    and the developed-view ``clearance`` [m] of the chain; written atomically
    (:func:`robin_pin.output.write_rows`)."""
    tr = inspection.tracking
    names = inspection.joint_names
    header = [
        "time",
        "phase",
        "s",
        *names,
        *(f"{n}_velocity" for n in names),
        *("l_d", "z_d", "h_d", "alpha_d"),
        *("l", "z", "h", "alpha"),
        "clearance",
    ]
    clearance = inspection.clearances.minimum
    rows = (
        [
            tr.times[i],
            PHASES[int(tr.phase[i])],
            tr.s[i],
            *tr.q[i],
            *tr.qdot[i],
            *tr.target[i],
            *tr.achieved[i],
            clearance[i],
        ]
        for i in range(len(tr.times))
    )
    write_rows(path, header, rows)


#: Keys of a ``[[welds]]`` table and their TOML types.
WELD_KEYS: dict[str, type | tuple[type, ...]] = {
    "name": str,
    "kind": str,
    "z": float,
    "l_start": float,
    "l": float,
    "z_start": float,
    "z_end": float,
    "inlet": int,
    "branch_radius": float,
    "start_deg": float,
    "pattern": str,
    "band_width": float,
    "step": float,
    "height": float,
    "heading_deg": float,
    "standoff": float,
    "reverse": bool,
    "speed": float,
    "approach": list,
}
#: The range of each number of a ``[[welds]]`` table (``band_width`` and ``step``: raster).
WELD_RANGES: dict[str, Range] = {
    "z": POSITION,
    "l_start": POSITION,
    "l": POSITION,
    "z_start": POSITION,
    "z_end": POSITION,
    "branch_radius": LENGTH,
    "start_deg": DEGREES,
    "band_width": LENGTH,
    "step": LENGTH,
    "height": HEIGHT,
    "heading_deg": DEGREES,
    "standoff": POSITION,
    "speed": SPEED,
    "approach": POSITION,
}
#: Geometry keys of each kind: (required, optional).
KIND_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "circumferential": (("z",), ("l_start",)),
    "longitudinal": (("l", "z_start", "z_end"), ()),
    "saddle": ((), ("inlet", "l", "z", "branch_radius", "start_deg")),
}
COMMON_KEYS = (
    "name",
    "kind",
    "pattern",
    "band_width",
    "step",
    "height",
    "heading_deg",
    "standoff",
    "reverse",
    "speed",
    "approach",
)
#: Keys of the ``[inspection]`` table (lengths [m], times [s], angles [deg] where named).
INSPECTION_KEYS: dict[str, type] = {
    "speed": float,
    "transit_speed": float,
    "alpha_rate": float,
    "acceleration": float,
    "spacing": float,
    "position_tolerance": float,
    "heading_tolerance_deg": float,
    "bypass_clearance": float,
    "joint_speed_share": float,
    "clearance_3d_period": float,
}
#: The range of each number of the ``[inspection]`` table (all > 0 but
#: ``clearance_3d_period``, which may also be 0: no 3D check).
INSPECTION_RANGES: dict[str, Range] = {
    **{k: v for k, v in SETTINGS_RANGES.items() if k != "heading_tolerance"},
    "heading_tolerance_deg": HEADING_TOLERANCE_DEG,
}


@dataclass(frozen=True)
class WeldScenario:
    """A scenario with welds: the ``scenario`` (pipe, robot, controller, inlets, start), its
    ``welds`` and the inspection ``settings``."""

    scenario: Any
    welds: tuple[Weld, ...]
    settings: InspectionSettings
    source: str = ""

    def weld(self, name: str) -> Weld:
        """The weld called ``name`` (ScenarioError listing the names otherwise)."""
        for weld in self.welds:
            if weld.name == name:
                return weld
        raise ScenarioError(
            f"{self.source}: no weld {name!r}; welds: {', '.join(w.name for w in self.welds)}"
        )


def _settings(source: str, raw: Any) -> InspectionSettings:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: inspection must be a table, got {show(raw)}")
    unknown = sorted(set(raw) - set(INSPECTION_KEYS))
    if unknown:
        raise ScenarioError(
            f"{source}: inspection: unknown key {show(unknown[0])}; valid: "
            f"{', '.join(INSPECTION_KEYS)}"
        )
    values = {}
    for k, v in raw.items():
        value = typed(
            source, f"inspection.{k}", v, INSPECTION_KEYS[k], None, INSPECTION_RANGES[k],
            zero=k == "clearance_3d_period",
        )  # fmt: skip
        if value == 0.0 and k != "clearance_3d_period":
            raise ScenarioError(f"{source}: inspection.{k} must be > 0, got {value!r}")
        values[k] = value
    if "heading_tolerance_deg" in values:
        values["heading_tolerance"] = math.radians(values.pop("heading_tolerance_deg"))
    try:
        return InspectionSettings(**values)
    except RobinError as error:
        raise ScenarioError(f"{source}: inspection: {error}") from error


def _saddle_centre(where: str, v: dict[str, Any], obstacles) -> tuple[float, float, float]:
    """(l0, z0, r) of a saddle weld: an inlet's, or given as l, z and branch_radius."""
    explicit = [k for k in ("l", "z") if k in v]
    if "inlet" in v:
        if explicit:
            raise ScenarioError(f"{where}: give either inlet or l and z, not {explicit[0]!r} too")
        index = v["inlet"]
        if not 0 <= index < len(obstacles):
            raise ScenarioError(
                f"{where}.inlet = {show(index)} is not an obstacle index "
                f"(0 .. {len(obstacles) - 1})"
            )
        o = obstacles[index]
        return o.l, o.z, v.get("branch_radius", o.radius)
    missing = [k for k in ("l", "z", "branch_radius") if k not in v]
    if missing:
        raise ScenarioError(
            f"{where}: missing key {missing[0]!r} (a saddle weld needs inlet, or l, z and "
            "branch_radius)"
        )
    return v["l"], v["z"], v["branch_radius"]


def _weld(source: str, key: str, table: Any, obstacles: Sequence[Inlet]) -> Weld:
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: {key} must be a table, got {show(table)}")
    for name in ("name", "kind"):
        if name not in table:
            raise ScenarioError(f"{source}: {key}: missing key {name!r}")
    kind = typed(source, f"{key}.kind", table["kind"], str)
    if kind not in KINDS:
        raise ScenarioError(f"{source}: {key}.kind {show(kind)} is not one of {', '.join(KINDS)}")
    required, optional = KIND_KEYS[kind]
    allowed = (*COMMON_KEYS, *required, *optional)
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise ScenarioError(
            f"{source}: {key}: unknown key {show(unknown[0])} for a {kind} weld; valid: "
            f"{', '.join(allowed)}"
        )
    for name in required:
        if name not in table:
            raise ScenarioError(f"{source}: {key}: missing key {name!r} (a {kind} weld needs it)")
    v = {
        k: typed(source, f"{key}.{k}", x, WELD_KEYS[k], None, WELD_RANGES.get(k))
        for k, x in table.items()
        if k != "approach"
    }
    where = f"{source}: {key}"
    shape: type[CircumferentialWeld | LongitudinalWeld | SaddleWeld]
    args: tuple
    if kind == "circumferential":
        shape, args = CircumferentialWeld, (v["z"], v.get("l_start", 0.0))
    elif kind == "longitudinal":
        shape, args = LongitudinalWeld, (v["l"], v["z_start"], v["z_end"])
    else:
        shape, args = SaddleWeld, (*_saddle_centre(where, v, obstacles), v.get("start_deg"))
    approach = []
    if "approach" in table:
        points = typed(source, f"{key}.approach", table["approach"], list, element=None)
        if len(points) > MAX_APPROACH:
            raise ScenarioError(
                f"{source}: {key}.approach has {len(points)} points; at most {MAX_APPROACH}"
            )
        for i, point in enumerate(points):
            name = f"{key}.approach[{i}]"
            if not isinstance(point, list) or len(point) != 2:
                raise ScenarioError(f"{source}: {name} must be a pair [l, z], got {show(point)}")
            approach.append(
                tuple(
                    typed(source, f"{name}[{k}]", c, float, None, POSITION)
                    for k, c in enumerate(point)
                )
            )
    pattern = v.get("pattern", "along")
    if pattern not in PATTERNS:
        raise ScenarioError(f"{where}.pattern {show(pattern)} is not one of {', '.join(PATTERNS)}")
    if pattern == "raster":
        for name in ("band_width", "step"):
            if name not in v:
                raise ScenarioError(f"{where}: missing key {name!r} (a raster needs it)")
    elif "band_width" in v or "step" in v:
        name = "band_width" if "band_width" in v else "step"
        raise ScenarioError(f"{where}: key {name!r} applies to pattern 'raster' only")
    try:
        return Weld(
            name=v["name"],
            geometry=shape(*args),
            pattern=ScanPattern(pattern, v.get("band_width", 0.0), v.get("step", 0.0)),
            height=v.get("height", 0.03),
            heading=math.radians(v.get("heading_deg", 90.0)),
            standoff=v.get("standoff", 0.0),
            reverse=v.get("reverse", False),
            speed=v.get("speed"),
            approach=tuple(approach),
        )
    except RobinError as error:
        raise ScenarioError(f"{where}: {error}") from error


def load_weld_scenario(path: str | Path) -> WeldScenario:
    """Load a scenario with welds: a shipped name (e.g. ``"welds"``) or a TOML file. The
    ``[[welds]]`` and ``[inspection]`` tables are checked here, everything else by
    :mod:`robin_pin.scenario`; ``[[script]]`` is optional (a one-step hold when absent)."""
    raw, source = read_scenario_file(path)
    try:
        return _load(raw, source)
    except RecursionError:
        raise ScenarioError(f"{source}: values nested too deeply") from None


def _check_size(where: str, weld: Weld, scenario: Any, settings: InspectionSettings) -> None:
    """Refuse a weld whose path would have more than :data:`MAX_SAMPLES` samples or whose
    inspection more than :data:`MAX_PLANNED_STEPS` control steps (at least its path length
    at its speed), before anything is sampled."""
    R, spacing = scenario.pipe_radius, settings.spacing
    geometry = weld.geometry
    if isinstance(geometry, CircumferentialWeld):
        length = 2.0 * math.pi * R
    elif isinstance(geometry, LongitudinalWeld):
        length = geometry.z_end - geometry.z_start
    else:  # the saddle's perimeter: at most that of its bounding box
        length = 4.0 * (
            R * math.asin(min(1.0, geometry.branch_radius / R)) + geometry.branch_radius
        )
    travel = length
    try:
        if weld.pattern.kind == "raster":
            samples = _raster_samples(length, weld.pattern, spacing)
            travel += (math.floor(length / weld.pattern.step) + 2) * weld.pattern.band_width
            if not samples <= MAX_SAMPLES:
                raise ParameterError(
                    f"raster: {length:.6g} m of weld in strokes step = {weld.pattern.step!r} m "
                    f"apart over band_width = {weld.pattern.band_width!r} m, sampled every "
                    f"spacing = {spacing!r} m, is {samples:.3g} samples; at most {MAX_SAMPLES}"
                )
        else:
            _count("weld", length, spacing)
    except ParameterError as error:
        raise ScenarioError(f"{where}: {error}") from None
    speed = weld.speed or settings.speed
    steps = travel / speed / scenario.dt
    if not steps <= MAX_PLANNED_STEPS:
        raise ScenarioError(
            f"{where}: {travel:.6g} m of path at speed {speed!r} m/s takes at least "
            f"{travel / speed:.6g} s, {steps:.3g} control steps of dt = {scenario.dt!r} s; at "
            f"most {MAX_PLANNED_STEPS}"
        )
    turn = heading_turn(weld, R, scenario.obstacles, spacing)
    seconds = turn / settings.alpha_rate
    if not seconds / scenario.dt <= MAX_PLANNED_STEPS:
        raise ScenarioError(
            f"{where}: the probe heading turns {turn:.4g} rad along the weld; at the heading "
            f"rate alpha_rate = {settings.alpha_rate!r} rad/s that takes at least "
            f"{seconds:.6g} s, {seconds / scenario.dt:.3g} control steps of dt = "
            f"{scenario.dt!r} s; at most {MAX_PLANNED_STEPS}"
        )


def _hold(controller: object) -> float:
    """The duration [s] of the hold that stands for a missing ``[[script]]``: whole control
    periods of the file's ``controller.dt`` (default 4 ms), at least 1 ms (the smallest
    :data:`robin_pin.checks.DURATION`), so that it loads for any dt in ``PERIOD``; a dt that
    is not a number in range gives 4 ms (the controller.dt error is the one reported)."""
    dt = controller.get("dt", 0.004) if isinstance(controller, dict) else 0.004
    if isinstance(dt, bool) or not isinstance(dt, int | float):
        return 0.004
    if not PERIOD.lower <= dt <= PERIOD.upper:  # before float(): an int of 400 digits
        return 0.004
    dt = float(dt)
    steps = math.ceil(DURATION.lower / dt * (1.0 - 1e-9))
    if steps * dt < DURATION.lower:
        steps += 1
    return steps * dt


def _load(raw: dict[str, Any], source: str) -> WeldScenario:
    if "welds" not in raw:
        raise ScenarioError(f"{source}: top level: missing key 'welds' ([[welds]] tables)")
    welds_raw = raw.pop("welds")
    settings = _settings(source, raw.pop("inspection", {}))
    if not isinstance(welds_raw, list) or not welds_raw:
        raise ScenarioError(f"{source}: welds must be a non-empty array of tables ([[welds]])")
    controller = raw.get("controller", {})
    if (
        isinstance(controller, dict)
        and controller.get("mode", "developed_view") != "developed_view"
    ):
        raise ScenarioError(f"{source}: controller.mode must be 'developed_view' for welds")
    raw.setdefault("name", Path(source).stem)
    if "script" not in raw:
        raw["script"] = [{"duration": _hold(controller), "xdot": [0.0, 0.0, 0.0, 0.0]}]
    scenario = parse_scenario(raw, source)
    welds = tuple(
        _weld(source, f"welds[{i}]", table, scenario.obstacles) for i, table in enumerate(welds_raw)
    )
    for i, weld in enumerate(welds):
        _check_size(f"{source}: welds[{i}] ({weld.name!r})", weld, scenario, settings)
    names = [w.name for w in welds]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise ScenarioError(f"{source}: welds[{i}].name {name!r} is used twice")
    return WeldScenario(scenario, welds, settings, source)
