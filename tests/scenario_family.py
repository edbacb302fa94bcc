"""A seeded family of JOG scenarios for tests: pipes DN 150 to DN 800, the robot scaled to the
pipe, branch inlets within the arm's reach, four kinds of script.

Every scenario is a dictionary of the TOML tables that :func:`robin_pin.scenario.
parse_scenario` reads (sections name, description, robot, controller, obstacles, start,
script; see docs/scenario-format.md) and passes its checks::

    raws = family(seed=3, count=20)
    scenarios = [parse_scenario(raw, raw["name"]) for raw in raws]
    write_toml(raws[0], tmp_path / "case.toml")

- The pipe: R = OD / 2 with the real outer diameter of the DN (:data:`OUTER_DIAMETER`).
- The robot: every default length of :func:`robin_pin.default_parameters` (L1 .. L7, the
  pipe radius 0.203 m) times k = R / 0.203, so the robot and its pipe are the default ones
  scaled by k (L1 > R holds); the linear command speeds, h* and the margin scale with k.
- The start: ``q = "home"`` (the library computes the start of a non-default robot); the
  inlets are placed clear of the start pose (:func:`start_geometry`).
- The inlets (developed_view mode only; the checks refuse obstacles in the other modes): 1
  to 5 of r / R in [0.1, 0.7], at |z| in [0.15 k, 0.9 k] (and at least 0.06 k clear of the
  rail ring at z = 0), l anywhere in (-pi R, pi R]; some straddle the seam l = +-pi R, some
  sit on the commanded path of the tool; where the scenario format takes an inlet
  ``height``, half of them get one in [0.04 k, 0.5 k] (the others keep 0.5 m). A layout
  is re-drawn until it passes the checks of the library (no two inlets overlap, the
  start's extremal points and tool are outside every inlet; :func:`scenario` runs
  ``parse_scenario`` on each draft) and the stricter one here: the start pose's whole
  developed-view polyline
  (every D-H frame and the tool) clears every inlet by ``GAP * k``.
- The scripts (:data:`KINDS`): ``full_turn`` a full turn in l at a given speed (duration
  2 pi R / speed); ``h_down`` h jogged down at 0.02 m/s for 5 s (10 cm, below the
  surface); ``z_across`` a z jog across an inlet on the tool's path; ``random``
  piecewise-constant jogs. Durations are 2 to 6 s of simulated time at dt = 0.004 s, but
  for the full turns.
- Modes: ``developed_view`` (command [dl, dz, dh, dalpha]) by default, ``conventional``
  ([dl, dz, dh, dalpha, dh3, dh5]) and ``alternative`` ([x, y, z, rot_x, rot_y] in F_f;
  no pipe task, so no ``full_turn``; the chain's base is dh_7 of the full robot's start,
  lifted by 0.03 k).

A scenario's own parameters (DN, k, kind, seed, the role of each inlet) are spelled out in
its description; ``meta(raw)`` reads them back.
"""

from __future__ import annotations

import functools
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import robin_pin
from robin_pin import scenario as robin_scenario
from robin_pin.exceptions import ScenarioError
from robin_pin.scenario import OBSTACLE_KEYS, parse_scenario

#: Outer diameters [m] of the nominal sizes (DN).
OUTER_DIAMETER: dict[int, float] = {
    150: 0.1683,
    200: 0.2191,
    250: 0.2730,
    300: 0.3239,
    350: 0.3556,
    400: 0.4064,
    450: 0.4570,
    500: 0.5080,
    600: 0.6100,
    700: 0.7110,
    800: 0.8130,
}
DNS: tuple[int, ...] = tuple(OUTER_DIAMETER)
#: The pipe radius of the default robot [m]: lengths scale by R / REFERENCE_RADIUS.
REFERENCE_RADIUS = 0.203
KINDS: tuple[str, ...] = ("full_turn", "h_down", "z_across", "random")
MODES: tuple[str, ...] = ("developed_view", "conventional", "alternative")
DIMENSION = {"developed_view": 4, "conventional": 6, "alternative": 5}
VARIANT = {"developed_view": "full", "conventional": "conventional", "alternative": "alternative"}
LENGTHS: tuple[str, ...] = ("L1", "L2", "L3", "L4", "L5", "L6", "L7")
DT = 0.004
#: Developed-view clearance of the inlets from the start pose, and between inlets [m / k].
GAP = 0.05
#: Clearance of an inlet's edge from the rail ring at z = 0 [m / k].
RAIL_GAP = 0.06
#: Range of |z| of an inlet's centre and of r / R.
Z_RANGE = (0.15, 0.9)
RADIUS_RANGE = (0.1, 0.7)
#: Range of the height of a short inlet [m / k] (the others keep the default 0.5 m).
HEIGHT_RANGE = (0.04, 0.5)
#: Radial lift of the alternative chain's base above dh_7 of the full robot's start [m / k].
ALTERNATIVE_LIFT = 0.03
#: The h_down jog: rate [m/s] and depth [m].
H_RATE, H_DEPTH = 0.02, 0.10
_ATTEMPTS = 200
#: Drafts of a scenario tried before giving up (each checked by parse_scenario).
_REDRAWS = 20


def scale(dn: int) -> float:
    """k = R / 0.203 of a nominal size."""
    return OUTER_DIAMETER[dn] / 2 / REFERENCE_RADIUS


def robot_table(dn: int, variant: str = "full") -> dict[str, Any]:
    """[robot]: the pipe radius of ``dn`` and the default lengths times k; for the
    alternative chain (where the format takes a ``base``) the base where the full robot's
    snake starts: dh_7 at the full robot's start pose (so its home is clear of the pipe)."""
    k = scale(dn)
    defaults = robin_pin.default_parameters()
    table: dict[str, Any] = {"variant": variant, "pipe_radius": OUTER_DIAMETER[dn] / 2}
    table.update({name: defaults[name] * k for name in LENGTHS})
    if variant == "alternative" and hasattr(robin_scenario, "BASE_KEYS"):
        xyz, rpy = start_geometry(dn)["base"]
        table["base"] = {"xyz": list(xyz), "rpy": list(rpy)}
    return table


def controller_table(mode: str, k: float) -> dict[str, Any]:
    """[controller] of ``mode`` for a robot scaled by ``k``."""
    if mode == "developed_view":
        return {
            "mode": mode,
            "h_star": 0.08 * k,
            "height_weights": 20.0,
            "obstacle_weights": 200.0,
            "margin": 0.04 * k,
            "null_space_gain": 1.0,
            "feedback_gain": 10.0,
            "dt": DT,
        }
    if mode in ("conventional", "alternative"):
        return {"mode": mode, "feedback_gain": 10.0, "dt": DT}
    raise ValueError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")


@functools.lru_cache(maxsize=32)
def start_geometry(dn: int) -> dict[str, Any]:
    """The full robot's start pose on the DN pipe in the developed view: ``tool`` (l, z)
    [m], ``polyline`` (n, 2) (l, z) of the D-H frames dh_1 .. dh_13 and the tool (l
    unwrapped along the chain), ``k``, ``R``, and the start ``q``."""
    raw = {
        "robot": robot_table(dn),
        "controller": controller_table("developed_view", scale(dn)),
        "script": [{"duration": 1.0, "xdot": [0.0] * 4}],
    }
    scenario = parse_scenario(raw, f"DN{dn} start")
    robot = scenario.load_robot()
    q = scenario.start_configuration(robot)
    controller = scenario.controller(robot)
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    names = [f.name for f in model.frames if re.fullmatch(r"dh_\d+", f.name) and f.name != "dh_0"]
    names.sort(key=lambda name: int(name[3:]))
    points = [data.oMf[model.getFrameId(name)].translation for name in names]
    points.append(data.oMf[model.getFrameId("ee")].translation)
    points = np.array(points)
    R = scenario.pipe_radius
    phi = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    x = controller.task_coordinates(q)
    tool = np.array([float(x[0]), float(x[1])])
    polyline = np.column_stack([R * phi, points[:, 2]])
    # express the polyline in the branch of l that holds the tool
    polyline[:, 0] -= 2 * math.pi * R * round((polyline[-1, 0] - tool[0]) / (2 * math.pi * R))
    snake = data.oMf[model.getFrameId("dh_7")]
    # the alternative chain's probe hangs lower than the full robot's (its last row is
    # (0, L7, 0), not T_e^13): its base is lifted radially by ALTERNATIVE_LIFT k
    radial = np.array([snake.translation[0], snake.translation[1], 0.0])
    lifted = snake.translation + ALTERNATIVE_LIFT * scale(dn) * radial / np.linalg.norm(radial)
    base = (
        [float(v) for v in lifted],
        [float(v) for v in pin.rpy.matrixToRpy(snake.rotation)],
    )
    return {"k": scale(dn), "R": R, "tool": tool, "polyline": polyline, "q": q, "base": base}


def _wrap(dl: np.ndarray | float, R: float):
    return (np.asarray(dl) + math.pi * R) % (2 * math.pi * R) - math.pi * R


def _segment_distance(point: np.ndarray, polyline: np.ndarray) -> float:
    """Distance in the plane from ``point`` to the polyline (its points and segments)."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum((ab**2).sum(1), 1e-300), 0, 1)
    nearest = a + t[:, None] * ab
    return float(np.sqrt(((point - nearest) ** 2).sum(1)).min())


def _clear_of_start(l: float, z: float, r: float, geometry: dict) -> bool:
    """The inlet circle clears the start pose's polyline (every copy round the pipe) by GAP k."""
    R, k = geometry["R"], geometry["k"]
    turn = 2 * math.pi * R
    d = min(
        _segment_distance(np.array([l + shift, z]), geometry["polyline"])
        for shift in (-turn, 0.0, turn)
    )
    return d >= r + GAP * k


def _valid_inlet(l: float, z: float, r: float, placed: list[dict], geometry: dict) -> bool:
    R, k = geometry["R"], geometry["k"]
    if abs(l) > math.pi * R or not Z_RANGE[0] * k <= abs(z) <= Z_RANGE[1] * k:
        return False
    if abs(z) - r < RAIL_GAP * k:
        return False
    if not _clear_of_start(l, z, r, geometry):
        return False
    return all(
        math.hypot(float(_wrap(l - o["l"], R)), z - o["z"]) >= r + o["radius"] + GAP * k
        for o in placed
    )


def _radius(rng: np.random.Generator, R: float) -> float:
    return float(rng.uniform(*RADIUS_RANGE) * R)


def _in_range(l: float, R: float) -> float:
    """l wrapped into (-pi R, pi R]."""
    out = float(_wrap(l, R))
    return math.pi * R if out == -math.pi * R else out


def _draw_inlet(
    rng: np.random.Generator, role: str, placed: list[dict], geometry: dict, path: np.ndarray
) -> dict | None:
    """One inlet of ``role`` ("free", "seam": its circle crosses l = +-pi R, "path": its
    centre on the commanded tool ``path`` (m, 2)), or None if none was found."""
    R, k = geometry["R"], geometry["k"]
    for _ in range(_ATTEMPTS):
        r = _radius(rng, R)
        if role == "seam":
            l = float(rng.choice([-1.0, 1.0]) * (math.pi * R - rng.uniform(0.05, 0.9) * r))
            z = float(rng.choice([-1.0, 1.0]) * rng.uniform(*Z_RANGE) * k)
        elif role == "path":
            point = path[int(rng.integers(len(path) // 3, len(path)))]
            l = _in_range(float(point[0] + rng.uniform(-0.3, 0.3) * r), R)
            z = float(point[1] + rng.uniform(-0.3, 0.3) * r)
        else:
            l = _in_range(float(rng.uniform(-math.pi * R, math.pi * R)), R)
            z = float(rng.choice([-1.0, 1.0]) * rng.uniform(*Z_RANGE) * k)
        if _valid_inlet(l, z, r, placed, geometry):
            return {"l": l, "z": z, "radius": r, "role": role}
    return None


def _duration(seconds: float) -> float:
    """``seconds`` rounded to a whole number of control steps."""
    return max(1, round(seconds / DT)) * DT


def _command(mode: str, dl=0.0, dz=0.0, dh=0.0, dalpha=0.0, extra=()) -> list[float]:
    """The command of ``mode`` from developed-view rates (conventional: + dh3, dh5;
    alternative: [x, y, z, rot_x, rot_y] = [dl, dz, dh, dalpha, extra])."""
    head = [float(dl), float(dz), float(dh), float(dalpha)]
    if mode == "developed_view":
        return head
    tail = [float(e) for e in extra] + [0.0] * DIMENSION[mode]
    return (head + tail)[: DIMENSION[mode]]


def _path(start: np.ndarray, script: list[dict]) -> np.ndarray:
    """The commanded (l, z) of the tool, sampled along the script."""
    points = [start]
    for segment in script:
        steps = max(2, int(segment["duration"] / 0.05))
        velocity = np.array(segment["xdot"][:2])
        for _ in range(steps):
            points.append(points[-1] + velocity * segment["duration"] / steps)
    return np.array(points)


def _script(
    kind: str, mode: str, rng: np.random.Generator, geometry: dict, speed: float | None
) -> tuple[list[dict], dict]:
    """The [[script]] tables of ``kind`` and what the inlets need to know about it."""
    R, k = geometry["R"], geometry["k"]
    hold = {"duration": _duration(0.2), "xdot": _command(mode)}
    if kind == "full_turn":
        if mode == "alternative":
            raise ValueError("full_turn needs a pipe task (mode developed_view or conventional)")
        if speed is None:
            speed = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.04, 0.08) * k)
        duration = _duration(2 * math.pi * R / abs(speed))
        v = math.copysign(2 * math.pi * R / duration, speed)  # exactly one turn
        return [hold, {"duration": duration, "xdot": _command(mode, dl=v)}], {"speed": v}
    if kind == "h_down":
        down = {"duration": _duration(H_DEPTH / H_RATE), "xdot": _command(mode, dh=-H_RATE)}
        return [hold, down], {}
    if kind == "z_across":
        v = abs(speed) if speed is not None else float(rng.uniform(0.03, 0.05) * k)
        if mode == "developed_view":
            return [hold], {"speed": v}  # the jog is set once its inlet is placed
        jog = {"duration": _duration(min(0.2 * k / v, 5.5)), "xdot": _command(mode, dz=v)}
        return [hold, jog], {"speed": v}
    if kind == "random":
        for _ in range(_ATTEMPTS):
            segments, total = [hold], hold["duration"]
            target = rng.uniform(2.0, 6.0)
            while total < target - 0.3:
                duration = _duration(min(rng.uniform(0.5, 2.0), target - total))
                rates = {
                    "dl": rng.uniform(-0.04, 0.04) * k,
                    "dz": rng.uniform(-0.04, 0.04) * k,
                    "dh": rng.uniform(-0.01, 0.01) * k,
                    "dalpha": rng.uniform(-0.3, 0.3),
                }
                on = rng.random(4) < 0.5
                on[rng.integers(4)] = True
                rates = {
                    name: (v if keep else 0.0)
                    for (name, v), keep in zip(rates.items(), on, strict=True)
                }
                extra = rng.uniform(-0.01, 0.01, 2) * k * (rng.random(2) < 0.3)
                segments.append(
                    {"duration": duration, "xdot": _command(mode, **rates, extra=extra)}
                )
                total += duration
            if mode != "developed_view" and mode != "conventional":
                return segments, {}
            z = _path(geometry["tool"], segments)[:, 1]
            if 0.2 * k <= z.min() and z.max() <= 0.85 * k:
                return segments, {}
        raise RuntimeError("no random script within reach")
    raise ValueError(f"unknown kind {kind!r}; kinds: {', '.join(KINDS)}")


def _z_across(
    rng: np.random.Generator, mode: str, geometry: dict, speed: float, placed: list[dict]
) -> tuple[dict, dict] | None:
    """An inlet on the tool's z line and the jog that crosses it."""
    R, k = geometry["R"], geometry["k"]
    l0, z0 = (float(v) for v in geometry["tool"])
    for _ in range(_ATTEMPTS):
        r = _radius(rng, R)
        sign = 1.0 if rng.random() < 0.8 else -1.0
        z = float(z0 + sign * (r + GAP * k + rng.uniform(0.0, 0.1) * k))
        l = _in_range(l0 + rng.uniform(-0.3, 0.3) * r, R)
        travel = abs(z - z0) + r + GAP * k
        if abs(z0 + sign * travel) > 0.95 * k or abs(z0 + sign * travel) < 0.1 * k:
            continue
        if not _valid_inlet(l, z, r, placed, geometry):
            continue
        v = max(speed, travel / 5.5)  # at most 5.5 s of jog
        jog = {"duration": _duration(travel / v), "xdot": _command(mode, dz=sign * v)}
        return {"l": l, "z": z, "radius": r, "role": "path"}, jog
    return None


def scenario(
    kind: str,
    dn: int = 400,
    *,
    mode: str = "developed_view",
    seed: int | Sequence[int] = 0,
    inlets: int | None = None,
    speed: float | None = None,
    name: str | None = None,
    check: bool = True,
) -> dict[str, Any]:
    """One scenario dictionary of ``kind`` (:data:`KINDS`) on a DN ``dn`` pipe, drawn from
    ``seed``: ``inlets`` (1 .. 5; random if None; developed_view only), ``speed`` [m/s] of
    the full turn or the z jog (random, scaled by k, if None). With ``check`` the draft is
    run through ``parse_scenario`` and re-drawn (from (seed, attempt)) until it passes."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
    if dn not in OUTER_DIAMETER:
        raise ValueError(f"unknown DN {dn!r}; sizes: {', '.join(map(str, DNS))}")
    seeds = [int(s) for s in np.atleast_1d(seed)]
    error: Exception | None = None
    for attempt in range(_REDRAWS if check else 1):
        rng = np.random.default_rng([*seeds, attempt] if attempt else seeds)
        try:
            raw = _draft(kind, dn, mode, rng, seeds, attempt, inlets, speed, name)
            if check:
                parse_scenario(raw, raw["name"])
        except (ScenarioError, RuntimeError) as failure:
            error = failure
            continue
        return raw
    raise RuntimeError(f"no valid {kind} scenario for DN{dn} seed {seed}: {error}")


def _draft(
    kind: str,
    dn: int,
    mode: str,
    rng: np.random.Generator,
    seeds: list[int],
    draw: int,
    inlets: int | None,
    speed: float | None,
    name: str | None,
) -> dict[str, Any]:
    seed = "-".join(map(str, seeds))
    k = scale(dn)
    geometry = start_geometry(dn)
    script, info = _script(kind, mode, rng, geometry, speed)
    obstacles: list[dict] = []
    if mode == "developed_view":
        count = int(rng.integers(1, 6)) if inlets is None else int(inlets)
        if not 1 <= count <= 5:
            raise ValueError(f"inlets must be 1 to 5, got {count}")
        if kind == "z_across":
            found = _z_across(rng, mode, geometry, info["speed"], obstacles)
            if found is None:
                raise RuntimeError(f"no z_across layout for DN{dn} seed {seed}")
            obstacles.append(found[0])
            script.append(found[1])
        path = _path(geometry["tool"], script)
        if kind == "full_turn":  # the tool goes all round at its z
            turn = np.linspace(-math.pi * geometry["R"], math.pi * geometry["R"], 64)
            path = np.column_stack([turn, np.full_like(turn, geometry["tool"][1])])
        roles = ["path"] if kind in ("full_turn", "random") and rng.random() < 0.7 else []
        if rng.random() < 0.5:
            roles.append("seam")
        while len(obstacles) + len(roles) < count:
            roles.append("free")
        for role in roles[: count - len(obstacles)]:
            inlet = _draw_inlet(rng, role, obstacles, geometry, path)
            if inlet is None and role != "free":
                inlet = _draw_inlet(rng, "free", obstacles, geometry, path)
            if inlet is not None:
                obstacles.append(inlet)
        if not obstacles:
            raise RuntimeError(f"no inlet layout for DN{dn} seed {seed}")
    roles = ", ".join(f"inlet_{i} {o['role']}" for i, o in enumerate(obstacles)) or "no inlets"
    raw: dict[str, Any] = {
        "name": name or f"{kind}-dn{dn}-{mode}-s{seed}",
        "description": (
            f"family: kind={kind} dn={dn} k={k:.6f} mode={mode} seed={seed} draw={draw}; {roles}"
        ),
        "robot": robot_table(dn, VARIANT[mode]),
        "controller": controller_table(mode, k),
    }
    if obstacles:
        raw["obstacles"] = [
            {"l": o["l"], "z": o["z"], "radius": o["radius"], "weight": 1.0} for o in obstacles
        ]
        if "height" in OBSTACLE_KEYS:  # half of the inlets short, some lower than the arm
            for table in raw["obstacles"]:
                if rng.random() < 0.5:
                    table["height"] = float(rng.uniform(*HEIGHT_RANGE) * k)
    raw["start"] = {"q": "home"}
    raw["script"] = script
    return raw


def family(
    seed: int,
    count: int,
    kinds: Sequence[str] = KINDS,
    dns: Sequence[int] = DNS,
    modes: Sequence[str] = ("developed_view",),
) -> list[dict[str, Any]]:
    """``count`` scenario dictionaries: scenario i has kind ``kinds[i % len(kinds)]``, mode
    ``modes[i % len(modes)]`` (an alternative full turn becomes a random jog) and a DN
    drawn from ``dns``, all drawn from the generator seeded with (seed, i)."""
    out = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        kind, mode = kinds[i % len(kinds)], modes[i % len(modes)]
        if mode == "alternative" and kind == "full_turn":
            kind = "random"
        dn = int(rng.choice(list(dns)))
        out.append(scenario(kind, dn, mode=mode, seed=[seed, i], name=f"family-{seed}-{i}-{kind}"))
    return out


def meta(raw: dict[str, Any]) -> dict[str, str]:
    """The family parameters written in a scenario's description (kind, dn, k, mode, seed)."""
    head = raw.get("description", "").split(";")[0]
    return dict(re.findall(r"(\w+)=([^\s;]+)", head))


# ------------------------------------------------------------------------------ TOML out


_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(name: str) -> str:
    return name if _BARE.fullmatch(name) else json.dumps(name)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise ValueError(f"TOML scenarios take finite numbers, got {value!r}")
        text = repr(float(value))
        return text if "." in text or "e" in text else text + ".0"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: \" \\ \uXXXX escapes
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {value!r} ({type(value).__name__}) as TOML")


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def to_toml(raw: dict[str, Any]) -> str:
    """TOML text of a scenario dictionary: top-level values, then tables, then arrays of
    tables (their values scalars, arrays or inline tables)."""
    lines: list[str] = []
    scalars = {k: v for k, v in raw.items() if not isinstance(v, dict) and not _is_table_array(v)}
    lines += [f"{_key(k)} = {_value(v)}" for k, v in scalars.items()]
    for name, table in raw.items():
        if isinstance(table, dict):
            lines += ["", f"[{_key(name)}]"]
            lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
    for name, tables in raw.items():
        if _is_table_array(tables):
            for table in tables:
                lines += ["", f"[[{_key(name)}]]"]
                lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def write_toml(raw: dict[str, Any], path: str | Path) -> Path:
    """Write a scenario dictionary as a TOML file (UTF-8); return its path."""
    path = Path(path)
    path.write_text(to_toml(raw), encoding="utf-8")
    return path
