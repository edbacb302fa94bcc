"""The null-space objective w(q) of the report (eq. 22-30), its value and analytic gradient.

Extremal points P_i (for ROBIN the origins of frames dh_4, dh_6, dh_8, dh_10, dh_13) are
mapped to the developed view (l_i, z_i, h_i) (eq. 22). The objective, maximised by the JOG,
is

- ``w2 = -sum_i 1/2 k2_i (h_i - h*)^2``                                  (eq. 23)
- ``w1_j = sum_i 1/2 w_j k1_i (|S_j - P_i|^2 - r_j^2)``, for points inside  (eq. 25)
- ``w3_j = sum_i 1/2 w_j k1_i (D_ij^2 - r_j^2)``, for links P_i P_{i+1}     (eq. 27)
  whose closest point to S_j lies on the segment (0 <= k <= 1) and inside
- ``w4 = -sum_i 1/2 k2_i min(hl_i - h*, 0)^2``, hl_i the lowest height above the pipe of
  the straight link P_i P_{i+1} in 3D (this project's addition: two points at h* can have
  the link between them cut through the pipe)

``w = sum_j (w1_j + w3_j) + w2 + w4`` (eq. 30, plus w4). ``margin=0`` is the report's form
exactly: a term is zero until the point is inside, and its gradient jumps there (the JOG chatters on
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
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from robin_pin.checks import GAIN, HEIGHT, MARGIN, real, real_array
from robin_pin.core import core
from robin_pin.developed_view import SINGULAR_TOLERANCE, check_radius, point_coordinates
from robin_pin.exceptions import ConfigurationError, ParameterError
from robin_pin.plant import CircularObstacle as CircularObstacle  # deprecated, old import path
from robin_pin.plant import Inlet
from robin_pin.plant import InletObstacle as InletObstacle  # deprecated, old import path


@dataclass(frozen=True)
class ObjectiveTerms:
    """The parts of w(q) at one configuration.

    ``w1``, ``w3``: per obstacle (m,); ``w2``, ``w4``: scalars; ``value`` = w (eq. 30);
    ``point_clearance`` (P, m) and ``link_clearance`` (P - 1, m): distance [m] in the
    developed view from each point / link to each obstacle, its circle or, of envelope
    "exact", its exact envelope (s - r; negative inside);
    ``heights`` (P,): h_i [m]; ``points`` (P, 3): (l, z, h) with l in (-pi R, pi R];
    ``link_heights`` (P - 1,): the lowest height of each link above the pipe [m].
    """

    value: float
    w1: np.ndarray
    w2: float
    w3: np.ndarray
    points: np.ndarray
    heights: np.ndarray
    point_clearance: np.ndarray
    link_clearance: np.ndarray
    w4: float = 0.0
    link_heights: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def min_clearance(self) -> float:
        """Smallest clearance of any point or link to any obstacle [m] (inf with none)."""
        values = np.concatenate([self.point_clearance.ravel(), self.link_clearance.ravel()])
        return float(values.min()) if values.size else math.inf


def _weights(name: str, values: object, count: int) -> np.ndarray:
    try:
        array = np.broadcast_to(real_array(name, values), (count,)).copy()
    except ValueError:
        raise ParameterError(
            f"{name} must be a number or {count} numbers (one per extremal point), got {values!r}"
        ) from None
    bad = np.flatnonzero(~((array >= GAIN.lower) & (array <= GAIN.upper)))
    if bad.size:
        raise ParameterError(
            f"{name}[{bad[0]}] = {float(array[bad[0]])!r} is outside its range {GAIN}"
        )
    return array


class Objective:
    """w(q) of eq. (30) for ``P`` extremal points and obstacles (circles or inlet envelopes).

    Parameters: pipe ``radius`` R [m], ``obstacles`` (:class:`robin_pin.plant.Inlet`, each
    measured by its ``envelope``: the circle or the exact envelope, whose r + margin must
    stay below R), ``h_star`` h* [m], per-point weights
    ``height_weights`` k2_i and ``obstacle_weights`` k1_i (link i uses k1_i), ``margin`` [m]
    (0: the report's terms exactly; see the module docstring); ``link_heights``: the w4
    term of the links' heights (False: the report's w exactly).
    """

    def __init__(
        self,
        radius: float,
        obstacles: Sequence[Inlet] = (),
        h_star: float = 0.08,
        n_points: int = 5,
        height_weights: float | Sequence[float] = 1.0,
        obstacle_weights: float | Sequence[float] = 1.0,
        margin: float = 0.02,
        link_heights: bool = True,
    ) -> None:
        self.radius = check_radius(radius)
        if not isinstance(link_heights, bool | np.bool_):
            raise ParameterError(f"link_heights must be True or False, got {link_heights!r}")
        self.link_heights = bool(link_heights)
        margin = real("margin", margin, non_negative=True)
        if margin != 0.0:  # 0: the report's terms exactly
            margin = real("margin", margin, within=MARGIN)
        self.margin = margin
        if isinstance(obstacles, Inlet | str) or not isinstance(obstacles, Iterable):
            raise ParameterError(f"obstacles must be a sequence of Inlet, got {obstacles!r}")
        obstacles = tuple(obstacles)
        for obstacle in obstacles:
            if not isinstance(obstacle, Inlet):
                raise ParameterError(f"obstacles must be Inlet, got {obstacle!r}")
            if obstacle.envelope == "exact" and obstacle.radius + margin >= self.radius:
                raise ParameterError(
                    f"inlet radius {obstacle.radius!r} m + margin {margin!r} m must stay below "
                    f"the pipe radius {self.radius!r} m ({obstacle!r})"
                )
            if obstacle.radius >= math.pi * self.radius:
                raise ParameterError(
                    f"obstacle radius {obstacle.radius!r} m is not below pi R = "
                    f"{math.pi * self.radius!r} m: the circle would cover the pipe ({obstacle!r})"
                )
        self.obstacles = obstacles
        self.h_star = real("h_star", h_star, within=HEIGHT)
        if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 1:
            raise ParameterError(f"n_points must be >= 1, got {n_points!r}")
        self.height_weights = _weights("height_weights", height_weights, n_points)
        self.obstacle_weights = _weights("obstacle_weights", obstacle_weights, n_points)
        centres = np.array([[o.l, o.z] for o in self.obstacles]).reshape(-1, 2)
        inlet = np.array([o.envelope == "exact" for o in self.obstacles], dtype=float)
        self._radii = np.array([o.radius for o in self.obstacles], dtype=float)
        weights = np.array([[o.weight] for o in self.obstacles], dtype=float).reshape(-1, 1)
        r2, reach2 = self._radii**2, (self._radii + self.margin) ** 2
        # one row per obstacle: centre l, z, (r + margin)^2, r^2, their difference, exact
        table = [centres.T, reach2, r2, reach2 - r2, inlet]
        self._table = np.vstack(table).T.reshape(-1, 6).copy()
        # w_j k1_i of the points (P) then of the links (P - 1): shape (m, 2 P - 1)
        self._weight = weights * np.concatenate([self.obstacle_weights, self.obstacle_weights[:-1]])
        #: The arguments of :func:`objective_kernel` after the points and their Jacobians,
        #: for compiled callers such as the JOG step.
        self.kernel_arguments = (
            self.radius,
            self.h_star,
            self.height_weights,
            self._table,
            self._weight,
            self.margin == 0.0,
            1.0 if self.link_heights else 0.0,
        )

    def _evaluate(self, origins: np.ndarray, linear_jacobians: np.ndarray | None = None):
        """Points (P, 3), w2, w1 (m,), w3 (m,), dw/dq (n,) and the squared distances
        (m, 2 P - 1) of the points then the links to the obstacle centres."""
        origins = np.ascontiguousarray(origins, dtype=float)
        count = len(self.height_weights)
        if origins.shape != (count, 3) or not np.isfinite(origins).all():
            raise ConfigurationError(
                f"origins must be {count} finite points, shape ({count}, 3), got "
                f"{origins.tolist()!r}"
            )
        if linear_jacobians is None:
            jac = _NO_JACOBIAN
        else:
            jac = np.ascontiguousarray(linear_jacobians, dtype=float)
            if jac.ndim != 3 or jac.shape[:2] != (count, 3) or not np.isfinite(jac).all():
                raise ConfigurationError(
                    f"linear_jacobians must be finite, shape ({count}, 3, n), got shape {jac.shape}"
                )
        result = objective_kernel(origins, jac, *self.kernel_arguments)
        points, rho_min, w1, w2, w3, d2, grad, w4, link_heights = result
        if rho_min < SINGULAR_TOLERANCE:
            point_coordinates(origins, self.radius)  # raises SingularityError naming the point
        return points, w2, w1, w3, grad, d2, w4, link_heights

    def terms(self, origins: np.ndarray) -> ObjectiveTerms:
        """The value and parts of w for points with ``origins`` (P, 3) in frame 0 [m]."""
        points, w2, w1, w3, _, d2, w4, link_heights = self._evaluate(origins)
        clearance = (np.sqrt(d2) - self._radii[:, None]).T  # (2 P - 1, m)
        count = len(points)
        return ObjectiveTerms(
            value=float(w2 + w1.sum() + w3.sum() + w4),
            w4=float(w4),
            link_heights=link_heights,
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
        return self._evaluate(origins, linear_jacobians)[4]


_NO_JACOBIAN = np.zeros((0, 3, 0))


#: The points' (l, z, h) (P, 3), their smallest distance from the pipe axis [m], w1, w2, w3, the
#: squared distances and dw/dq (eq. 23-30) in one pass over the P ``origins`` (P, 3), P - 1 links
#: and m obstacles; ``jac`` (P, 3 or 6, n) the points' frame Jacobians in frame 0 (only the linear
#: rows 0-2 are read) or (0, 3, 0) for no gradient; the other arguments are
#: :attr:`Objective.kernel_arguments` (``link_scale`` 1 or 0 switches w4); returns also w4 and the
#: links' lowest heights (P - 1,) [m]. The penalty f of d^2 is d^2 - r^2 (report_form) or -(r_m^2 -
#: d^2)^2 / (r_m^2 - r^2); for an obstacle of envelope "exact" (its table row's last entry 1) d^2
#: is s^2, the squared distance from the branch axis. (compiled: src/robin_core)
objective_kernel = core.objective_kernel
