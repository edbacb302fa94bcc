"""Automated weld inspection: weld paths in the developed view, their time law and tracking.

A weld is a curve on the pipe surface, given in the developed view (l, z) [m] (see
:mod:`robin_pin.developed_view`):

- :class:`CircumferentialWeld` ``z = const``, all the way round: l from ``l_start`` to
  ``l_start + 2 pi R``; reference direction +l. Needs the rail joint_1 to travel a full turn.
- :class:`LongitudinalWeld` ``l = const``, z from ``z_start`` to ``z_end``; reference +z.
- :class:`SaddleWeld` where a perpendicular branch of radius r at (l0, z0) meets the main
  pipe: ``(z - z0)^2 + R^2 sin^2((l - l0) / R) = r^2``; reference direction counter-clockwise
  in the (l, z) plane (l to the right, z up), starting at ``start_deg`` round the branch.

A :class:`Weld` adds the probe: the scan line is the weld offset by ``standoff`` [m] along
the right-hand normal of the reference direction (away from the branch for a saddle, -z for
a circumferential weld, +l for a longitudinal one), the probe height ``height`` [m] and the
heading ``heading`` [rad] measured from the weld tangent (reference direction) towards its
left, in the sense of alpha: ``alpha = tangent + heading``. The default +pi/2 faces the weld
from the stand-off side. The :class:`ScanPattern` is ``along`` the scan line or a ``raster``
across it: strokes along the normal over a band of ``band_width`` centred on the scan line,
``step`` apart along the weld.

:func:`plan_path` samples this into a :class:`WeldPath` (s, l, z, h, alpha, with the weld
station u of every sample); path samples inside an inlet circle are blocked and bypassed
by a transit arc round the inlet. :func:`time_law` gives the planned times from a probe
speed limit, a heading-rate limit and an acceleration limit, stopping at every corner.
:func:`follow` tracks a path with ``JogController.step(q, xdot_d, dt, target=x_d)`` (the
null-space obstacle avoidance on) and slows the time law down online wherever the arm
cannot keep up (``JogStep.velocity_scale < 1``: the path parameter advances by
``velocity_scale`` of its step). :func:`inspect_weld` chains a start-up move (straight in
the developed view, through optional approach points) and the weld, and
:func:`inspection_report` gives tracking errors, clearances, joint-limit margins, times and
the coverage of the weld: which stations were inspected, which were out of reach (tracking
error above tolerance, singular, joint at a limit), blocked by an inlet (the path point
inside an inlet circle) or blocked for the arm (a link inside an inlet circle).

Weld scenarios: :func:`load_weld_scenario` reads a scenario TOML file with ``[[welds]]`` and
``[inspection]`` tables (format in ``docs/weld-format.md``).

Every number is checked against a documented physical range (:data:`SPACING` and the others
here, the rest from :mod:`robin_pin.checks`), and the sizes derived from them are bounded: a
path has at most :data:`MAX_SAMPLES` samples and an inspection at most
:data:`MAX_PLANNED_STEPS` planned control steps (both refused before anything is sampled or
run, naming the values; a weld's heading turn at ``alpha_rate`` counts too), and a tracked
trajectory that is not done after :data:`MAX_STRETCH` times its planned duration, or an
inspection after :data:`MAX_TRACKED_STEPS` control steps (its memory: about 3.3 kB a step),
is cut off there, the cut reported (:attr:`Tracking.cut_off`, the report's
``time.cut_off``).
"""

from __future__ import annotations

import csv
import itertools
import math
import time as _time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.checks import (
    ANGLE,
    DEGREES,
    DISTANCE,
    DURATION,
    HEIGHT,
    LENGTH,
    PERIOD,
    POSITION,
    SPEED,
    Range,
    real,
)
from robin_pin.developed_view import point_coordinates, unwrap_l, wrap_l
from robin_pin.exceptions import ParameterError, RobinError, ScenarioError
from robin_pin.jog import JogController
from robin_pin.objective import CircularObstacle
from robin_pin.output import atomic_open
from robin_pin.runs import final_safety_row, safety_columns, safety_row
from robin_pin.safety_report import CONTACT_DEPTH, GroupClearance, touches
from robin_pin.scenario import parse_scenario, read_scenario_file, show, typed

KINDS: tuple[str, ...] = ("circumferential", "longitudinal", "saddle")
PATTERNS: tuple[str, ...] = ("along", "raster")
#: Coverage states of a weld station, best first.
STATES: tuple[str, ...] = ("inspected", "out_of_reach", "blocked_arm", "blocked_inlet")
#: Phases of a tracked trajectory.
PHASES: tuple[str, ...] = ("startup", "inspect", "transit")
#: Links whose 3D contact with the main pipe is not a collision: the probe holder.
PROBE_LINKS: tuple[str, ...] = ("ee",)
#: Control steps between two Jacobians of the online time law's look-ahead.
PREDICTION_PERIOD = 5
#: Frames whose developed-view chain is checked against the inlets: the rail end of the arm,
#: the extremal points of the JOG objective and the probe.
CHAIN_FRAMES: tuple[str, ...] = ("dh_2", "dh_4", "dh_6", "dh_8", "dh_10", "dh_13", "ee")

# -- ranges and bounds (docs/weld-format.md) ------------------------------------------------
#: Path sample spacing: 10 um to 10 cm.
SPACING = Range(1e-5, 0.1, "m")
#: Heading rate limits: 1 mrad/s to 100 rad/s.
ANGULAR_SPEED = Range(1e-3, 100.0, "rad/s")
#: Path acceleration limits: 1 mm/s^2 to 100 m/s^2.
PATH_ACCELERATION = Range(1e-3, 100.0, "m/s^2")
#: Shares of a limit (joint_speed_share, min_slowdown): (0, 1].
SHARE = Range(0.0, 1.0, "")
#: Heading tolerance: (0, pi] rad, (0, 180] deg in a file.
HEADING_TOLERANCE = Range(0.0, math.pi, "rad")
HEADING_TOLERANCE_DEG = Range(0.0, 180.0, "deg")
#: How many times its planned duration a tracked trajectory may take (``max_stretch``).
STRETCH = Range(1.0, 1000.0, "")
#: A tracked trajectory not done after this many times its planned duration is cut off.
MAX_STRETCH = 10.0
#: Most samples of a path (weld, raster, start-up move, transit arc) or coverage bins.
MAX_SAMPLES = 1_000_000
#: Most planned control steps of one inspection (start-up and weld): 10 min at dt = 4 ms.
#: An inspection keeps about 3.3 kB per control step it tracks (its rows, the trajectory
#: arrays, the clearances and the report: measured with /usr/bin/time on the girth weld), so
#: the plans and :data:`MAX_TRACKED_STEPS` keep one under about 1 GB with the robot loaded.
MAX_PLANNED_STEPS = 150_000
#: Most control steps one inspection tracks (start-up and weld together, however slowed
#: down): beyond it the trajectory is cut off like one not done in :data:`MAX_STRETCH` times
#: its plan, and reported (13.3 min at dt = 4 ms; about 0.7 GB of rows).
MAX_TRACKED_STEPS = 200_000
#: Most approach points of a weld.
MAX_APPROACH = 100
#: Elements of the (obstacle, row, point) arrays of :func:`chain_clearances` at a time.
_CHUNK = 2_000_000


# -- checks ---------------------------------------------------------------------------------
def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def check_radius(radius: object) -> float:
    """The pipe radius R [m] in :data:`robin_pin.checks.LENGTH`, or a ParameterError."""
    return real("pipe radius", radius, within=LENGTH)


def _count(what: str, length: float, spacing: float) -> int:
    """Samples of ``length`` [m] every ``spacing`` [m] or less (at least 2), at most
    :data:`MAX_SAMPLES` (a ParameterError naming the values otherwise)."""
    n = length / spacing
    if not n <= MAX_SAMPLES - 1:
        raise ParameterError(
            f"{what}: {length:.6g} m sampled every spacing = {spacing!r} m is {n + 1:.3g} "
            f"samples; at most {MAX_SAMPLES} (a larger spacing or a shorter path)"
        )
    return max(2, math.ceil(n) + 1)


# -- weld geometry --------------------------------------------------------------------------
@dataclass(frozen=True)
class Centreline:
    """A weld sampled along its reference direction: station ``u`` (N,) [m] (arc length),
    ``l``, ``z`` (N,) [m], ``tangent`` (N,) [rad] the direction of increasing u in the
    developed view (angle from +l towards +z); ``closed`` the last sample is the first."""

    u: np.ndarray
    l: np.ndarray
    z: np.ndarray
    tangent: np.ndarray
    closed: bool

    @property
    def length(self) -> float:
        return float(self.u[-1])

    def at(self, u: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(l, z, tangent) at stations ``u`` [m], linearly interpolated (tangent unwrapped)."""
        tangent = np.unwrap(self.tangent)
        return (
            np.interp(u, self.u, self.l),
            np.interp(u, self.u, self.z),
            np.interp(u, self.u, tangent),
        )


def _stations(length: float, spacing: float, what: str = "weld") -> np.ndarray:
    return np.linspace(0.0, length, _count(what, length, spacing))


@dataclass(frozen=True)
class CircumferentialWeld:
    """A girth weld at ``z`` [m], all the way round from ``l_start`` [m] (reference +l)."""

    z: float
    l_start: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "z", real("circumferential weld z", self.z, within=POSITION))
        _set(self, "l_start", real("circumferential weld l_start", self.l_start, within=POSITION))

    def centreline(self, pipe_radius: float, spacing: float) -> Centreline:
        u = _stations(2.0 * math.pi * check_radius(pipe_radius), spacing)
        return Centreline(u, self.l_start + u, np.full_like(u, self.z), np.zeros_like(u), True)


@dataclass(frozen=True)
class LongitudinalWeld:
    """A seam weld at ``l`` [m] from ``z_start`` to ``z_end`` > ``z_start`` [m] (reference +z)."""

    l: float
    z_start: float
    z_end: float

    def __post_init__(self) -> None:
        for name in ("l", "z_start", "z_end"):
            value = real(f"longitudinal weld {name}", getattr(self, name), within=POSITION)
            _set(self, name, value)
        if self.z_end <= self.z_start:
            raise ParameterError(
                f"longitudinal weld z_end = {self.z_end!r} must exceed z_start = {self.z_start!r}"
            )

    def centreline(self, pipe_radius: float, spacing: float) -> Centreline:
        check_radius(pipe_radius)
        u = _stations(self.z_end - self.z_start, spacing)
        return Centreline(
            u, np.full_like(u, self.l), self.z_start + u, np.full_like(u, 0.5 * math.pi), False
        )


@dataclass(frozen=True)
class SaddleWeld:
    """The saddle weld of a perpendicular branch of radius ``branch_radius`` r [m] whose axis
    meets the main pipe surface at (``l``, ``z``) [m]: ``(z - z0)^2 + R^2 sin^2((l - l0)/R)
    = r^2`` (r < R). Parametrised by the angle theta round the branch, from +l towards +z::

        l = l0 + R asin((r / R) cos theta),   z = z0 + r sin theta,

    counter-clockwise (the reference direction) from ``start_deg`` [deg]; by default the
    side away from the rail at z = 0 (90 deg if z0 >= 0, else -90 deg), where the arm
    reaches over the branch from either side, so that it wraps round it by at most half a
    turn while it follows the whole weld.
    """

    l: float
    z: float
    branch_radius: float
    start_deg: float | None = None

    def __post_init__(self) -> None:
        _set(self, "l", real("saddle weld l", self.l, within=POSITION))
        _set(self, "z", real("saddle weld z", self.z, within=POSITION))
        _set(self, "branch_radius", real("branch_radius", self.branch_radius, within=LENGTH))
        if self.start_deg is None:
            _set(self, "start_deg", 90.0 if self.z >= 0.0 else -90.0)
        _set(self, "start_deg", real("saddle weld start_deg", self.start_deg, within=DEGREES))

    def centreline(self, pipe_radius: float, spacing: float) -> Centreline:
        R = check_radius(pipe_radius)
        r = self.branch_radius
        if r >= R:
            raise ParameterError(
                f"branch_radius = {r!r} m must be smaller than the pipe radius {R!r} m "
                "(an equal tee has no closed saddle in the developed view)"
            )
        theta = math.radians(self.start_deg) + np.linspace(0.0, 2.0 * math.pi, 20001)
        k = r / R
        l = self.l + R * np.arcsin(k * np.cos(theta))
        z = self.z + r * np.sin(theta)
        chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(l), np.diff(z)))])
        u = _stations(float(chord[-1]), spacing)
        th = np.interp(u, chord, theta)
        dl = -r * np.sin(th) / np.sqrt(1.0 - (k * np.cos(th)) ** 2)
        dz = r * np.cos(th)
        return Centreline(
            u,
            self.l + R * np.arcsin(k * np.cos(th)),
            self.z + r * np.sin(th),
            np.arctan2(dz, dl),
            True,
        )


Geometry = CircumferentialWeld | LongitudinalWeld | SaddleWeld


@dataclass(frozen=True)
class ScanPattern:
    """The NDT scan: ``along`` the scan line, or a ``raster`` of strokes across it over a
    band of ``band_width`` [m] centred on the scan line, ``step`` [m] apart along the weld."""

    kind: str = "along"
    band_width: float = 0.0
    step: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in PATTERNS:
            raise ParameterError(f"scan pattern {self.kind!r} is not one of {', '.join(PATTERNS)}")
        for name in ("band_width", "step"):  # 0 (along) or a length
            value = real(name, getattr(self, name), non_negative=True)
            _set(self, name, value if value == 0.0 else real(name, value, within=LENGTH))
        if self.kind == "raster" and (self.band_width <= 0.0 or self.step <= 0.0):
            raise ParameterError(
                f"a raster needs band_width > 0 and step > 0, got {self.band_width!r}, "
                f"{self.step!r}"
            )


def _approach_points(approach: object) -> tuple[tuple[float, float], ...]:
    """Approach points (l, z) [m], each in :data:`robin_pin.checks.POSITION`, at most
    :data:`MAX_APPROACH` of them."""
    if isinstance(approach, str | bytes) or not isinstance(approach, Sequence | np.ndarray):
        raise ParameterError(f"approach must be a sequence of (l, z), got {show(approach)}")
    if len(approach) > MAX_APPROACH:
        raise ParameterError(f"approach has {len(approach)} points; at most {MAX_APPROACH}")
    points = []
    for i, point in enumerate(approach):
        if isinstance(point, str | bytes) or not isinstance(point, Sequence | np.ndarray):
            raise ParameterError(f"approach[{i}] must be (l, z), got {show(point)}")
        if len(point) != 2:
            raise ParameterError(f"approach[{i}] must be (l, z), got {show(point)}")
        l, z = (
            real(f"approach[{i}].{n}", c, within=POSITION) for n, c in zip("lz", point, strict=True)
        )
        points.append((l, z))
    return tuple(points)


@dataclass(frozen=True)
class Weld:
    """A weld to inspect: ``geometry``, scan ``pattern``, probe ``height`` h [m] above the
    surface, ``heading`` [rad] from the weld tangent towards its left (alpha = tangent +
    heading), ``standoff`` [m] along the right-hand normal, ``reverse`` traverse against the
    reference direction, ``speed`` [m/s] probe speed limit (None: the inspection default),
    ``approach`` developed-view points (l, z) [m] the start-up move passes through."""

    name: str
    geometry: Geometry
    pattern: ScanPattern = field(default_factory=ScanPattern)
    height: float = 0.03
    heading: float = 0.5 * math.pi
    standoff: float = 0.0
    reverse: bool = False
    speed: float | None = None
    approach: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"weld name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.geometry, CircumferentialWeld | LongitudinalWeld | SaddleWeld):
            raise ParameterError(f"weld geometry must be a weld class, got {self.geometry!r}")
        if not isinstance(self.pattern, ScanPattern):
            raise ParameterError(f"weld pattern must be a ScanPattern, got {self.pattern!r}")
        _set(self, "height", real("weld height", self.height, within=HEIGHT))
        _set(self, "heading", real("weld heading", self.heading, within=ANGLE))
        _set(self, "standoff", real("weld standoff", self.standoff, within=POSITION))
        if not isinstance(self.reverse, bool | np.bool_):
            raise ParameterError(f"weld reverse must be True or False, got {show(self.reverse)}")
        _set(self, "reverse", bool(self.reverse))
        if self.speed is not None:
            _set(self, "speed", real("weld speed", self.speed, within=SPEED))
        _set(self, "approach", _approach_points(self.approach))

    @property
    def kind(self) -> str:
        return {
            CircumferentialWeld: "circumferential",
            LongitudinalWeld: "longitudinal",
            SaddleWeld: "saddle",
        }[type(self.geometry)]


# -- paths ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class WeldPath:
    """A sampled probe path, N samples.

    ``s`` (N,) arc length of the probe path in (l, z, h) [m] (for a pure heading change, the
    equivalent length speed / alpha_rate * |d alpha|); ``x`` (N, 4) the targets
    [l, z, h, alpha] [m, m, m, rad], l and alpha continuous (unwrapped); ``u`` (N,) weld
    station [m] of each sample (nan for a start-up move); ``inspect`` (N,) the probe
    inspects there (False on start-up moves and transit arcs round an inlet); ``breaks``
    sample indices where the probe stops (corners, ends); ``blocked`` stations [m] of the
    weld whose path samples lie inside an inlet circle and were bypassed; ``length`` of
    the weld [m].
    """

    s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    inspect: np.ndarray
    breaks: tuple[int, ...]
    blocked: np.ndarray = field(default_factory=lambda: np.zeros(0))
    length: float = 0.0

    def __len__(self) -> int:
        return len(self.s)

    def at(self, s: float | np.ndarray) -> np.ndarray:
        """Targets [l, z, h, alpha] at path parameter ``s`` [m], linearly interpolated."""
        return np.stack([np.interp(s, self.s, self.x[:, j]) for j in range(4)], axis=-1)

    def shifted(self, dl: float, dalpha: float = 0.0) -> WeldPath:
        """The same path moved by ``dl`` [m] in l and ``dalpha`` [rad] in alpha (whole turns)."""
        x = self.x.copy()
        x[:, 0] += dl
        x[:, 3] += dalpha
        return replace(self, x=x)


@dataclass
class _Piece:
    l: np.ndarray
    z: np.ndarray
    alpha: np.ndarray
    u: np.ndarray
    inspect: bool = True


def _line(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    n = _count("start-up move", float(np.linalg.norm(b - a)), spacing)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def _raster_samples(length: float, pattern: ScanPattern, spacing: float) -> float:
    """About how many samples the raster of a weld of ``length`` [m] has."""
    strokes = math.floor(length / pattern.step) + 2
    return strokes * (pattern.band_width / spacing + 3.0) + length / spacing


def _pieces(weld: Weld, line: Centreline, spacing: float) -> list[_Piece]:
    """The scan pattern over the weld as pieces (the probe stops between them)."""
    pattern = weld.pattern

    def offset_points(u, offset):
        l, z, t = line.at(u)
        return l + offset * np.sin(t), z - offset * np.cos(t), t + weld.heading

    if pattern.kind == "along":
        l, z, alpha = offset_points(line.u, weld.standoff)
        return [_Piece(l, z, alpha, line.u.copy())]
    total = _raster_samples(line.length, pattern, spacing)
    if not total <= MAX_SAMPLES:
        raise ParameterError(
            f"raster: {line.length:.6g} m of weld in strokes step = {pattern.step!r} m apart "
            f"over band_width = {pattern.band_width!r} m, sampled every spacing = {spacing!r} m, "
            f"is {total:.3g} samples; at most {MAX_SAMPLES}"
        )
    half = 0.5 * pattern.band_width
    offsets = (weld.standoff - half, weld.standoff + half)
    stations = np.arange(0.0, line.length, pattern.step)
    if line.length - stations[-1] > 1e-9 * max(line.length, 1.0):
        stations = np.append(stations, line.length)
    pieces, side = [], 0
    for k, u in enumerate(stations):
        o = np.linspace(offsets[side], offsets[1 - side], max(2, math.ceil(2 * half / spacing) + 1))
        l, z, alpha = offset_points(np.full_like(o, u), o)
        pieces.append(_Piece(l, z, alpha, np.full_like(o, u)))
        side = 1 - side
        if k + 1 < len(stations):
            uu = np.linspace(
                u, stations[k + 1], max(2, math.ceil((stations[k + 1] - u) / spacing) + 1)
            )
            l, z, alpha = offset_points(uu, offsets[side])
            pieces.append(_Piece(l, z, alpha, uu))
    return pieces


def _join(pieces: Sequence[_Piece]) -> tuple[np.ndarray, ...]:
    """Concatenate pieces (shared end points once) with the break indices between them."""
    cols: list[list[np.ndarray]] = [[], [], [], [], []]
    breaks, count = [0], 0
    for i, piece in enumerate(pieces):
        start = 1 if i else 0
        for col, values in zip(
            cols,
            (piece.l, piece.z, piece.alpha, piece.u, np.full(piece.l.shape, piece.inspect)),
            strict=True,
        ):
            col.append(values[start:])
        count += len(piece.l) - start
        breaks.append(count - 1)
    l, z, alpha, u, inspect = (np.concatenate(c) for c in cols)
    return l, z, alpha, u, inspect.astype(bool), tuple(sorted(set(breaks)))


def _inside(
    l, z, obstacles: Sequence[CircularObstacle], radius: float, inflate: float = 0.0
) -> np.ndarray:
    """Index of the first inlet circle, grown by ``inflate`` [m], containing each point (or
    on it), -1 outside all."""
    out = np.full(np.shape(l), -1)
    for j in reversed(range(len(obstacles))):
        o = obstacles[j]
        d = np.hypot(wrap_l(np.asarray(l) - o.l, radius), np.asarray(z) - o.z)
        out = np.where(d <= (o.radius + inflate) * (1.0 + 1e-9), j, out)
    return out


def _arc(a, b, obstacle: CircularObstacle, clearance: float, spacing: float, radius: float):
    """A transit arc from point a to point b (l, z) round an inlet, the shorter way, at least
    ``clearance`` outside its circle at the middle."""
    centre = np.array([obstacle.l, obstacle.z])
    ra = np.array([wrap_l(a[0] - centre[0], radius), a[1] - centre[1]])
    rb = np.array([wrap_l(b[0] - centre[0], radius), b[1] - centre[1]])
    ta, tb = math.atan2(ra[1], ra[0]), math.atan2(rb[1], rb[0])
    dt = math.remainder(tb - ta, 2.0 * math.pi)
    da, db = float(np.hypot(*ra)), float(np.hypot(*rb))
    bulge = max(0.0, obstacle.radius + clearance - min(da, db))
    n = max(3, _count("transit arc", abs(dt) * (obstacle.radius + clearance), spacing))
    w = np.linspace(0.0, 1.0, n)
    rho = da + (db - da) * w + bulge * np.sin(math.pi * w)
    theta = ta + dt * w
    return a[0] + rho * np.cos(theta) - ra[0], centre[1] + rho * np.sin(theta)


def _bypass_inlets(pieces, obstacles, radius, spacing, clearance, inflate=0.0):
    """Split pieces at the samples inside inlet circles grown by ``inflate`` [m]; bridge
    interior gaps by transit arcs, at least ``clearance`` [m] outside the circle.

    Returns the new pieces and the stations u of the blocked samples."""
    samples = _join(pieces)
    l, z, alpha, u, inspect, breaks = samples
    inside = _inside(l, z, obstacles, radius, inflate)
    if not np.any(inside >= 0):
        return list(pieces), np.zeros(0)
    blocked = u[(inside >= 0) & inspect]
    free = np.flatnonzero(inside < 0)
    if free.size == 0:
        raise ParameterError("the whole weld path lies inside inlet circles")
    out: list[_Piece] = []
    cuts = set(breaks)
    run_start = free[0]
    for i, j in itertools.pairwise(free):
        if j == i + 1:
            continue
        out.extend(_split(samples, run_start, i, cuts))
        obstacle = obstacles[int(inside[i + 1])]
        al, az = _arc(
            np.array([l[i], z[i]]), np.array([l[j], z[j]]), obstacle, clearance, spacing, radius
        )
        w = np.linspace(0.0, 1.0, len(al))
        out.append(
            _Piece(al, az, alpha[i] + (alpha[j] - alpha[i]) * w, u[i] + (u[j] - u[i]) * w, False)
        )
        run_start = j
    out.extend(_split(samples, run_start, free[-1], cuts))
    return out, blocked


def _split(samples, a: int, b: int, cuts: set[int]) -> list[_Piece]:
    """Samples a..b as pieces, cut at the original breaks."""
    l, z, alpha, u, inspect, _ = samples
    marks = sorted({a, b, *(c for c in cuts if a < c < b)})
    if a == b:
        marks = [a, a]
    return [
        _Piece(l[p : q + 1], z[p : q + 1], alpha[p : q + 1], u[p : q + 1], bool(inspect[p]))
        for p, q in itertools.pairwise(marks)
    ]


def _path_from(l, z, h, alpha, u, inspect, breaks, blocked, length, equivalent: float) -> WeldPath:
    x = np.column_stack([l, z, h, np.unwrap(alpha)])
    step = np.linalg.norm(np.diff(x[:, :3], axis=0), axis=1)
    still = step < 1e-12
    step = np.where(still, equivalent * np.abs(np.diff(x[:, 3])), step)
    return WeldPath(
        s=np.concatenate([[0.0], np.cumsum(step)]),
        x=x,
        u=np.asarray(u, dtype=float),
        inspect=np.asarray(inspect, dtype=bool),
        breaks=tuple(breaks),
        blocked=np.asarray(blocked, dtype=float),
        length=float(length),
    )


def plan_path(
    weld: Weld,
    pipe_radius: float,
    obstacles: Sequence[CircularObstacle] = (),
    spacing: float = 5e-4,
    clearance: float = 0.04,
) -> WeldPath:
    """The probe path of ``weld`` on a pipe of radius ``pipe_radius`` [m], sampled every
    ``spacing`` [m] or less. Samples inside (or on) an inlet circle of ``obstacles`` are
    blocked (:attr:`WeldPath.blocked`): at the ends of the path they are dropped, in between
    bridged by a transit arc round the inlet, at least ``clearance`` [m] outside the circle
    in its middle. ParameterError if the whole path is blocked, or if it would have more
    than :data:`MAX_SAMPLES` samples."""
    if not isinstance(weld, Weld):
        raise ParameterError(f"weld must be a Weld, got {show(weld)}")
    radius = check_radius(pipe_radius)
    spacing = real("spacing", spacing, within=SPACING)
    clearance = real("clearance", clearance, within=DISTANCE)
    line = weld.geometry.centreline(radius, spacing)
    pieces = _pieces(weld, line, spacing)
    if weld.reverse:
        pieces = [
            _Piece(p.l[::-1], p.z[::-1], p.alpha[::-1], p.u[::-1], p.inspect)
            for p in reversed(pieces)
        ]
    pieces, blocked = _bypass_inlets(pieces, tuple(obstacles), radius, spacing, clearance)
    l, z, alpha, u, inspect, breaks = _join(pieces)
    return _path_from(
        l, z, np.full_like(l, weld.height), alpha, u, inspect, breaks, blocked, line.length, 0.0
    )


def startup_path(
    x_from: np.ndarray,
    x_to: np.ndarray,
    pipe_radius: float,
    approach: Sequence[tuple[float, float]] = (),
    obstacles: Sequence[CircularObstacle] = (),
    spacing: float = 5e-4,
    clearance: float = 0.04,
    equivalent_length: float = 0.1,
) -> WeldPath:
    """The start-up move from the pose ``x_from`` to ``x_to`` ([l, z, h, alpha], l of x_to
    taken as given, i.e. already unwrapped): straight lines in the developed view through the
    ``approach`` points (l, z) [m], each unwrapped to the nearest turn; h and alpha vary
    linearly with the distance travelled, alpha the short way. Parts closer than
    ``clearance`` [m] to an inlet circle (less near the end points if they are closer) are
    bypassed on an arc ``clearance`` outside it. ``equivalent_length`` [m/rad] makes a pure
    heading change a path of that length per radian (speed / alpha_rate). ParameterError if
    it would have more than :data:`MAX_SAMPLES` samples."""
    radius = check_radius(pipe_radius)
    spacing = real("spacing", spacing, within=SPACING)
    clearance = real("clearance", clearance, within=DISTANCE)
    top = SPEED.upper / ANGULAR_SPEED.lower
    equivalent_length = real(
        "equivalent_length", equivalent_length, within=Range(0.0, top, "m/rad")
    )
    x_from, x_to = _pose("x_from", x_from), _pose("x_to", x_to)
    corners = [x_from[:2]]
    for point in _approach_points(approach):
        previous = corners[-1][0]
        corners.append(np.array([float(unwrap_l(point[0], previous, radius)), point[1]]))
    corners.append(x_to[:2])
    travel = sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(corners))
    _count("start-up move", travel, spacing)
    pieces = []
    for a, b in itertools.pairwise(corners):
        l, z = _line(a, b, spacing).T
        pieces.append(_Piece(l, z, np.zeros_like(l), np.full_like(l, np.nan), False))
    # grow the circles by the clearance, but never over the two end points
    ends = np.array([x_from[:2], x_to[:2]])
    gaps = [
        float(np.min(np.hypot(wrap_l(ends[:, 0] - o.l, radius), ends[:, 1] - o.z))) - o.radius
        for o in obstacles
    ]
    inflate = max(0.0, min([clearance, *gaps]) * (1.0 - 1e-6))
    pieces, _ = _bypass_inlets(pieces, tuple(obstacles), radius, spacing, clearance, inflate)
    l, z, _, u, inspect, breaks = _join(pieces)
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(l), np.diff(z)))])
    total = travelled[-1]
    w = travelled / total if total > 0 else np.zeros_like(travelled)
    if total <= 0:  # pure height / heading change
        l, z = np.repeat(l[:1], 101), np.repeat(z[:1], 101)
        u, inspect, breaks = np.full(101, np.nan), np.zeros(101, bool), (0, 100)
        w = np.linspace(0.0, 1.0, 101)
    turn = math.remainder(x_to[3] - x_from[3], 2.0 * math.pi)
    h = x_from[2] + (x_to[2] - x_from[2]) * w
    alpha = x_from[3] + turn * w
    path = _path_from(l, z, h, alpha, u, inspect, breaks, np.zeros(0), 0.0, equivalent_length)
    return path


def _pose(name: str, x: object) -> np.ndarray:
    """A probe pose [l, z, h, alpha, ...] of finite values in range (l, z, h in POSITION)."""
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be 4 numbers [l, z, h, alpha], got {show(x)}") from None
    if x.ndim != 1 or len(x) < 4:  # the task's tilt may follow
        raise ParameterError(f"{name} must be 4 numbers [l, z, h, alpha], got {show(x)}")
    for i, label in enumerate(("l", "z", "h")):
        real(f"{name}.{label}", x[i], within=POSITION)
    real(f"{name}.alpha", x[3], within=Range(-1e4, 1e4, "rad"))
    return x


# -- time law -------------------------------------------------------------------------------
@dataclass(frozen=True)
class TimeLaw:
    """Limits of the planned motion: probe ``speed`` [m/s] in (l, z, h), heading rate
    ``alpha_rate`` [rad/s], path ``acceleration`` [m/s^2]."""

    speed: float = 0.03
    alpha_rate: float = 0.5
    acceleration: float = 0.1

    def __post_init__(self) -> None:
        for name, within in (
            ("speed", SPEED), ("alpha_rate", ANGULAR_SPEED), ("acceleration", PATH_ACCELERATION),
        ):  # fmt: skip
            _set(self, name, real(name, getattr(self, name), within=within))


def time_law(path: WeldPath, law: TimeLaw) -> np.ndarray:
    """Planned times (N,) [s] of the path samples: as fast as the probe speed, heading rate
    and acceleration limits allow, at rest at every break (corners, ends). No interval is
    planned faster than its limits: it takes at least its (l, z, h) length / ``speed`` and
    its heading change / ``alpha_rate``."""
    ds = np.diff(path.s)
    dlzh = np.linalg.norm(np.diff(path.x[:, :3], axis=0), axis=1)
    dalpha = np.abs(np.diff(path.x[:, 3]))
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.minimum(
            np.where(dlzh > 0, law.speed * ds / dlzh, np.inf),
            np.where(dalpha > 0, law.alpha_rate * ds / dalpha, np.inf),
        )
    # a sample's speed limit is the tighter of its two neighbouring intervals
    vmax = np.minimum(np.concatenate([[cap[0]], cap]), np.concatenate([cap, [cap[-1]]]))
    vmax[list(path.breaks)] = 0.0
    v = vmax.copy()
    a2 = 2.0 * law.acceleration
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + a2 * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + a2 * ds[i]))
    mean = 0.5 * (v[:-1] + v[1:])
    # an interval between two stops: accelerate and brake (a triangle profile), with a cruise
    # at the interval's speed limit where the triangle's peak would pass it (a trapezoid)
    peak = np.sqrt(law.acceleration * ds)
    with np.errstate(divide="ignore", invalid="ignore"):
        stops = np.where(
            peak <= cap, 2.0 * np.sqrt(ds / law.acceleration), ds / cap + cap / law.acceleration
        )
    dt = np.where(mean > 0, ds / np.maximum(mean, 1e-300), stops)
    return np.concatenate([[0.0], np.cumsum(dt)])


# -- tracking -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Tracking:
    """A tracked trajectory, T rows, one per control instant ``dt`` apart.

    ``times`` (T,) [s]; ``q`` (T, n) [rad]; ``qdot`` (T, n) [rad/s] applied from this row to
    the next (0 on the last); ``target`` (T, 4) and ``achieved`` (T, 4) [l, z, h, alpha] of
    the probe (l unwrapped; alpha of ``achieved`` in (-pi, pi]); ``s`` (T,) path parameter
    [m]; ``phase`` (T,) index into :data:`PHASES`; ``velocity_scale``,
    ``null_space_scale``, ``sigma_min``, ``damping`` (T,) of the JOG step; ``position_limited``
    (T,) a joint was stopped at its limit; ``slowdown`` (T,) the online time-law factor in
    (0, 1]; ``planned_duration`` [s] at the nominal time law; ``wall_time`` [s] computing it;
    ``clearance`` (T, 4) the 3D clearance [m] of the body groups (arm, holder, probe, the
    probe's contact with the pipe: :class:`robin_pin.safety_report.GroupClearance`) from every
    control step's safety layer (nan without one), ``safety_scale`` (T,) the share of the
    motion it kept and ``safety_reason`` (T,) the pair that made it slow or halt ("" free);
    ``cut_off`` why the trajectory was cut off before the end of its path ("" when it was
    done): it was not done after ``max_stretch`` (:data:`MAX_STRETCH`) times its planned
    duration.
    """

    times: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    target: np.ndarray
    achieved: np.ndarray
    s: np.ndarray
    phase: np.ndarray
    velocity_scale: np.ndarray
    null_space_scale: np.ndarray
    sigma_min: np.ndarray
    damping: np.ndarray
    position_limited: np.ndarray
    slowdown: np.ndarray
    planned_duration: float
    wall_time: float
    clearance: np.ndarray
    safety_scale: np.ndarray
    safety_reason: tuple[str, ...]
    cut_off: str = ""

    @property
    def error(self) -> np.ndarray:
        """target - achieved (T, 4), alpha wrapped to (-pi, pi]."""
        e = self.target - self.achieved
        e[:, 3] = np.remainder(e[:, 3] + math.pi, 2.0 * math.pi) - math.pi
        return e

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0]) if len(self.times) else 0.0


def _phases(path: WeldPath, s: np.ndarray, startup: bool) -> np.ndarray:
    if startup:
        return np.zeros(len(s), dtype=int)
    index = np.clip(np.searchsorted(path.s, s, side="right") - 1, 0, len(path) - 1)
    return np.where(path.inspect[index], 1, 2)


def follow(
    controller: JogController,
    q: np.ndarray,
    path: WeldPath,
    times: np.ndarray,
    dt: float,
    *,
    start_time: float = 0.0,
    startup: bool = False,
    joint_speed_share: float = 0.3,
    min_slowdown: float = 0.05,
    recovery: float = 1.0,
    lost_error: float = 1e-3,
    max_stretch: float = MAX_STRETCH,
    max_steps: int | None = None,
) -> Tracking:
    """Track ``path`` with its planned ``times`` (N,) [s] from configuration ``q`` with the
    controller's closed-loop following, one ``controller.step(q, xdot_d, dt, target=x_d)``
    per control period ``dt`` [s]; x_d at the path parameter, xdot_d the secant to the next
    one.

    Online time law, a factor g in [``min_slowdown``, 1] on the planned speed: (1) ahead of
    each step, the joint velocities J^+ xdot_d of the planned motion (damped like the
    controller's) may use at most ``joint_speed_share`` of each joint's velocity limit, and
    change from one step to the next by at most that share of its acceleration limit (with
    the 3D safety layer's limits), the rest is left to the feedback and the null-space
    obstacle avoidance; (2) where a step
    still had to scale the task down (velocity_scale < 1, or the 3D safety layer's scale <
    1), the path parameter advances only by that share of its step and g drops to 90 % of
    it; (3) where the velocity limits cut the null-space motion (null_space_scale < 1)
    while the planned motion takes over half its share of some joint's limit, g drops by up
    to half, to leave the obstacle avoidance room; g recovers within ``recovery`` [s].
    Slowing down cannot bring back a path that is out of reach: with a position error above
    ``lost_error`` [m] rules (2) and (3) are off. The trajectory ends after ``max_stretch``
    times the planned duration (at least one control period; rounded up to whole periods)
    even if the path is not done, and after ``max_steps`` control steps (default and at most
    :data:`MAX_TRACKED_STEPS`, which bounds its memory) at the latest: :attr:`Tracking.s` then
    ends short of it and :attr:`Tracking.cut_off` says why. The plan may have at most
    :data:`MAX_PLANNED_STEPS` control steps."""
    start = _time.perf_counter()
    if not isinstance(path, WeldPath):
        raise ParameterError(f"path must be a WeldPath, got {show(path)}")
    dt = real("dt", dt, within=PERIOD)
    joint_speed_share = real("joint_speed_share", joint_speed_share, positive=True, within=SHARE)
    min_slowdown = real("min_slowdown", min_slowdown, positive=True, within=SHARE)
    recovery = real("recovery", recovery, within=DURATION)
    lost_error = real("lost_error", lost_error, positive=True, within=DISTANCE)
    max_stretch = real("max_stretch", max_stretch, within=STRETCH)
    start_time = real("start_time", start_time, non_negative=True)
    max_steps = MAX_TRACKED_STEPS if max_steps is None else max_steps
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer):
        raise ParameterError(f"max_steps must be an int, got {show(max_steps)}")
    if not 0 <= max_steps <= MAX_TRACKED_STEPS:
        raise ParameterError(
            f"max_steps = {max_steps!r} is outside its range [0, {MAX_TRACKED_STEPS}]"
        )
    times = np.asarray(times, dtype=float)
    if times.shape != path.s.shape or not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
        raise ParameterError(
            f"times must be {len(path)} finite non-decreasing planned times, one per path sample"
        )
    duration = float(times[-1])
    planned = duration / dt
    if not planned <= MAX_PLANNED_STEPS:
        raise ParameterError(
            f"the planned {duration:.6g} s is {planned:.3g} control steps of dt = {dt!r} s; at "
            f"most {MAX_PLANNED_STEPS}"
        )
    tau, g = 0.0, 1.0
    # one row per control instant: q, qdot, target, achieved, s, step diagnostics, slowdown
    rows: list[tuple] = []

    def target_at(t):
        s = np.interp(t, times, path.s)
        return s, path.at(s)

    # a plan shorter than a control period counts as one period
    stretched = math.ceil(max_stretch * max(planned, 1.0) - 1e-9)
    limit = min(stretched, int(max_steps))
    vmax = controller.velocity_limit
    threshold, max_damping = controller.damping_threshold, controller.max_damping
    layer = controller.safety_layer
    room = None if layer is None else joint_speed_share * layer.joint_acceleration * dt
    previous = np.zeros_like(vmax)  # the planned joint velocities of the last step
    while tau < duration - 1e-12 and len(rows) < limit:
        ahead_s, ahead_x = target_at(np.array([tau, min(duration, tau + dt)]))
        if len(rows) % PREDICTION_PERIOD == 0:  # the Jacobian changes slowly
            jac = controller.task_jacobian(q)
            gram = jac @ jac.T
            sigma = math.sqrt(max(float(np.linalg.eigvalsh(gram)[0]), 0.0))
            damping2 = max_damping**2 * max(0.0, 1.0 - (sigma / threshold) ** 2)
            inverse = jac.T @ np.linalg.inv(gram + (damping2 + 1e-12) * np.eye(len(jac)))
        planned = inverse @ controller.command((ahead_x[1] - ahead_x[0]) / dt)
        ratio = float(np.max(np.abs(planned) / vmax))
        use = max(min_slowdown, min(g, joint_speed_share / ratio if ratio > 0 else 1.0))
        if room is not None:  # and their change at most the share of the acceleration limits
            with np.errstate(divide="ignore", invalid="ignore"):
                top = np.where(planned > 0.0, (previous + room) / planned, np.inf)
                top = np.minimum(top, np.where(planned < 0.0, (previous - room) / planned, np.inf))
            use = max(min_slowdown, min(use, float(top.min())))
        previous = use * planned
        tau_next = min(duration, tau + use * dt)
        xd = ahead_x[0]
        step = controller.step(
            q, (path.at(np.interp(tau_next, times, path.s)) - xd) / dt, dt, target=xd
        )
        rows.append(
            (q, step.qdot, xd, step.x[:4], float(ahead_s[0]), step.velocity_scale,
             step.null_space_scale, step.sigma_min, step.damping, step.position_limited, use,
             safety_row(step.safety))
        )  # fmt: skip
        lost = float(np.max(np.abs(step.error[:3]))) > lost_error
        kept = step.velocity_scale * (1.0 if step.safety is None else step.safety.scale)
        scale = 1.0 if lost else kept
        tau += scale * (tau_next - tau)
        # the null space is cut and the planned motion takes a good part of the limits
        crowded = step.null_space_scale < 1.0 and ratio * use > 0.5 * joint_speed_share
        if not lost and (scale < 1.0 or crowded):
            cut = min(scale, 0.5 + 0.5 * step.null_space_scale if crowded else 1.0)
            g = max(min_slowdown, 0.9 * cut * use)
        else:
            g = min(1.0, g + dt / recovery)
        q = step.q
    cut_off = ""
    if tau < duration - 1e-12:
        what = "the start-up move" if startup else "the path"
        at = f"cut off at {float(np.interp(tau, times, path.s)):.4g} of {float(path.s[-1]):.4g} m"
        if len(rows) < stretched:  # the step cap came first
            cut_off = (
                f"{what} was not done after {len(rows)} steps of {dt:g} s, the most it was "
                f"given (an inspection tracks at most {MAX_TRACKED_STEPS} in all; planned "
                f"{duration:.3g} s): {at}"
            )
        else:
            cut_off = (
                f"{what} was not done after {max_stretch:g} times its planned {duration:.3g} s "
                f"({len(rows)} steps of {dt:g} s): {at}"
            )
    # the last row: where the trajectory ends, at rest
    end_s, end_x = target_at(np.array([min(tau, duration)]))
    previous = rows[-1][3] if rows else None
    sigma = rows[-1][7] if rows else math.nan
    if previous is not None:
        previous = controller.command(previous, "previous")
    achieved = controller.task_coordinates(q, previous=previous)[:4]
    rows.append(
        (q, np.zeros_like(q), end_x[0], achieved, float(end_s[0]), 1.0, 1.0, sigma, 0.0, False, g,
         final_safety_row(controller, q))
    )  # fmt: skip
    cols = [np.array(c) for c in zip(*rows, strict=True)]
    return Tracking(
        times=start_time + dt * np.arange(len(rows)),
        q=cols[0],
        qdot=cols[1],
        target=cols[2],
        achieved=cols[3],
        s=cols[4],
        phase=_phases(path, cols[4], startup),
        velocity_scale=cols[5],
        null_space_scale=cols[6],
        sigma_min=cols[7],
        damping=cols[8],
        position_limited=cols[9].astype(bool),
        slowdown=cols[10],
        planned_duration=duration,
        wall_time=_time.perf_counter() - start,
        **safety_columns([row[11] for row in rows]),
        cut_off=cut_off,
    )


def _concat(first: Tracking, second: Tracking) -> Tracking:
    """``first`` then ``second``, which starts where ``first`` ends (its last row dropped)."""
    keep = slice(0, len(first.times) - 1)
    return Tracking(
        **{
            name: np.concatenate([getattr(first, name)[keep], getattr(second, name)])
            for name in (
                "times",
                "q",
                "qdot",
                "target",
                "achieved",
                "s",
                "phase",
                "velocity_scale",
                "null_space_scale",
                "sigma_min",
                "damping",
                "position_limited",
                "slowdown",
                "clearance",
                "safety_scale",
            )
        },
        safety_reason=first.safety_reason[: len(first.times) - 1] + second.safety_reason,
        planned_duration=first.planned_duration + second.planned_duration,
        wall_time=first.wall_time + second.wall_time,
        cut_off="; ".join(reason for reason in (first.cut_off, second.cut_off) if reason),
    )


# -- clearances -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Clearances:
    """Developed-view clearances [m] of the robot's chain to the inlet circles, per row.

    ``frames`` the chain (:data:`CHAIN_FRAMES`): ``point`` (T, P) and ``link`` (T, P - 1)
    smallest distance of each point / link to any inlet circle (negative inside; inf
    without inlets); ``obstacle`` (T,) the closest inlet (-1 without); ``height`` (T, P - 1)
    the smallest height of each link above the pipe surface [m] (a straight link comes
    closest to the pipe between its ends; negative: inside the pipe wall)."""

    frames: tuple[str, ...]
    point: np.ndarray
    link: np.ndarray
    obstacle: np.ndarray
    height: np.ndarray | None = None

    @property
    def minimum(self) -> np.ndarray:
        """(T,) the smallest clearance of any point or link [m]."""
        return np.minimum(self.point.min(axis=1), self.link.min(axis=1))

    @property
    def lowest(self) -> np.ndarray:
        """(T,) the smallest height above the pipe surface of any point or link [m]."""
        return (
            self.height.min(axis=1) if self.height is not None else np.full(len(self.point), np.inf)
        )

    def closest(self) -> tuple[float, str, int, int]:
        """(clearance, point or link name, obstacle index, row) of the tightest spot."""
        p, lk = self.point.min(axis=0), self.link.min(axis=0)
        if p.min() <= lk.min():
            j = int(np.argmin(p))
            row, name, value = int(np.argmin(self.point[:, j])), self.frames[j], float(p[j])
        else:
            j = int(np.argmin(lk))
            row, value = int(np.argmin(self.link[:, j])), float(lk[j])
            name = f"{self.frames[j]}-{self.frames[j + 1]}"
        return value, name, int(self.obstacle[row]), row


def chain_clearances(
    model: pin.Model,
    qs: np.ndarray,
    pipe_radius: float,
    obstacles: Sequence[CircularObstacle],
    frames: Sequence[str] = CHAIN_FRAMES,
) -> Clearances:
    """Developed-view clearances of the chain ``frames`` to the inlet circles along the
    configurations ``qs`` (T, n) [rad]: the distance of each point, and of each straight
    link between consecutive points, to the circle (as :class:`robin_pin.Objective` measures
    them, margin 0); distances in l the short way round the pipe."""
    frames = tuple(f for f in frames if model.existFrame(f))
    ids = [model.getFrameId(f) for f in frames]
    data = model.createData()
    T, P = len(qs), len(ids)
    origins = np.empty((T, P, 3))
    for t, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        origins[t] = [data.oMf[i].translation for i in ids]
    # the point of each link nearest to the pipe axis
    a, d = origins[:, :-1, :2], np.diff(origins[:, :, :2], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.clip(np.nan_to_num(-np.sum(a * d, -1) / np.sum(d**2, -1)), 0.0, 1.0)
    height = np.linalg.norm(a + k[..., None] * d, axis=-1) - pipe_radius
    if not obstacles:
        inf = np.full((T, P), math.inf)
        return Clearances(frames, inf, inf[:, 1:], np.full(T, -1), height)
    points = point_coordinates(origins, pipe_radius)[..., :2]  # (T, P, 2)
    centres = np.array([[o.l, o.z] for o in obstacles])  # (m, 2)
    radii = np.array([o.radius for o in obstacles])
    rows = max(1, _CHUNK // (len(obstacles) * P))  # bounded memory: rows at a time
    parts = [
        _chain_part(points[t : t + rows], centres, radii, pipe_radius) for t in range(0, T, rows)
    ]
    point, link, closest = (np.concatenate(c) for c in zip(*parts, strict=True))
    return Clearances(frames, point, link, closest, height)


def _chain_part(points: np.ndarray, centres: np.ndarray, radii: np.ndarray, pipe_radius: float):
    """(point, link, closest obstacle) of :func:`chain_clearances` for rows ``points``."""
    rel = points[None] - centres[:, None, None, :]  # (m, T, P, 2) relative to each centre
    rel[..., 0] = wrap_l(rel[..., 0], pipe_radius)
    seg = np.diff(points, axis=1)  # (T, P - 1, 2), each link written from its start
    seg[..., 0] = wrap_l(seg[..., 0], pipe_radius)
    length2 = np.sum(seg**2, axis=-1)
    start = rel[:, :, :-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(length2 > 0, -np.sum(start * seg, axis=-1) / length2, 0.0)
    closest = start + np.clip(k, 0.0, 1.0)[..., None] * seg
    point = np.hypot(rel[..., 0], rel[..., 1]) - radii[:, None, None]  # (m, T, P)
    link = np.hypot(closest[..., 0], closest[..., 1]) - radii[:, None, None]
    per_obstacle = np.minimum(point.min(axis=2), link.min(axis=2))  # (m, T)
    return point.min(axis=0), link.min(axis=0), np.argmin(per_obstacle, axis=0)


def _clearance_3d(robot: pin.RobotWrapper, pipe_radius, obstacles, qs) -> dict[str, Any]:
    """3D clearances [m] of the collision geometry from :mod:`robin_pin.clearance` where it
    is available: to the inlets (every link) and to the main pipe (every link but the rail,
    its carriage and the probe, which is meant to touch the pipe)."""
    try:
        from robin_pin.clearance import DEFAULT_EXCLUDE, ClearanceModel, Environment
    except ImportError as error:
        return {"available": False, "reason": f"robin_pin.clearance: {error}"}
    try:
        exclude = (*DEFAULT_EXCLUDE, *((link, "pipe") for link in PROBE_LINKS))
        model = ClearanceModel(robot, Environment(pipe_radius, obstacles), exclude=exclude)
        trace = model.along(qs)
        inlets = trace.inlet_distance
        pipe = trace.to("pipe") if "pipe" in trace.obstacles else np.full(len(qs), math.inf)
    except (RobinError, AttributeError, TypeError, ValueError) as error:
        return {"available": False, "reason": f"robin_pin.clearance: {error}"}
    row = int(np.argmin(inlets)) if len(inlets) else 0
    return {
        "available": True,
        "rows_checked": len(qs),
        "min_inlet_m": _num(float(np.min(inlets)) if len(inlets) else math.inf),
        "closest_link": trace.link[row] if len(trace.link) else "",
        "min_pipe_m": _num(float(np.min(pipe)) if len(pipe) else math.inf),
    }


# -- coverage -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Coverage:
    """What of the weld was inspected: weld stations binned along u, bin ``edges`` (B + 1,)
    [m] and ``state`` (B,) index into :data:`STATES` (the worst state of the bin's path
    samples); ``length`` of the weld [m]."""

    edges: np.ndarray
    state: np.ndarray
    length: float

    def fractions(self) -> dict[str, float]:
        """Share of the weld length in each state."""
        width = np.diff(self.edges)
        total = float(width.sum()) or 1.0
        return {name: float(width[self.state == i].sum() / total) for i, name in enumerate(STATES)}

    def intervals(self) -> list[tuple[str, float, float]]:
        """Runs of equal state along the weld: (state, u_start, u_end) [m]."""
        out: list[tuple[str, float, float]] = []
        if not len(self.state):
            return out
        start = 0
        for i in range(1, len(self.state) + 1):
            if i == len(self.state) or self.state[i] != self.state[start]:
                out.append(
                    (STATES[int(self.state[start])], float(self.edges[start]), float(self.edges[i]))
                )
                start = i
        return out


def _row_states(
    tracking: Tracking, clearance: np.ndarray, tolerance: float, heading_tolerance: float
) -> np.ndarray:
    """The state of each row: out of reach where the probe is off the path by more than the
    tolerance or the task Jacobian is (nearly) singular (damped); blocked for the arm where a
    point or link of the chain is inside an inlet circle."""
    e = np.abs(tracking.error)
    out = np.zeros(len(tracking.times), dtype=int)
    reach = (
        (e[:, :3].max(axis=1) > tolerance)
        | (e[:, 3] > heading_tolerance)
        | (tracking.damping > 0.0)
    )
    out[reach] = STATES.index("out_of_reach")
    out[clearance < 0.0] = STATES.index("blocked_arm")
    # off the path because the 3D safety layer held the robot: by an inlet, or by anything else
    held = reach & (tracking.safety_scale < 1.0)
    by_inlet = np.array([" - inlet_" in reason for reason in tracking.safety_reason], dtype=bool)
    out[held & by_inlet] = STATES.index("blocked_inlet")
    out[held & ~by_inlet] = STATES.index("blocked_arm")
    return out


def _stalled_state(tracking: Tracking, rows: np.ndarray) -> int:
    """The state of the stations a stalled time law never reached: blocked by an inlet (or
    for the arm) when the 3D safety layer was holding the robot there at the end (the last
    row before the one at rest), else out of reach."""
    last = rows[-2] if rows.size > 1 else rows[-1]
    if tracking.safety_scale[last] < 1.0:
        by_inlet = " - inlet_" in tracking.safety_reason[last]
        return STATES.index("blocked_inlet" if by_inlet else "blocked_arm")
    return STATES.index("out_of_reach")


def coverage(
    path: WeldPath,
    tracking: Tracking,
    clearance: np.ndarray,
    tolerance: float = 1e-4,
    heading_tolerance: float = math.radians(0.5),
    resolution: float = 1e-3,
) -> Coverage:
    """The coverage of the weld of ``path`` by the inspection rows of ``tracking`` (with the
    arm's ``clearance`` (T,) [m] per row), in bins of ``resolution`` [m] along the weld:
    blocked by an inlet where the path point is inside (or on) an inlet circle, blocked for
    the arm where its clearance is negative (:func:`inspect_weld`: a point or link inside an
    inlet circle or below the pipe surface), out of reach where the tracking error is above
    ``tolerance`` [m] / ``heading_tolerance`` [rad], the Jacobian nearly singular (damped)
    or the time law stalled before reaching the station; blocked by an inlet (or for the
    arm) also where the 3D safety layer held the robot off the path by an inlet (or by
    anything else), and beyond, when it stalled so; inspected elsewhere."""
    length = path.length
    resolution = real("resolution", resolution, within=SPACING)
    tolerance = real("tolerance", tolerance, positive=True, within=DISTANCE)
    heading_tolerance = real(
        "heading_tolerance", heading_tolerance, positive=True, within=HEADING_TOLERANCE
    )
    nb = max(1, _count("coverage", length, resolution) - 1)
    edges = np.linspace(0.0, length, nb + 1)
    state = np.full(nb, -1)
    rows = np.flatnonzero(tracking.phase == PHASES.index("inspect"))
    row_state = _row_states(tracking, clearance, tolerance, heading_tolerance)[rows]
    if rows.size:
        samples = np.flatnonzero(path.inspect)
        k = np.clip(np.searchsorted(tracking.s[rows], path.s[samples]), 0, rows.size - 1)
        worst = np.maximum(row_state[k], row_state[np.maximum(k - 1, 0)])
        reached = path.s[samples] <= tracking.s[rows[-1]] + 1e-9  # a stalled time law
        worst = np.where(reached, worst, _stalled_state(tracking, rows))
        bins = np.clip(np.searchsorted(edges, path.u[samples], side="right") - 1, 0, nb - 1)
        np.maximum.at(state, bins, worst)
    if path.blocked.size:
        bins = np.clip(np.searchsorted(edges, path.blocked, side="right") - 1, 0, nb - 1)
        state[bins] = STATES.index("blocked_inlet")
    # bins no sample fell in (finer than the path): take the nearest sampled bin
    known = np.flatnonzero(state >= 0)
    if known.size == 0:
        state[:] = STATES.index("blocked_inlet")
    elif known.size < nb:
        nearest = known[np.clip(np.searchsorted(known, np.arange(nb)), 0, known.size - 1)]
        state = np.where(state >= 0, state, state[nearest])
    return Coverage(edges, state, length)


# -- inspection -----------------------------------------------------------------------------
#: The range of each inspection setting (all > 0 but ``clearance_3d_period``, which may be 0).
SETTINGS_RANGES: dict[str, Range] = {
    "speed": SPEED,
    "transit_speed": SPEED,
    "alpha_rate": ANGULAR_SPEED,
    "acceleration": PATH_ACCELERATION,
    "spacing": SPACING,
    "position_tolerance": DISTANCE,
    "heading_tolerance": HEADING_TOLERANCE,
    "bypass_clearance": DISTANCE,
    "joint_speed_share": SHARE,
    "clearance_3d_period": DURATION,
}


@dataclass(frozen=True)
class InspectionSettings:
    """How welds are inspected: probe ``speed`` [m/s] on the weld (a weld's own speed
    overrides it), ``transit_speed`` [m/s] of the start-up move, ``alpha_rate`` [rad/s],
    ``acceleration`` [m/s^2], path sample ``spacing`` [m], ``position_tolerance`` [m] on l,
    z, h and ``heading_tolerance`` [rad] on alpha for a station to count as inspected,
    ``bypass_clearance`` [m] of transit arcs round an inlet, ``joint_speed_share`` (0, 1] of
    each joint's velocity limit the planned motion may take (see :func:`follow`),
    ``clearance_3d_period`` [s] between the rows checked in 3D (0: no 3D check)."""

    speed: float = 0.03
    transit_speed: float = 0.05
    alpha_rate: float = 0.5
    acceleration: float = 0.1
    spacing: float = 5e-4
    position_tolerance: float = 1e-4
    heading_tolerance: float = math.radians(0.5)
    bypass_clearance: float = 0.04
    joint_speed_share: float = 0.3
    clearance_3d_period: float = 0.2

    def __post_init__(self) -> None:
        for name, within in SETTINGS_RANGES.items():
            value = real(name, getattr(self, name), positive=name != "clearance_3d_period")
            if name != "clearance_3d_period" or value != 0.0:  # 0: no 3D check
                value = real(name, value, within=within)
            _set(self, name, value)


@dataclass(frozen=True)
class Inspection:
    """One weld inspected: the ``weld``, its ``path`` (l and alpha as tracked), the
    ``startup`` move, the whole ``tracking`` (start-up then weld), the chain ``clearances``
    per row, the weld ``coverage``, 3D clearances ``clearance_3d`` (a dict), the
    ``settings``, joint names and limits of the robot, ``pipe_radius`` [m], ``obstacles``,
    ``l_offset`` [m] the whole turns 2 pi R by which the weld was moved (l unwrapped)."""

    weld: Weld
    path: WeldPath
    startup: WeldPath
    tracking: Tracking
    clearances: Clearances
    coverage: Coverage
    clearance_3d: dict[str, Any]
    settings: InspectionSettings
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    pipe_radius: float
    obstacles: tuple[CircularObstacle, ...]
    l_offset: float = 0.0

    def centreline(self) -> Centreline:
        """The weld centreline, moved by whole turns to where it was inspected."""
        line = self.weld.geometry.centreline(self.pipe_radius, self.settings.spacing)
        return replace(line, l=line.l + self.l_offset)


def inspect_weld(
    scenario,
    weld: Weld,
    robot: pin.RobotWrapper | None = None,
    settings: InspectionSettings | None = None,
    q: np.ndarray | None = None,
    controller: JogController | None = None,
) -> Inspection:
    """Inspect ``weld`` with the robot and controller of ``scenario`` (a
    :class:`robin_pin.Scenario`, developed-view mode), from configuration ``q`` (default the
    scenario's start): the start-up move to the start of the path, then the path; the
    obstacle avoidance of the controller is on throughout. Each of the two is cut off if it
    is not done after :data:`MAX_STRETCH` times its planned duration, and the inspection
    after :data:`MAX_TRACKED_STEPS` control steps in all (reported); a plan of more than
    :data:`MAX_PLANNED_STEPS` control steps is refused (ParameterError, not naming the weld:
    the caller does)."""
    settings = settings or InspectionSettings()
    if not isinstance(weld, Weld):
        raise ParameterError(f"weld must be a Weld, got {show(weld)}")
    if not isinstance(settings, InspectionSettings):
        raise ParameterError(f"settings must be InspectionSettings, got {show(settings)}")
    if scenario.mode != "developed_view":
        raise ScenarioError(
            f"{scenario.source}: weld inspection needs controller.mode 'developed_view'"
        )
    robot = robot or scenario.load_robot()
    controller = controller or scenario.controller(robot)
    q = scenario.start_configuration(robot) if q is None else np.asarray(q, dtype=float)
    radius, obstacles, dt = scenario.pipe_radius, tuple(scenario.obstacles), scenario.dt
    law = TimeLaw(weld.speed or settings.speed, settings.alpha_rate, settings.acceleration)
    transit = TimeLaw(settings.transit_speed, settings.alpha_rate, settings.acceleration)
    path = plan_path(weld, radius, obstacles, settings.spacing, settings.bypass_clearance)
    x0 = controller.task_coordinates(q)
    # the whole path shifted by turns: its start nearest to where the start-up move ends
    last = x0[0]
    for point in weld.approach:
        last = float(unwrap_l(point[0], last, radius))
    l_offset = float(unwrap_l(path.x[0, 0], last, radius) - path.x[0, 0])
    path = path.shifted(l_offset)
    startup = startup_path(
        x0,
        path.x[0],
        radius,
        weld.approach,
        obstacles,
        settings.spacing,
        settings.bypass_clearance,
        settings.transit_speed / settings.alpha_rate,
    )
    path = path.shifted(0.0, float(startup.x[-1, 3] - path.x[0, 3]))
    startup_times, weld_times = time_law(startup, transit), time_law(path, law)
    planned = float(startup_times[-1] + weld_times[-1])
    if not planned / dt <= MAX_PLANNED_STEPS:
        raise ParameterError(  # the caller names the weld
            f"the plan is {planned:.6g} s (start-up {startup.s[-1]:.4g} m at "
            f"{transit.speed!r} m/s, weld path {path.s[-1]:.4g} m at speed {law.speed!r} m/s), "
            f"{planned / dt:.3g} control steps of dt = {dt!r} s; at most {MAX_PLANNED_STEPS}"
        )
    controller.reset()
    share = settings.joint_speed_share
    first = follow(
        controller, q, startup, startup_times, dt, startup=True, joint_speed_share=share,
        max_steps=MAX_TRACKED_STEPS,
    )  # fmt: skip
    second = follow(
        controller, first.q[-1], path, weld_times, dt,
        start_time=float(first.times[-1]), joint_speed_share=share,
        max_steps=max(0, MAX_TRACKED_STEPS - (len(first.times) - 1)),
    )  # fmt: skip
    tracking = _concat(first, second)
    clearances = chain_clearances(robot.model, tracking.q, radius, obstacles)
    # blocked where a body is inside something in 3D (the safety layer's record of every
    # step), or, without the safety layer, where the developed view has the chain inside an
    # inlet circle or the pipe wall
    arm = np.minimum(clearances.minimum, clearances.lowest)
    if np.all(np.isfinite(tracking.clearance)):
        arm = np.minimum(
            tracking.clearance[:, :3].min(axis=1), tracking.clearance[:, 3] + CONTACT_DEPTH
        )
    cov = coverage(path, tracking, arm, settings.position_tolerance, settings.heading_tolerance)
    if settings.clearance_3d_period > 0 and obstacles:
        every = max(1, round(settings.clearance_3d_period / dt))
        rows = np.unique(
            np.append(np.arange(0, len(tracking.q), every), np.argmin(clearances.minimum))
        )
        c3d = _clearance_3d(robot, radius, obstacles, tracking.q[rows])
    else:
        c3d = {"available": False, "reason": "not requested"}
    model = robot.model
    return Inspection(
        weld=weld,
        path=path,
        startup=startup,
        tracking=tracking,
        clearances=clearances,
        coverage=cov,
        clearance_3d=c3d,
        settings=settings,
        joint_names=tuple(model.names)[1:],
        lower=model.lowerPositionLimit.copy(),
        upper=model.upperPositionLimit.copy(),
        velocity_limit=model.velocityLimit.copy(),
        pipe_radius=radius,
        obstacles=obstacles,
        l_offset=l_offset,
    )


# -- report ---------------------------------------------------------------------------------
def _num(value: float) -> float | str:
    """A JSON-safe number (inf and nan as strings)."""
    return value if math.isfinite(value) else str(value)


def _errors(e: np.ndarray) -> dict[str, dict[str, float]]:
    if not len(e):
        return {}
    a = np.abs(e)
    rms = np.sqrt(np.mean(e**2, axis=0))
    return {
        "max": {
            "l_m": float(a[:, 0].max()),
            "z_m": float(a[:, 1].max()),
            "h_m": float(a[:, 2].max()),
            "alpha_deg": math.degrees(float(a[:, 3].max())),
        },
        "rms": {
            "l_m": float(rms[0]),
            "z_m": float(rms[1]),
            "h_m": float(rms[2]),
            "alpha_deg": math.degrees(float(rms[3])),
        },
    }


def _lowest(inspection: Inspection) -> dict[str, Any]:
    """Where the arm comes closest to the main pipe surface (developed view h)."""
    c, times = inspection.clearances, inspection.tracking.times
    row, j = np.unravel_index(int(np.argmin(c.height)), c.height.shape)
    return {
        "min_height_m": float(c.height[row, j]),
        "where": f"{c.frames[j]}-{c.frames[j + 1]}",
        "time_s": float(times[row]),
        "below_steps": int(np.sum(c.lowest < 0.0)),
    }


def inspection_report(inspection: Inspection) -> dict[str, Any]:
    """The numbers of an inspection as a JSON-ready dict (lengths [m], angles [deg] where the
    key says so, times [s])."""
    tr, weld, st = inspection.tracking, inspection.weld, inspection.settings
    phase = tr.phase
    on_weld = phase != PHASES.index("startup")
    inspecting = phase == PHASES.index("inspect")
    error = tr.error
    value, where, obstacle, row = inspection.clearances.closest()
    margins = np.minimum(tr.q - inspection.lower, inspection.upper - tr.q).min(axis=0)
    j = int(np.argmin(margins))
    at_limit = tr.position_limited
    ratio = np.abs(tr.qdot) / inspection.velocity_limit
    fractions = inspection.coverage.fractions()
    max_error = np.abs(error[inspecting]).max(axis=0) if inspecting.any() else np.zeros(4)
    within = bool(
        inspecting.any()
        and max_error[:3].max() <= st.position_tolerance
        and max_error[3] <= st.heading_tolerance
    )
    report = {
        "weld": {
            "name": weld.name,
            "kind": weld.kind,
            "pattern": weld.pattern.kind,
            "length_m": inspection.path.length,
            "path_length_m": float(inspection.path.s[-1]),
            "standoff_m": weld.standoff,
            "height_m": weld.height,
            "heading_deg": math.degrees(weld.heading),
            "reverse": weld.reverse,
        },
        "time": {
            "startup_s": float(tr.times[on_weld][0] - tr.times[0])
            if on_weld.any()
            else tr.duration,
            "weld_s": float(tr.times[-1] - tr.times[on_weld][0]) if on_weld.any() else 0.0,
            "total_s": tr.duration,
            "planned_s": tr.planned_duration,
            "slowed_steps": int(np.sum(tr.slowdown < 1.0)),
            "min_slowdown": float(tr.slowdown.min()),
            "velocity_limited_steps": int(np.sum(tr.velocity_scale < 1.0)),
            "control_period_s": float(tr.times[1] - tr.times[0]) if len(tr.times) > 1 else 0.0,
            "steps": len(tr.times),
            "wall_s": tr.wall_time,
            "max_stretch": MAX_STRETCH,
            "cut_off": bool(tr.cut_off),
            "cut_off_reason": tr.cut_off,
        },
        "tracking_error": {
            "inspect": _errors(error[inspecting]),
            "weld_incl_transit": _errors(error[on_weld]),
            "startup": _errors(error[~on_weld]),
        },
        "tolerance": {
            "position_m": st.position_tolerance,
            "heading_deg": math.degrees(st.heading_tolerance),
            "met": within,
        },
        "clearance": {
            "developed_view": {
                "min_m": _num(value),
                "where": where,
                "obstacle": obstacle,
                "time_s": float(tr.times[row]),
                "min_point_m": _num(float(inspection.clearances.point.min())),
                "min_link_m": _num(float(inspection.clearances.link.min())),
                "frames": list(inspection.clearances.frames),
                "inside_steps": int(np.sum(inspection.clearances.minimum < 0.0)),
            },
            "pipe_surface": _lowest(inspection),
            "3d": inspection.clearance_3d,
        },
        "joint_limits": {
            "min_margin_rad": float(margins[j]),
            "joint": inspection.joint_names[j],
            "margins_rad": {
                n: float(m) for n, m in zip(inspection.joint_names, margins, strict=True)
            },
            "crossed": bool(
                np.any(tr.q < inspection.lower - 1e-12) or np.any(tr.q > inspection.upper + 1e-12)
            ),
            "steps_at_limit": int(at_limit.sum()),
            "max_velocity_ratio": float(ratio.max()),
            "rail_travel_rad": float(np.ptp(tr.q[:, 0])),
        },
        "singularity": {
            "min_sigma": float(np.nanmin(tr.sigma_min)),
            "damped_steps": int(np.sum(tr.damping > 0.0)),
        },
        "coverage": {
            **{f"{k}_fraction": v for k, v in fractions.items()},
            "intervals": [
                {"state": s, "u_start_m": a, "u_end_m": b}
                for s, a, b in inspection.coverage.intervals()
            ],
        },
    }
    body = tr.clearance.min(axis=0)  # every control step, per body group
    checked = bool(np.all(np.isfinite(tr.clearance)))
    report["clearance"]["3d_every_step"] = {
        "checked": checked,
        **{
            f"min_{name}_m": _num(float(v))
            for name, v in zip(GroupClearance._fields, body, strict=True)
        },
        "slowed_steps": int(np.sum(tr.safety_scale < 1.0)),
        "halted_steps": int(np.sum(tr.safety_scale == 0.0)),
        "contact_depth_allowed_m": CONTACT_DEPTH,
    }
    report["ok"] = bool(
        within
        and checked
        and not touches(GroupClearance(*body))
        and not report["joint_limits"]["crossed"]
        and fractions["inspected"] == 1.0
        and not tr.cut_off
    )
    return report


def _mm(value: float | str) -> str:
    return f"{1e3 * value:.2f} mm" if isinstance(value, float) else f"{value} m"


def format_report(report: dict[str, Any]) -> str:
    """The report as a few lines of text."""
    w, t, c = report["weld"], report["time"], report["clearance"]
    lines = [
        f"weld {w['name']!r}: {w['kind']}, {w['pattern']}, {w['length_m']:.4f} m of weld, "
        f"{w['path_length_m']:.4f} m of path",
        f"time: start-up {t['startup_s']:.2f} s, weld {t['weld_s']:.2f} s, total "
        f"{t['total_s']:.2f} s (planned {t['planned_s']:.2f} s; slowed {t['slowed_steps']} "
        f"steps; {t['steps']} steps computed in {t['wall_s']:.1f} s)",
    ]
    if t.get("cut_off"):
        lines.append(f"CUT OFF: {t['cut_off_reason']}")
    for phase in ("inspect", "startup"):
        e = report["tracking_error"][phase]
        if e:
            m, r = e["max"], e["rms"]
            lines.append(
                f"tracking error {phase}: max l {m['l_m'] * 1e3:.3g}, z {m['z_m'] * 1e3:.3g}, "
                f"h {m['h_m'] * 1e3:.3g} mm, alpha {m['alpha_deg']:.3g} deg; rms l "
                f"{r['l_m'] * 1e3:.3g}, z {r['z_m'] * 1e3:.3g}, h {r['h_m'] * 1e3:.3g} mm, "
                f"alpha {r['alpha_deg']:.3g} deg"
            )
    tol = report["tolerance"]
    lines.append(
        f"tolerance {tol['position_m'] * 1e3:g} mm / {tol['heading_deg']:g} deg: "
        f"{'met' if tol['met'] else 'NOT met'}"
    )
    dv = c["developed_view"]
    lines.append(
        f"clearance (developed view): min {_mm(dv['min_m'])} at {dv['where']} to inlet "
        f"{dv['obstacle']} (t = {dv['time_s']:.2f} s); {dv['inside_steps']} steps inside"
    )
    ps = c["pipe_surface"]
    lines.append(
        f"height above the pipe (developed view): min {_mm(ps['min_height_m'])} at {ps['where']} "
        f"(t = {ps['time_s']:.2f} s); {ps['below_steps']} steps below the surface"
    )
    d3 = c["3d"]
    if d3.get("available"):
        lines.append(
            f"clearance (3D, {d3['rows_checked']} poses): inlets {_mm(d3['min_inlet_m'])} "
            f"({d3['closest_link']}), main pipe {_mm(d3['min_pipe_m'])} (probe excluded)"
        )
    else:
        lines.append(f"clearance (3D): unavailable ({d3.get('reason', '')})")
    e3 = c["3d_every_step"]
    if e3["checked"]:
        lines.append(
            f"clearance (3D, every step): arm {_mm(e3['min_arm_m'])}, holder "
            f"{_mm(e3['min_holder_m'])}, probe {_mm(e3['min_probe_m'])}, probe contact with "
            f"the pipe {_mm(e3['min_contact_m'])}; {e3['slowed_steps']} steps slowed, "
            f"{e3['halted_steps']} halted by the safety layer"
        )
    else:
        lines.append("clearance (3D, every step): not checked (no safety layer)")
    jl = report["joint_limits"]
    lines.append(
        f"joint limits: min margin {jl['min_margin_rad']:.4f} rad ({jl['joint']}), "
        f"{'CROSSED' if jl['crossed'] else 'never crossed'}, {jl['steps_at_limit']} steps "
        f"stopped at a limit; max |qdot|/limit {jl['max_velocity_ratio']:.3f}; rail travel "
        f"{jl['rail_travel_rad']:.3f} rad"
    )
    sg = report["singularity"]
    lines.append(f"sigma_min {sg['min_sigma']:.4f}, damped steps {sg['damped_steps']}")
    cov = report["coverage"]
    lines.append(
        "coverage: " + ", ".join(f"{s} {cov[f'{s}_fraction'] * 100:.1f} %" for s in STATES)
    )
    for item in cov["intervals"]:
        if item["state"] != "inspected":
            lines.append(f"  {item['state']}: u {item['u_start_m']:.4f} .. {item['u_end_m']:.4f} m")
    lines.append("OK" if report["ok"] else "NOT OK")
    return "\n".join(lines)


def write_trajectory(inspection: Inspection, path: str | Path) -> None:
    """The joint trajectory as CSV, one row per control instant: ``time`` [s], ``phase``
    (startup / inspect / transit), path parameter ``s`` [m], the joint positions [rad]
    and velocities [rad/s] (applied until the next row), the planned probe pose
    ``l_d, z_d, h_d, alpha_d`` and the achieved ``l, z, h, alpha`` [m, rad] (l unwrapped),
    and the developed-view ``clearance`` [m] of the chain."""
    tr = inspection.tracking
    names = inspection.joint_names
    with atomic_open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "time",
                "phase",
                "s",
                *names,
                *(f"{n}_velocity" for n in names),
                "l_d",
                "z_d",
                "h_d",
                "alpha_d",
                "l",
                "z",
                "h",
                "alpha",
                "clearance",
            ]
        )
        clearance = inspection.clearances.minimum
        for i in range(len(tr.times)):
            writer.writerow(
                [
                    repr(float(tr.times[i])),
                    PHASES[int(tr.phase[i])],
                    repr(float(tr.s[i])),
                    *map(repr, map(float, tr.q[i])),
                    *map(repr, map(float, tr.qdot[i])),
                    *map(repr, map(float, tr.target[i])),
                    *map(repr, map(float, tr.achieved[i])),
                    repr(float(clearance[i])),
                ]
            )


# -- weld scenarios -------------------------------------------------------------------------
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


def _weld(source: str, key: str, table: Any, obstacles: Sequence[CircularObstacle]) -> Weld:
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


def heading_turn(
    weld: Weld,
    pipe_radius: float,
    obstacles: Sequence[CircularObstacle] = (),
    spacing: float = 5e-4,
) -> float:
    """A lower bound [rad] of the heading change along the path of ``weld``
    (:func:`plan_path`), from its centreline alone: the probe heading follows the weld
    tangent (alpha = tangent + heading), so the path turns by at least the tangent's net
    change (a full turn round a saddle, 0 on a straight weld), unless an inlet blocks an end
    of the path (samples there are dropped), when 0 is returned. Its
    :func:`time_law` takes at least this / ``alpha_rate``."""
    try:
        line = weld.geometry.centreline(pipe_radius, spacing)
    except ParameterError:
        return 0.0
    tangent = np.unwrap(line.tangent)
    turn = abs(float(tangent[-1] - tangent[0]))
    if turn < 1e-9:
        return 0.0
    half = 0.5 * weld.pattern.band_width if weld.pattern.kind == "raster" else 0.0
    ends = np.array([0, -1])
    for offset in (weld.standoff - half, weld.standoff + half):  # the ends of the path
        l = line.l[ends] + offset * np.sin(line.tangent[ends])
        z = line.z[ends] - offset * np.cos(line.tangent[ends])
        if np.any(_inside(l, z, tuple(obstacles), pipe_radius) >= 0):
            return 0.0
    return turn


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


__all__ = [
    "CHAIN_FRAMES",
    "KINDS",
    "PATTERNS",
    "PHASES",
    "STATES",
    "Centreline",
    "CircumferentialWeld",
    "Clearances",
    "Coverage",
    "Inspection",
    "InspectionSettings",
    "LongitudinalWeld",
    "SaddleWeld",
    "ScanPattern",
    "TimeLaw",
    "Tracking",
    "Weld",
    "WeldPath",
    "WeldScenario",
    "chain_clearances",
    "coverage",
    "follow",
    "format_report",
    "heading_turn",
    "inspect_weld",
    "inspection_report",
    "load_weld_scenario",
    "plan_path",
    "startup_path",
    "time_law",
    "write_trajectory",
]
