"""The plain reference implementation of the exact inlet terms (the test oracle of
:mod:`robin_pin.objective`'s compiled inlet terms): the minimum of the envelope g over a
developed-view segment, the penalty and the terms of one point and link.

Moved from ``robin_pin/inlet.py`` (issue 13: a test oracle does not ship in the package).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robin_pin.checks import GAIN, LENGTH, MARGIN, real, real_array
from robin_pin.developed_view import wrap_l
from robin_pin.exceptions import ParameterError
from robin_pin.inlet import (
    _finite_array,
    _inlet_radius,
    _samples,
    check_radius,
    envelope,
)


def _margin(margin: object) -> float:
    margin = real("margin", margin, non_negative=True)
    return margin if margin == 0.0 else real("margin", margin, within=MARGIN)


@dataclass(frozen=True)
class SegmentMinimum:
    """The minimum of g over a developed-view segment P0 P1 (the link term).

    ``k`` in [0, 1]: the minimiser X = P0 + k (P1 - P0); ``value`` g(X) [m^2]; ``point`` X
    (l, z) [m] (l continuous with P0); ``gradient0``, ``gradient1`` (2,): d value / d P0
    and d value / d P1 in (l, z) = (1 - k) grad g(X) and k grad g(X) (envelope theorem:
    valid at an interior stationary minimiser and at an end point alike); ``interior``
    0 < k < 1 (the report's switch: only then is the link term active).
    """

    k: float
    value: float
    point: np.ndarray
    gradient0: np.ndarray
    gradient1: np.ndarray

    @property
    def interior(self) -> bool:
        return 0.0 < self.k < 1.0


def segment_minimum(
    p0: object, p1: object, l0: float, z0: float, r: float, R: float, samples: int = 33
) -> SegmentMinimum:
    """min over k in [0, 1] of g(P0 + k (P1 - P0)) for developed-view points P0, P1 (l, z)
    [m]; l of P1 is taken the short way round from P0.

    g is not convex along a segment far from the inlet, so the minimiser is bracketed on
    ``samples`` values of k and refined by safeguarded Newton steps on dg/dk.
    """
    R = check_radius(R)
    samples = _samples("samples", samples, 3)
    p0, p1 = _finite_array("p0", p0), _finite_array("p1", p1)
    if p0.shape != (2,) or p1.shape != (2,):
        raise ParameterError(f"p0 and p1 must be points (l, z), got {p0!r}, {p1!r}")
    d = np.array([float(wrap_l(p1[0] - p0[0], R)), p1[1] - p0[1]])

    def g(k):
        point = p0 + np.multiply.outer(np.atleast_1d(k), d)
        return envelope(point[:, 0], point[:, 1], l0, z0, r, R)

    ks = np.linspace(0.0, 1.0, samples)
    values, _ = g(ks)
    best = int(np.argmin(values))
    lo, hi = ks[max(best - 1, 0)], ks[min(best + 1, samples - 1)]
    k = ks[best]
    for _ in range(50):
        _, grad = g(k)
        slope = float(grad[0, :2] @ d)
        u = float(wrap_l(p0[0] + k * d[0] - l0, R)) / R
        curv = 2.0 * d[1] ** 2 + (2.0 * d[0] ** 2 * math.cos(2.0 * u) if math.cos(u) >= 0 else 0.0)
        if slope > 0:
            hi = k
        elif slope < 0:
            lo = k
        else:
            break
        step = k - slope / curv if curv > 0 else math.nan
        new = step if lo < step < hi else 0.5 * (lo + hi)
        if abs(new - k) < 1e-15:
            break
        k = new
    candidates = np.array([0.0, k, 1.0])
    cvals, _ = g(candidates)
    k = float(candidates[int(np.argmin(cvals))])
    value, grad = g(k)
    grad = grad[0, :2]
    return SegmentMinimum(
        k=k,
        value=float(value[0]),
        point=p0 + k * d,
        gradient0=(1.0 - k) * grad,
        gradient1=k * grad,
    )


@dataclass(frozen=True)
class InletTerms:
    """The obstacle terms of one inlet for P extremal points (the reference for an
    ``Inlet(..., envelope="exact")`` in the Objective, eq. 25/27 with the exact envelope in
    place of the circle, in the Objective's penalty form).

    ``w1``, ``w3`` [-]: the point and link terms; ``gradient`` (P, 3): d(w1 + w3)/d(l, z, h)
    of each point (h does not enter: the surface envelope); ``point_clearance`` (P,) and
    ``link_clearance`` (P - 1,): s - r [m] at the points / the links' minimisers; ``k``
    (P - 1,) the minimisers.
    """

    w1: float
    w3: float
    gradient: np.ndarray
    point_clearance: np.ndarray
    link_clearance: np.ndarray
    k: np.ndarray


def penalty(s2: np.ndarray, r: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """f(s^2) and df/d(s^2) of the Objective's obstacle terms, with s^2 in place of d^2.

    ``margin = 0``: the report's f = s^2 - r^2 inside (s < r), 0 outside; ``margin = m > 0``:
    the C^1 form f = -(r_m^2 - s^2)^2 / (r_m^2 - r^2) inside r_m = r + m, 0 outside.
    """
    s2 = real_array("s2", s2)
    r = real("r", r, within=LENGTH)
    margin = _margin(margin)
    reach2 = (r + margin) ** 2
    on = s2 < reach2
    if margin == 0.0:
        return np.where(on, s2 - r**2, 0.0), on.astype(float)
    span = reach2 - r**2
    gap = np.where(on, reach2 - s2, 0.0)
    return -(gap**2) / span, 2.0 * gap / span


def inlet_terms(
    points: object,
    l0: float,
    z0: float,
    r: float,
    R: float,
    *,
    weight: float = 1.0,
    point_weights: object = 1.0,
    margin: float = 0.0,
) -> InletTerms:
    """w1 and w3 of one inlet with the exact envelope: an independent, plain-numpy
    implementation of what :class:`robin_pin.plant.Inlet` of envelope "exact" computes.

    ``points`` (P, 3): (l, z, h) of the extremal points [m]. With s^2 the squared distance
    from the branch axis on the surface (:func:`envelope` + r^2) and f the penalty
    (:func:`penalty`, as the Objective's circles with d^2 -> s^2):

    - w1 = sum_i 1/2 w k1_i f(s^2(P_i));
    - w3 = sum_i 1/2 w k1_i f(s^2(X_i)) where 0 < k_i < 1, X_i = P_i + k_i (P_{i+1} - P_i)
      the minimiser of s^2 on the segment (l the short way round; f is increasing in s^2,
      so it also minimises f);
    - d w1 / d P_i = 1/2 w k1_i f'(s^2) grad s^2(P_i); d w3 / d P_i = 1/2 w k1_i f'(s^2)
      (1 - k_i) grad s^2(X_i), d w3 / d P_{i+1} = 1/2 w k1_i f'(s^2) k_i grad s^2(X_i)
      (envelope theorem), grad s^2 = (R sin 2u [cos u >= 0], 2 (z - z0)) in (l, z).

    Chain with d(l, z, h)/dq of the points (robin_pin.developed_view.point_gradient @ J) for
    dw/dq. ``r + margin`` must not exceed R.
    """
    R = check_radius(R)
    points = _finite_array("points", points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ParameterError(f"points must have shape (P, 3), got {points.shape}")
    count = len(points)
    weight = real("weight", weight, within=GAIN)
    margin = _margin(margin)
    k1 = _finite_array("point_weights", point_weights)
    if k1.size and not np.all((k1 >= GAIN.lower) & (k1 <= GAIN.upper)):
        raise ParameterError(f"point_weights = {point_weights!r} is outside its range {GAIN}")
    try:
        k1 = np.broadcast_to(k1, (count,))
    except ValueError:
        raise ParameterError(
            f"point_weights must be one number or {count}, got {k1.shape}"
        ) from None
    reach = _inlet_radius(r + margin, R)
    value, grad = envelope(points[:, 0], points[:, 1], l0, z0, reach, R)
    s2 = value + reach**2
    f, fp = penalty(s2, r, margin)
    w1 = 0.5 * weight * float(k1 @ f)
    gradient = np.zeros((count, 3))
    gradient[:, :2] = (0.5 * weight * k1 * fp)[:, None] * grad[:, :2]
    w3 = 0.0
    ks, link = np.zeros(max(count - 1, 0)), np.zeros(max(count - 1, 0))
    for i in range(count - 1):
        m = segment_minimum(points[i, :2], points[i + 1, :2], l0, z0, reach, R)
        ks[i] = m.k
        link_s2 = m.value + reach**2
        link[i] = math.sqrt(max(link_s2, 0.0)) - r
        if m.interior:
            f3, fp3 = (float(v) for v in penalty(link_s2, r, margin))
            w3 += 0.5 * weight * k1[i] * f3
            gradient[i, :2] += 0.5 * weight * k1[i] * fp3 * m.gradient0
            gradient[i + 1, :2] += 0.5 * weight * k1[i] * fp3 * m.gradient1
    return InletTerms(
        w1=w1,
        w3=w3,
        gradient=gradient,
        point_clearance=np.sqrt(np.maximum(s2, 0.0)) - r,
        link_clearance=link,
        k=ks,
    )
