"""Clearances of the robot to the inlets: developed-view clearances of the chain per row
(:class:`Clearances`) and 3D clearances from :mod:`robin_pin.clearance` where available."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.developed_view import point_coordinates, wrap_l
from robin_pin.exceptions import RobinError
from robin_pin.plant import Inlet

#: Links whose 3D contact with the main pipe is not a collision: the probe holder.
PROBE_LINKS: tuple[str, ...] = ("ee",)
#: Frames whose developed-view chain is checked against the inlets: the rail end of the arm,
#: the extremal points of the JOG objective and the probe.
CHAIN_FRAMES: tuple[str, ...] = ("dh_2", "dh_4", "dh_6", "dh_8", "dh_10", "dh_13", "ee")
#: Elements of the (obstacle, row, point) arrays of :func:`chain_clearances` at a time.
_CHUNK = 2_000_000


def _num(value: float) -> float | str:
    """A JSON-safe number (inf and nan as strings)."""
    return value if math.isfinite(value) else str(value)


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
    obstacles: Sequence[Inlet],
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
