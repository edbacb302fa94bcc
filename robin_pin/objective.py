"""The null-space objective w(q) of the report (eq. 22-30), its value and analytic gradient.

Extremal points P_i (default the origins of frames dh_4, dh_6, dh_8, dh_10, dh_13) are
mapped to the developed view (l_i, z_i, h_i) (eq. 22). The objective, maximised by the JOG,
is

- ``w2 = -sum_i 1/2 k2_i (h_i - h*)^2``                                  (eq. 23)
- ``w1_j = sum_i 1/2 w_j k1_i (|S_j - P_i|^2 - r_j^2)``, for points inside  (eq. 25)
- ``w3_j = sum_i 1/2 w_j k1_i (D_ij^2 - r_j^2)``, for links P_i P_{i+1}     (eq. 27)
  whose closest point to S_j lies on the segment (0 <= k <= 1) and inside

``w = sum_j (w1_j + w3_j) + w2`` (eq. 30). ``margin=0`` is the report's form exactly: a
term is zero until the point is inside, and its gradient jumps there (the JOG chatters on
the circle). With ``margin`` m > 0 a term starts m before contact, at d = r_m = r_j + m,
and is C1 there: ``(d^2 - r_j^2)`` is replaced by ``-(r_m^2 - d^2)^2 / (r_m^2 - r_j^2)``,
zero with zero slope at d = r_m and, at contact (d = r_j), equal to r_j^2 - r_m^2 with
twice the slope of d^2 - r_m^2. Distances in l are taken the short way round the pipe.

The gradients are derived by the chain rule from the value (the printed eq. 26 and the
derivative of k are garbled): for a link, the closest point is a minimiser, so
d(D^2)/dq = 2 (X - S)^T ((1 - k) dP_i/dq + k dP_{i+1}/dq).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robin_pin.developed_view import check_radius, point_coordinates
from robin_pin.exceptions import ParameterError


def _finite(name: str, value: object, *, positive: bool = False, non_negative: bool = False):
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    if positive and value <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {value!r}")
    if non_negative and value < 0.0:
        raise ParameterError(f"{name} must be >= 0, got {value!r}")
    return value


@dataclass(frozen=True)
class CircularObstacle:
    """A circle in the developed view: centre (l, z) [m], radius [m], weight w_j^* [-].

    It stands for the envelope of a branch-pipe inlet on the main pipe surface.
    """

    l: float
    z: float
    radius: float
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "l", _finite("obstacle l", self.l))
        object.__setattr__(self, "z", _finite("obstacle z", self.z))
        object.__setattr__(self, "radius", _finite("obstacle radius", self.radius, positive=True))
        object.__setattr__(
            self, "weight", _finite("obstacle weight", self.weight, non_negative=True)
        )


@dataclass(frozen=True)
class ObjectiveTerms:
    """The parts of w(q) at one configuration.

    ``w1``, ``w3``: per obstacle (m,); ``w2``: scalar; ``value`` = w (eq. 30);
    ``point_clearance`` (P, m) and ``link_clearance`` (P - 1, m): distance [m] in the
    developed view from each point / link to each obstacle circle (negative inside);
    ``heights`` (P,): h_i [m]; ``points`` (P, 3): (l, z, h) with l in (-pi R, pi R].
    """

    value: float
    w1: np.ndarray
    w2: float
    w3: np.ndarray
    points: np.ndarray
    heights: np.ndarray
    point_clearance: np.ndarray
    link_clearance: np.ndarray

    @property
    def min_clearance(self) -> float:
        """Smallest clearance of any point or link to any obstacle [m] (inf with none)."""
        values = np.concatenate([self.point_clearance.ravel(), self.link_clearance.ravel()])
        return float(values.min()) if values.size else math.inf


def _weights(name: str, values: object, count: int) -> np.ndarray:
    array = np.broadcast_to(np.asarray(values, dtype=float), (count,)).copy()
    bad = np.flatnonzero(~np.isfinite(array) | (array < 0))
    if bad.size:
        raise ParameterError(f"{name}[{bad[0]}] = {float(array[bad[0]])!r} must be finite and >= 0")
    return array


class Objective:
    """w(q) of eq. (30) for ``P`` extremal points and circular obstacles.

    Parameters: pipe ``radius`` R [m], ``obstacles``, ``h_star`` h* [m], per-point weights
    ``height_weights`` k2_i and ``obstacle_weights`` k1_i (link i uses k1_i), ``margin`` [m]
    (0: the report's terms exactly; see the module docstring).
    """

    def __init__(
        self,
        radius: float,
        obstacles: Sequence[CircularObstacle] = (),
        h_star: float = 0.08,
        n_points: int = 5,
        height_weights: float | Sequence[float] = 1.0,
        obstacle_weights: float | Sequence[float] = 1.0,
        margin: float = 0.02,
    ) -> None:
        self.radius = check_radius(radius)
        for obstacle in obstacles:
            if not isinstance(obstacle, CircularObstacle):
                raise ParameterError(f"obstacles must be CircularObstacle, got {obstacle!r}")
        self.obstacles = tuple(obstacles)
        self.h_star = _finite("h_star", h_star)
        if n_points < 1:
            raise ParameterError(f"n_points must be >= 1, got {n_points!r}")
        self.height_weights = _weights("height_weights", height_weights, n_points)
        self.obstacle_weights = _weights("obstacle_weights", obstacle_weights, n_points)
        self.margin = _finite("margin", margin, non_negative=True)
        self._centres = np.array([[o.l, o.z] for o in self.obstacles]).reshape(-1, 2)
        self._radii = np.array([[o.radius] for o in self.obstacles]).reshape(-1, 1)
        self._w = np.array([[o.weight] for o in self.obstacles]).reshape(-1, 1)
        self._r2 = self._radii**2
        self._reach2 = (self._radii + self.margin) ** 2
        self._span = self._reach2 - self._r2
        # w_j k1_i of the points (P) then of the links (P - 1): shape (m, 2 P - 1)
        self._weight = self._w * np.concatenate([self.obstacle_weights, self.obstacle_weights[:-1]])

    def _penalty(self, d2: np.ndarray, on: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f(d^2) of one point/link and obstacle and df/d(d^2), zero where not ``on``."""
        if self.margin == 0.0:  # the report's eq. (25), (27)
            return np.where(on, d2 - self._r2, 0.0), on.astype(float)
        gap = np.where(on, self._reach2 - d2, 0.0)
        return -(gap**2) / self._span, 2.0 * gap / self._span

    def _evaluate(self, origins: np.ndarray):
        """Points (P, 3), w2, w1 (m,), w3 (m,), dw/d(l, z, h) (P, 3) and the squared distances
        (m, 2 P - 1) of the points then the links to the obstacle centres."""
        points = point_coordinates(origins, self.radius)  # (P, 3)
        count = len(points)
        dw = np.zeros_like(points)
        dh = self.h_star - points[:, 2]
        dw[:, 2] = self.height_weights * dh
        w2 = -0.5 * float(dw[:, 2] @ dh)
        if not self.obstacles:
            return points, w2, np.zeros(0), np.zeros(0), dw, np.zeros((0, 2 * count - 1))
        period = 2.0 * math.pi * self.radius
        half = 0.5 * period
        # points relative to each obstacle centre (m, P, 2), l the short way round the pipe
        rel = points[None, :, :2] - self._centres[:, None, :]
        rel[..., 0] = (rel[..., 0] + half) % period - half
        # link i from point i to i + 1, its end written next to its start (no seam jump)
        seg = points[1:, :2] - points[:-1, :2]
        seg[:, 0] = (seg[:, 0] + half) % period - half
        seg2 = seg[:, 0] ** 2 + seg[:, 1] ** 2
        start = rel[:, :-1]
        along = start[..., 0] * seg[:, 0] + start[..., 1] * seg[:, 1]
        k = -along / np.where(seg2 > 0.0, seg2, np.inf)
        kc = np.minimum(np.maximum(k, 0.0), 1.0)
        # closest points of the points (themselves) and of the links: (m, 2 P - 1, 2)
        closest = np.concatenate([rel, start + kc[..., None] * seg], axis=1)
        d2 = closest[..., 0] ** 2 + closest[..., 1] ** 2
        on = d2 < self._reach2
        on[:, count:] &= (k >= 0.0) & (k <= 1.0)
        f, fp = self._penalty(d2, on)
        wf = self._weight * f
        push = (self._weight * fp)[..., None] * closest  # dw / d(closest point)
        links = push[:, count:]
        dw[:, :2] += push[:, :count].sum(axis=0)
        towards_end = links * kc[..., None]
        dw[:-1, :2] += (links - towards_end).sum(axis=0)
        dw[1:, :2] += towards_end.sum(axis=0)
        w1, w3 = 0.5 * wf[:, :count].sum(axis=1), 0.5 * wf[:, count:].sum(axis=1)
        return points, w2, w1, w3, dw, d2

    def terms(self, origins: np.ndarray) -> ObjectiveTerms:
        """The value and parts of w for points with ``origins`` (P, 3) in frame 0 [m]."""
        points, w2, w1, w3, _, d2 = self._evaluate(origins)
        clearance = (np.sqrt(d2) - self._radii).T  # (2 P - 1, m)
        count = len(points)
        return ObjectiveTerms(
            value=float(w2 + w1.sum() + w3.sum()),
            w1=w1,
            w2=w2,
            w3=w3,
            points=points,
            heights=points[:, 2],
            point_clearance=clearance[:count],
            link_clearance=clearance[count:],
        )

    def value(self, origins: np.ndarray) -> float:
        """w (eq. 30) for extremal-point origins (P, 3) in frame 0."""
        return self.terms(origins).value

    def gradient(self, origins: np.ndarray, linear_jacobians: np.ndarray) -> np.ndarray:
        """dw/dq (n,) from origins (P, 3) and the linear parts (P, 3, n) of their frame
        Jacobians in frame 0 (eq. 24, 26, 28, 29)."""
        points, _, _, _, dw, _ = self._evaluate(origins)
        # chain rule through d(l, z, h)/dO of each point (eq. 29), then one product with J
        x, y = origins[:, 0], origins[:, 1]
        rho = points[:, 2] + self.radius
        dl, dh = dw[:, 0] * self.radius / (rho * rho), dw[:, 2] / rho
        cartesian = np.empty_like(dw)
        cartesian[:, 0] = x * dh - y * dl
        cartesian[:, 1] = y * dh + x * dl
        cartesian[:, 2] = dw[:, 1]
        return cartesian.reshape(-1) @ linear_jacobians.reshape(-1, linear_jacobians.shape[-1])
