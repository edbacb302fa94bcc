"""The exact envelope of a branch-pipe inlet in the developed view, beside the report's circle.

A branch of radius r perpendicular to a main pipe of radius R, its axis the half-line from
(0, 0, z0) along e = (cos phi0, sin phi0, 0), phi0 = l0 / R. A point at height h above the
main pipe surface, developed-view coordinates (l, z, h), rho = R + h, u = (l - l0) / R
(wrapped to [-pi, pi)), has the squared distance from the branch axis half-line

    s^2 = (z - z0)^2 + rho^2 S(u),   S(u) = sin^2 u  if cos u >= 0  else 1

(for cos u < 0 the nearest point of the half-line is its start on the pipe axis). On the
surface (h = 0) the envelope, where the branch meets the main pipe, is

    g(l, z) = (z - z0)^2 + R^2 sin^2((l - l0) / R) - r^2 = 0,   g < 0 inside,

the formula of the issue, cut to the front half cos u >= 0: the raw formula has a second,
spurious zero set round l0 +- pi R (the other end of the axis line). S is C^1 (S = 1 and
S' = 0 at cos u = 0), so g is a C^1 obstacle function everywhere. Gradient:

    dg/dl = rho^2 sin(2u) / R [cos u >= 0],   dg/dz = 2 (z - z0),
    dg/dh = 2 rho S(u).

``sqrt(s^2) - r`` is the exact 3D distance of the point from the branch's cylindrical
surface, as long as the point is outside the main pipe and the foot of its perpendicular
on the branch axis lies within the branch (0 <= rho cos u <= R + height).

The circle of radius r around (l0, z0) lies inside the envelope (asin x >= x): the circle
model misses a rim whose width is largest on z = z0, R asin(r / R) - r (about r^3 / 6R^2
for a small inlet, 8.8 mm for r = 0.6 R at R = 0.203 m, 0.57 R for an equal tee). For points
high above the surface the true cross-section is narrower in l (R asin(r / rho)) and the
circle is conservative from the height :func:`crossover_height` on.

The objective measures an inlet (:class:`robin_pin.plant.Inlet`) of envelope ``"exact"`` by
s^2, one of envelope ``"circle"`` by the circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robin_pin.checks import LENGTH, POSITION, real, real_array
from robin_pin.developed_view import wrap_l
from robin_pin.exceptions import ParameterError

#: Ranges of the arguments: the pipe radius R and the inlet radius r are lengths (1 mm to
#: 10 m, r <= R), coordinates l, z, h, l0, z0 positions within 1 km (so no square of them
#: overflows), ``margin`` 0 or 0.1 mm to 1 m, weights 0 to 1e6 (:mod:`robin_pin.checks`).
#: Most samples of :func:`compare_circle` and :func:`segment_minimum`.
MAX_SAMPLES = 1_000_000


def check_radius(radius: object) -> float:
    """The pipe radius R [m] in :data:`robin_pin.checks.LENGTH`, or a ParameterError."""
    return real("pipe radius", radius, within=LENGTH)


def _inlet_radius(r: object, R: float) -> float:
    r = real("inlet radius", r, positive=True, within=LENGTH)
    if r > R:
        raise ParameterError(f"inlet radius {r!r} m exceeds the pipe radius {R!r} m")
    return r


def _finite_array(name: str, value: object) -> np.ndarray:
    array = real_array(name, value)
    if not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    if array.size and not np.all(np.abs(array) <= POSITION.upper):
        raise ParameterError(f"{name} = {value!r} is outside its range {POSITION}")
    return array


def _samples(name: str, value: object, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if not least <= value <= MAX_SAMPLES:
        raise ParameterError(f"{name} = {value!r} is outside its range [{least}, {MAX_SAMPLES}]")
    return int(value)


def _axis_distance2(l, z, l0, z0, R, h, front_only=True):
    """s^2 and d s^2 / d(l, z, h) (module doc), checked and broadcast."""
    l, z, h = (_finite_array(n, v) for n, v in (("l", l), ("z", z), ("h", h)))
    l0, z0 = float(_finite_array("l0", l0)), float(_finite_array("z0", z0))
    u = wrap_l(l - l0, R) / R
    dz = z - z0
    rho = R + h
    front = np.cos(u) >= 0.0 if front_only else np.ones(np.shape(u), dtype=bool)
    S = np.where(front, np.sin(u) ** 2, 1.0)
    value = dz**2 + rho**2 * S
    grad = np.stack(
        np.broadcast_arrays(
            np.where(front, rho**2 * np.sin(2.0 * u) / R, 0.0), 2.0 * dz, 2.0 * rho * S
        ),
        axis=-1,
    )
    return value, grad


def envelope(
    l: object,
    z: object,
    l0: float,
    z0: float,
    r: float,
    R: float,
    h: object = 0.0,
    *,
    front_only: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """g = (z - z0)^2 + rho^2 S(u) - r^2 and its gradient d g / d(l, z, h).

    Arrays broadcast; returns ``value`` (...,) [m^2] and ``gradient`` (..., 3) [m, m, m].
    ``front_only=False`` gives the raw formula with S = sin^2 u everywhere (for comparison:
    it has the spurious zero set round l0 +- pi R).
    """
    R = check_radius(R)
    r = _inlet_radius(r, R)
    value, grad = _axis_distance2(l, z, l0, z0, R, h, front_only)
    return value - r**2, grad


def axis_distance(
    l: object, z: object, l0: float, z0: float, R: float, h: object = 0.0
) -> np.ndarray:
    """s = distance [m] of the point (l, z, h) from the branch axis half-line (module doc)."""
    value, _ = _axis_distance2(l, z, l0, z0, check_radius(R), h)
    return np.sqrt(value)


def clearance(
    l: object, z: object, l0: float, z0: float, r: float, R: float, h: object = 0.0
) -> np.ndarray:
    """s - r [m]: the exact 3D distance of the point from the branch's cylindrical surface
    (negative inside), the counterpart of the circle's |P - S| - r."""
    r = _inlet_radius(r, check_radius(R))
    return axis_distance(l, z, l0, z0, R, h) - r


def circle_clearance(l: object, z: object, l0: float, z0: float, r: float, R: float) -> np.ndarray:
    """|P - S| - r [m] of the report's circle model (l the short way round)."""
    R = check_radius(R)
    r = real("circle radius", r, positive=True, within=LENGTH)
    l0, z0 = float(_finite_array("l0", l0)), float(_finite_array("z0", z0))
    dl = wrap_l(_finite_array("l", l) - l0, R)
    return np.hypot(dl, _finite_array("z", z) - z0) - r


def half_width(R: float, r: float, dz: object = 0.0, h: object = 0.0) -> np.ndarray:
    """The exact half-width in l [m] of the inlet's cross-section at axial offset ``dz`` and
    height ``h`` above the surface: R asin(sqrt(r^2 - dz^2) / (R + h)); nan for |dz| >= r."""
    R = check_radius(R)
    r = _inlet_radius(r, R)
    dz, h = _finite_array("dz", dz), _finite_array("h", h)
    with np.errstate(invalid="ignore"):
        chord = np.sqrt(r**2 - dz**2)
        return np.where(np.abs(dz) < r, R * np.arcsin(np.minimum(chord / (R + h), 1.0)), np.nan)


def crossover_height(R: float, r: float) -> float:
    """The height [m] above which the circle of radius r is wider in l than the true
    cross-section of the branch (r / sin(r / R) - R); below it the circle is too small."""
    R = check_radius(R)
    r = _inlet_radius(r, R)
    return r / math.sin(r / R) - R


@dataclass(frozen=True)
class CircleComparison:
    """Where the circle model of an inlet is wrong (surface, h = 0).

    ``ratio`` r / R; ``circle_half_width`` r and ``exact_half_width`` R asin(r / R) [m] on
    z = z0; ``max_error`` [m]: how far the true envelope reaches outside the circle (largest
    over the boundary; the circle's clearance overestimates the truth by up to this much);
    ``area_circle``, ``area_envelope`` [m^2] in the developed view; ``missed_fraction``: the
    share of the envelope outside the circle; ``crossover_height`` [m] (see
    :func:`crossover_height`).
    """

    R: float
    r: float
    ratio: float
    circle_half_width: float
    exact_half_width: float
    max_error: float
    area_circle: float
    area_envelope: float
    missed_fraction: float
    crossover_height: float


def compare_circle(R: float, r: float, samples: int = 2001) -> CircleComparison:
    """Compare the circle of radius r with the exact envelope of an inlet of radius r."""
    R = check_radius(R)
    r = _inlet_radius(r, R)
    samples = _samples("samples", samples, 3)
    t = np.linspace(-1.0, 1.0, samples)
    dz = r * np.sin(0.5 * np.pi * t)  # denser near |dz| = r
    width = np.nan_to_num(half_width(R, r, dz), nan=0.0)
    outside = np.hypot(width, dz) - r
    # area: integral over dz of 2 * width (trapezoid on the dz samples)
    area = float(np.sum(0.5 * (width[1:] + width[:-1]) * np.diff(dz)) * 2.0)
    return CircleComparison(
        R=R,
        r=r,
        ratio=r / R,
        circle_half_width=r,
        exact_half_width=R * math.asin(r / R),
        max_error=float(outside.max()),
        area_circle=math.pi * r**2,
        area_envelope=area,
        missed_fraction=1.0 - math.pi * r**2 / area,
        crossover_height=crossover_height(R, r),
    )


def misclassified(l: object, z: object, l0: float, z0: float, r: float, R: float) -> np.ndarray:
    """Boolean mask of surface points inside the true envelope but outside the circle: where
    the circle model believes the surface is clear and it is not."""
    inside, _ = envelope(l, z, l0, z0, r, R)
    return (inside < 0.0) & (circle_clearance(l, z, l0, z0, r, R) >= 0.0)


__all__ = [
    "CircleComparison",
    "axis_distance",
    "circle_clearance",
    "clearance",
    "compare_circle",
    "crossover_height",
    "envelope",
    "half_width",
    "misclassified",
]
