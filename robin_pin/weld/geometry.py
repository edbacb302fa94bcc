"""Weld geometry in the developed view: circumferential, longitudinal and saddle welds and
their centrelines, the scan pattern (:data:`PATTERNS`) and the :class:`Weld` to inspect."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robin_pin.checks import (
    ANGLE,
    DEGREES,
    HEIGHT,
    LENGTH,
    POSITION,
    SPEED,
    real,
)
from robin_pin.exceptions import ParameterError
from robin_pin.scenario import show
from robin_pin.weld.bounds import MAX_APPROACH, _count, _set, check_radius

KINDS: tuple[str, ...] = ("circumferential", "longitudinal", "saddle")
PATTERNS: tuple[str, ...] = ("along", "raster")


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

    def at(self, u: np.ndarray | float) -> tuple[Any, Any, Any]:
        """(l, z, tangent) at stations ``u`` [m], linearly interpolated (tangent unwrapped):
        arrays for an array ``u``, numbers for a number."""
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
        assert self.start_deg is not None  # set by __post_init__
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
