"""The null-space objective w(q) of the report (eq. 22-30), its value and analytic gradient.

Extremal points P_i (default the origins of frames dh_4, dh_6, dh_8, dh_10, dh_13) are
mapped to the developed view (l_i, z_i, h_i) (eq. 22). The objective, maximised by the JOG,
is

- ``w2 = -sum_i 1/2 k2_i (h_i - h*)^2``                                  (eq. 23)
- ``w1_j = sum_i 1/2 w_j k1_i (|S_j - P_i|^2 - r_j^2)``, for points inside  (eq. 25)
- ``w3_j = sum_i 1/2 w_j k1_i (D_ij^2 - r_j^2)``, for links P_i P_{i+1}     (eq. 27)
  whose closest point to S_j lies on the segment (0 <= k <= 1) and inside

``w = sum_j (w1_j + w3_j) + w2`` (eq. 30). With ``margin`` m > 0 the obstacle terms use
r_j + m in place of r_j, so they start pushing m before contact; ``margin=0`` is the
report's form exactly. Distances in l are taken the short way round the pipe.

The gradients are derived by the chain rule from the value (the printed eq. 26 and the
derivative of k are garbled): for a link, the closest point is a minimiser, so
d(D^2)/dq = 2 (X - S)^T ((1 - k) dP_i/dq + k dP_{i+1}/dq).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robin_pin.developed_view import check_radius, point_coordinates, point_gradient, wrap_l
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
    ``height_weights`` k2_i and ``obstacle_weights`` k1_i (link i uses k1_i), ``margin`` [m].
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
        self._radii = np.array([o.radius for o in self.obstacles])
        self._w = np.array([o.weight for o in self.obstacles])

    def _geometry(self, origins: np.ndarray):
        points = point_coordinates(origins, self.radius)  # (P, 3)
        # obstacle-relative developed-view positions, l the short way round: (m, P, 2)
        rel = np.empty((len(self.obstacles), len(points), 2))
        rel[..., 0] = wrap_l(points[None, :, 0] - self._centres[:, None, 0], self.radius)
        rel[..., 1] = points[None, :, 1] - self._centres[:, None, 1]
        # link i from point i to i+1, its end written next to its start (no seam jump)
        seg = np.stack([wrap_l(np.diff(points[:, 0]), self.radius), np.diff(points[:, 1])], -1)
        seg_len2 = np.sum(seg**2, axis=-1)  # (P-1,)
        start = rel[:, :-1, :]  # (m, P-1, 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            k = -np.sum(start * seg, axis=-1) / seg_len2  # (m, P-1)
        k = np.where(seg_len2 > 0, k, 0.0)
        closest = start + np.clip(k, 0.0, 1.0)[..., None] * seg  # relative to S_j
        return points, rel, seg, k, closest

    def terms(self, origins: np.ndarray) -> ObjectiveTerms:
        """The value and parts of w for points with ``origins`` (P, 3) in frame 0 [m]."""
        points, rel, _, k, closest = self._geometry(origins)
        heights = points[:, 2]
        w2 = -0.5 * float(np.sum(self.height_weights * (heights - self.h_star) ** 2))
        reach2 = (self._radii + self.margin)[:, None] ** 2
        d2 = np.sum(rel**2, axis=-1)
        on = d2 < reach2
        w1 = 0.5 * self._w * np.sum(np.where(on, self.obstacle_weights * (d2 - reach2), 0.0), 1)
        D2 = np.sum(closest**2, axis=-1)
        link_on = (reach2 > D2) & (k >= 0.0) & (k <= 1.0)
        link_terms = np.where(link_on, self.obstacle_weights[:-1] * (D2 - reach2), 0.0)
        w3 = 0.5 * self._w * np.sum(link_terms, axis=1)
        return ObjectiveTerms(
            value=float(w2 + w1.sum() + w3.sum()),
            w1=w1,
            w2=w2,
            w3=w3,
            points=points,
            heights=heights,
            point_clearance=(np.sqrt(d2) - self._radii[:, None]).T,
            link_clearance=(np.sqrt(D2) - self._radii[:, None]).T,
        )

    def value(self, origins: np.ndarray) -> float:
        """w (eq. 30) for extremal-point origins (P, 3) in frame 0."""
        return self.terms(origins).value

    def gradient(self, origins: np.ndarray, linear_jacobians: np.ndarray) -> np.ndarray:
        """dw/dq (n,) from origins (P, 3) and the linear parts (P, 3, n) of their frame
        Jacobians in frame 0 (eq. 24, 26, 28, 29)."""
        points, rel, _, k, closest = self._geometry(origins)
        point_jac = point_gradient(origins, self.radius) @ linear_jacobians  # (P, 3, n)
        # dw/d(l, z, h) of each point, then one contraction with the point Jacobians
        dw = np.zeros((len(points), 3))
        dw[:, 2] = -self.height_weights * (points[:, 2] - self.h_star)
        if self.obstacles:
            reach2 = (self._radii + self.margin)[:, None] ** 2
            on = np.sum(rel**2, axis=-1) < reach2
            coef = np.where(on, self._w[:, None] * self.obstacle_weights, 0.0)  # (m, P)
            dw[:, :2] += np.einsum("mp,mpc->pc", coef, rel)
            D2 = np.sum(closest**2, axis=-1)
            link_on = (reach2 > D2) & (k >= 0.0) & (k <= 1.0)
            lcoef = np.where(link_on, self._w[:, None] * self.obstacle_weights[:-1], 0.0)
            kc = np.clip(k, 0.0, 1.0)
            dw[:-1, :2] += np.einsum("ml,mlc->lc", lcoef * (1.0 - kc), closest)
            dw[1:, :2] += np.einsum("ml,mlc->lc", lcoef * kc, closest)
        return np.einsum("pc,pcn->n", dw, point_jac)
