"""Tasks of the JOG: chosen coordinates of chosen frames, stacked by the controller.

A task reads the placements and frame Jacobians (6 x n, frame 0, LOCAL_WORLD_ALIGNED) of its
``frames`` and gives its state and Jacobian (``dim`` x n) (:meth:`Task.evaluate`), the error
of a held reference and how the reference follows the jogged coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol, cast

import numpy as np
import pinocchio as pin

from robin_pin.core import core
from robin_pin.developed_view import COORDINATES, check_radius, frame_terms
from robin_pin.exceptions import ParameterError, SingularityError
from robin_pin.kinematics import cross


class Task(Protocol):
    """What the controller needs of a task."""

    frames: tuple[str, ...]
    labels: tuple[str, ...]

    def evaluate(
        self,
        placements: Sequence[pin.SE3],
        jacobians: Sequence[np.ndarray],
        previous: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The task state (continuous w.r.t. ``previous``) and d(task coordinates)/dq,
        shape ``(dim, n)``, from the placements and frame Jacobians of ``frames``."""

    def measure(self, placements: Sequence[pin.SE3], previous: np.ndarray | None) -> np.ndarray:
        """The task state alone."""

    def error(self, reference: np.ndarray, state: np.ndarray) -> np.ndarray:
        """reference - state in task coordinates, shape ``(dim,)``."""

    def slide(self, reference: np.ndarray, state: np.ndarray, jogged: np.ndarray) -> np.ndarray:
        """The reference with its jogged coordinates (bool mask ``(dim,)``) moved to ``state``."""


class DevelopedViewTask:
    """Chosen developed-view coordinates (eq. 18-21, and the tilt) of one frame: any of l,
    z, h, alpha, tilt (default: all five; :data:`robin_pin.developed_view.REPORT_COORDINATES`
    for the report's task).

    Coordinates in [m] (l, z, h) and [rad] (alpha, tilt); l is unwrapped across the +-pi R
    seam, alpha is wrapped in the error, tilt (in [-pi/2, pi/2]) is not. Without alpha the
    task has no radial-axis singularity (tilt alone is defined wherever rho > 0).
    """

    def __init__(self, frame: str, radius: float, coordinates: Sequence[str] = COORDINATES) -> None:
        if isinstance(coordinates, str) or not isinstance(coordinates, Sequence):
            raise ParameterError(
                f"task coordinates must be a sequence of {', '.join(COORDINATES)}, "
                f"got {coordinates!r}"
            )
        coords = tuple(coordinates)
        bad = [c for c in coords if c not in COORDINATES] or (
            [] if len(set(coords)) == len(coords) and coords else ["(empty or repeated)"]
        )
        if bad:
            raise ParameterError(
                f"task coordinates {coords!r}: {bad[0]!r} is not one of {', '.join(COORDINATES)}"
            )
        self.frames: tuple[str, ...] = (frame,)
        self.radius = check_radius(radius)
        self.coordinates = coords
        self.labels = tuple(f"{frame}.{c}" for c in coords)
        self._rows = np.array([COORDINATES.index(c) for c in coords])
        # frame_terms gives (l, z, h, alpha, tilt) with an axis, (l, z, h) without one: the
        # state is its first len(coords) values when coords are in that order
        self._in_order = list(self._rows) == list(range(len(coords)))
        self._period = 2.0 * math.pi * self.radius
        self._heading = "alpha" in coords
        self._axis = self._heading or "tilt" in coords
        self._l = coords.index("l") if "l" in coords else None

    def evaluate(
        self,
        placements: Sequence[pin.SE3],
        jacobians: Sequence[np.ndarray],
        previous: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        (m,), (jac,) = placements, jacobians
        state, rows = self._terms(m, previous, True)
        return state, rows @ jac

    def measure(self, placements: Sequence[pin.SE3], previous: np.ndarray | None) -> np.ndarray:
        (m,) = placements
        return self._terms(m, previous, False)[0]

    def _terms(self, m: pin.SE3, previous: np.ndarray | None, with_rows: bool):
        axis = m.rotation[:, 2] if self._axis else None
        try:
            state, rows = frame_terms(m.translation, axis, self.radius, with_rows, self._heading)
        except SingularityError as error:
            raise SingularityError(f"task frame {self.frames[0]!r}: {error}") from None
        if self._in_order:
            size = len(self._rows)
            state, rows = state[:size], (rows[:size] if rows is not None else None)
        else:
            state = state[self._rows]
            rows = rows[self._rows] if rows is not None else None
        if previous is not None and self._l is not None:
            l, period = float(state[self._l]), self._period
            state[self._l] = l + period * round((float(previous[self._l]) - l) / period)
        return state, rows

    def error(self, reference: np.ndarray, state: np.ndarray) -> np.ndarray:
        reference, state = np.ascontiguousarray(reference), np.ascontiguousarray(state)
        return developed_view_error(reference, state, self._rows)

    def slide(self, reference: np.ndarray, state: np.ndarray, jogged: np.ndarray) -> np.ndarray:
        return np.where(jogged, state, reference)


def developed_view_arrays(
    tasks: Sequence[Task], frames: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The compiled form of a stack of :class:`DevelopedViewTask` for
    :func:`developed_view_stack`: per stacked coordinate, the index of its frame in
    ``frames``, its kind (index in COORDINATES) and its pipe radius [m]. None when a task
    is of another kind."""
    if not all(type(task) is DevelopedViewTask for task in tasks):
        return None
    views = cast("Sequence[DevelopedViewTask]", tasks)
    slots = [frames.index(task.frames[0]) for task in views for _ in task.coordinates]
    kinds = [COORDINATES.index(c) for task in views for c in task.coordinates]
    radii = [task.radius for task in views for _ in task.coordinates]
    return np.array(slots), np.array(kinds), np.array(radii, dtype=float)


#: reference - state (dim,) of stacked developed-view coordinates, alpha (kind 3) wrapped to [-pi,
#: pi], the others (tilt, kind 4, included) not (the compiled :meth:`DevelopedViewTask.error`).
#: (compiled: src/robin_core)
developed_view_error = core.developed_view_error


#: Stacked developed-view coordinates, the compiled form of a stack of :class:`DevelopedViewTask`:
#: coordinate k is ``COORDINATES[kinds[k]]`` of frame ``slots[k]`` on a pipe of radius ``radii[k]``
#: [m]. (compiled: src/robin_core)
developed_view_stack = core.developed_view_stack


def moving_frame(axis: np.ndarray) -> tuple[np.ndarray, bool]:
    """R_f^b of eq. (9) for the tool axis x_6 (3,): columns x_f, y_f, z_f = x_6.

    x_f = x_6 x e_z normalised (the printed eq. 9 omits the normalisation). Where x_6 is
    (nearly) parallel to e_z it is undefined; then x_f = x_6 x e_x and the flag is True.
    """
    x_f = cross(axis, (0.0, 0.0, 1.0))
    norm = np.linalg.norm(x_f)
    degenerate = norm < 1e-6
    if degenerate:
        x_f = cross(axis, (1.0, 0.0, 0.0))
        norm = np.linalg.norm(x_f)
    x_f /= norm
    y_f = cross(axis, x_f)
    return np.column_stack([x_f, y_f, cross(x_f, y_f)]), bool(degenerate)


class MovingFrameTask:
    """5-DoF JOG of the alternative part (eq. 6-10): the tool position and the direction of
    its axis (column ``axis`` of the frame rotation, x_6 by default), commanded in the moving
    frame F_f of eq. (9): x, y, z [m/s] and rotations about x_f and y_f [rad/s]; the rotation
    about z_f = x_6 is not controlled. The state is [O (3), x_6 (3)] in frame b.
    """

    labels_template = ("x", "y", "z", "rot_x", "rot_y")

    def __init__(self, frame: str, axis: int = 0) -> None:
        if isinstance(axis, bool) or not isinstance(axis, int) or axis not in (0, 1, 2):
            raise ParameterError(f"axis must be 0, 1 or 2 (x, y, z of the frame), got {axis!r}")
        self.frames: tuple[str, ...] = (frame,)
        self.axis = axis
        self.labels = tuple(f"{frame}.{c}" for c in self.labels_template)
        self.degenerate = False

    def measure(self, placements: Sequence[pin.SE3], previous: np.ndarray | None) -> np.ndarray:
        (m,) = placements
        return np.concatenate([m.translation, m.rotation[:, self.axis]])

    def frame_rotation(self, state: np.ndarray) -> np.ndarray:
        """R_f^b (3, 3) at a state; sets :attr:`degenerate` when x_6 is parallel to e_z."""
        rotation, self.degenerate = moving_frame(state[3:])
        return rotation

    def evaluate(
        self,
        placements: Sequence[pin.SE3],
        jacobians: Sequence[np.ndarray],
        previous: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        (jac,) = jacobians
        state = self.measure(placements, previous)
        rt = self.frame_rotation(state).T
        return state, np.vstack([rt @ jac[:3], (rt @ jac[3:])[:2]])  # eq. (8), rows 1-5 (eq. 10)

    def error(self, reference: np.ndarray, state: np.ndarray) -> np.ndarray:
        rt = self.frame_rotation(state).T
        turn = cross(state[3:], reference[3:])  # small rotation taking x_6 to its reference
        return np.concatenate([rt @ (reference[:3] - state[:3]), (rt @ turn)[:2]])

    def slide(self, reference: np.ndarray, state: np.ndarray, jogged: np.ndarray) -> np.ndarray:
        rotation = self.frame_rotation(state)
        held = rotation.T @ (reference[:3] - state[:3])
        held[jogged[:3]] = 0.0
        axis = state[3:] if jogged[3:].any() else reference[3:]
        return np.concatenate([state[:3] + rotation @ held, axis])
