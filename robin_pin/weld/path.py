"""Probe paths: :func:`plan_path` samples a weld's scan pattern into a :class:`WeldPath`,
bypassing inlets on transit arcs; :func:`startup_path` is the start-up move to it. Both
are capped at :data:`~robin_pin.weld.bounds.MAX_SAMPLES` samples."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from robin_pin.checks import (
    DISTANCE,
    POSITION,
    SPEED,
    Range,
    real,
)
from robin_pin.developed_view import unwrap_l, wrap_l
from robin_pin.exceptions import ParameterError
from robin_pin.plant import Inlet
from robin_pin.scenario import show
from robin_pin.weld.bounds import ANGULAR_SPEED, MAX_SAMPLES, SPACING, _count, check_radius
from robin_pin.weld.geometry import Centreline, ScanPattern, Weld, _approach_points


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


def _join(
    pieces: Sequence[_Piece],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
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


def _inside(l, z, obstacles: Sequence[Inlet], radius: float, inflate: float = 0.0) -> np.ndarray:
    """Index of the first inlet circle, grown by ``inflate`` [m], containing each point (or
    on it), -1 outside all."""
    out = np.full(np.shape(l), -1)
    for j in reversed(range(len(obstacles))):
        o = obstacles[j]
        d = np.hypot(wrap_l(np.asarray(l) - o.l, radius), np.asarray(z) - o.z)
        out = np.where(d <= (o.radius + inflate) * (1.0 + 1e-9), j, out)
    return out


def _arc(a, b, obstacle: Inlet, clearance: float, spacing: float, radius: float):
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
    obstacles: Sequence[Inlet] = (),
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
    obstacles: Sequence[Inlet] = (),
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
