"""The parsers of a scenario file's sections, one table at a time: ``[robot]`` (and its
``base``), ``[controller]``, ``[[obstacles]]``, ``[[scene]]``, ``[[script]]`` and
``[start]``, each key checked (:mod:`robin_pin.scenario.values`) against
:mod:`robin_pin.scenario.schema`."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.checks import ANGLE, DURATION
from robin_pin.exceptions import RobinError, ScenarioError
from robin_pin.model import PARAMETERS, VARIANTS, check_parameters
from robin_pin.plant import ENVELOPES, Inlet
from robin_pin.scenario.scenario import Segment
from robin_pin.scenario.schema import (
    BASE_KEYS,
    BASE_RANGES,
    COMMAND,
    CONTROLLER_KEYS,
    CONTROLLER_RANGES,
    MAX_OBSTACLES,
    MAX_SCENE,
    MAX_SEGMENTS,
    MODES,
    OBSTACLE_KEYS,
    OBSTACLE_RANGES,
    RESERVED_NAME,
    ROBOT_RANGES,
    SCENE_KEYS,
    SCENE_RANGES,
    SCENE_TYPES,
    SCENE_VECTORS,
    SHAPES,
)
from robin_pin.scenario.values import (
    array_of_tables,
    as_table,
    located,
    no_unknown,
    required_key,
    show,
    typed,
    vector3,
)
from robin_pin.scene import Box, Cylinder


def _base(source: str, variant: str, raw: Any) -> pin.SE3:
    """``[robot] base = { xyz = [x, y, z], rpy = [r, p, y] }`` (both optional, zeros by
    default): T_0^b of the alternative chain (its base dh_0 in the world frame b), as the
    ``pin.SE3`` :func:`load` takes."""
    if variant != "alternative":
        raise ScenarioError(
            f"{source}: robot.base applies to robot.variant 'alternative' only (frame 0 of "
            f"{variant!r} is the world frame on the pipe axis)"
        )
    table = as_table(source, "robot.base", raw)
    no_unknown(source, "robot.base", table, BASE_KEYS)
    xyz, rpy = (
        np.array(vector3(source, f"robot.base.{k}", table.get(k, [0.0, 0.0, 0.0]), BASE_RANGES[k]))
        for k in BASE_KEYS
    )
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def parse_robot(source: str, raw: dict) -> tuple[str, dict[str, Any]]:
    """``[robot]``: its ``variant`` and the parameters :func:`robin_pin.load` takes."""
    table = dict(as_table(source, "robot", raw))
    no_unknown(source, "robot", table, ("variant", *PARAMETERS))
    variant = typed(source, "robot.variant", table.pop("variant", "full"), str)
    if variant not in VARIANTS:
        raise ScenarioError(f"{source}: robot.variant {show(variant)} is not one of {VARIANTS}")
    required_key(source, "robot", table, "pipe_radius")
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


def parse_controller(source: str, raw: dict) -> tuple[str, dict[str, Any], float]:
    """``[controller]``: its ``mode``, the controller's options and ``dt`` [s]."""
    table = dict(as_table(source, "controller", raw))
    no_unknown(source, "controller", table, CONTROLLER_KEYS)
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
                    f"{located(source, key)}.{name} {show(value)} is not one of "
                    f"{', '.join(choices)}"
                )
            found.append(choices[value])
    if len(set(found)) > 1:
        raise ScenarioError(
            f"{located(source, key)}: shape {show(table['shape'])} and envelope "
            f"{show(table['envelope'])} disagree (shape 'inlet' is envelope 'exact')"
        )
    return found[0] if found else "circle"


def parse_obstacles(source: str, raw: Any) -> tuple[Inlet, ...]:
    """``[[obstacles]]`` tables: the developed-view inlets."""
    out = []
    for _, key, table in array_of_tables(source, "obstacles", raw, MAX_OBSTACLES, "obstacles"):
        no_unknown(source, key, table, OBSTACLE_KEYS)
        values = {
            k: typed(
                source, f"{key}.{k}", required_key(source, key, table, k), float, None,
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
            raise ScenarioError(f"{located(source, key)}: {error}") from error
    return tuple(out)


def parse_scene(source: str, raw: Any) -> tuple[Box | Cylinder, ...]:
    """``[[scene]]`` tables: boxes and cylinders in frame 0, named ``<type>_<index>`` by
    default; names are unique and not those of the pipe and the inlets."""
    out: list[Box | Cylinder] = []
    names: dict[str, int] = {}
    for i, key, table in array_of_tables(source, "scene", raw, MAX_SCENE, "scene obstacles"):
        kind = typed(source, f"{key}.type", required_key(source, key, table, "type"), str)
        if kind not in SCENE_KEYS:
            raise ScenarioError(
                f"{located(source, key)}.type {show(kind)} is not one of {', '.join(SCENE_KEYS)}"
            )
        required, optional = SCENE_KEYS[kind]
        no_unknown(source, key, table, ("type", *required, *optional))
        for name in required:
            required_key(source, key, table, name)
        values: dict[str, Any] = {}
        for name in (n for n in (*required, *optional) if n in table):
            where = f"{key}.{name}"
            within = SCENE_RANGES.get(name)  # checked by the scene classes
            if name in SCENE_VECTORS:
                values[name] = tuple(vector3(source, where, table[name], within, False))
            elif name == "name":
                values[name] = typed(source, where, table[name], str)
            else:
                values[name] = typed(source, where, table[name], float, None, within,
                                     check_range=False)  # fmt: skip
        name = values.setdefault("name", f"{kind}_{i}")
        if not name or RESERVED_NAME.fullmatch(name):
            raise ScenarioError(
                f"{located(source, key)}.name {show(name)} is not allowed: a non-empty name other "
                "than 'pipe' and 'inlet_<k>' (the main pipe and the inlets)"
            )
        if name in names:
            raise ScenarioError(
                f"{located(source, key)}.name {show(name)} is already the name of "
                f"scene[{names[name]}]"
            )
        names[name] = i
        try:
            out.append(SCENE_TYPES[kind](**values))
        except RobinError as error:
            raise ScenarioError(f"{located(source, key)}: {error}") from error
    return tuple(out)


def parse_script(source: str, raw: Any, dim: int, extra: int = 0) -> tuple[Segment, ...]:
    """``[[script]]`` tables: commands of ``dim`` entries (or ``dim + extra``)."""
    out = []
    segments = array_of_tables(source, "script", raw, MAX_SEGMENTS, "script segments", True)
    for _, key, table in segments:
        no_unknown(source, key, table, ("duration", "xdot"))
        duration = typed(
            source, f"{key}.duration", required_key(source, key, table, "duration"), float, None,
            DURATION, check_range=False,
        )  # fmt: skip
        if duration <= 0:
            raise ScenarioError(f"{located(source, key)}.duration must be > 0, got {duration!r}")
        typed(source, f"{key}.duration", duration, float, None, DURATION)
        xdot = required_key(source, key, table, "xdot")
        if isinstance(xdot, list) and not dim <= len(xdot) <= dim + extra:
            takes = f"{dim} or {dim + extra}" if extra else f"{dim}"
            raise ScenarioError(
                f"{located(source, key)}.xdot has {len(xdot)} values; this mode takes {takes}"
            )
        xdot = typed(source, f"{key}.xdot", xdot, list, float, COMMAND)
        out.append(Segment(duration, np.array(xdot)))
    return tuple(out)


def parse_start(source: str, raw: Any) -> str | np.ndarray:
    """``[start]``: ``q = "home"`` or a configuration [rad]."""
    table = as_table(source, "start", raw)
    no_unknown(source, "start", table, ("q",))
    q = required_key(source, "start", table, "q")
    if isinstance(q, str) and q == "home":
        return "home"
    return np.array(typed(source, "start.q", q, list, float, ANGLE))
