"""The developed view: the pipe surface unrolled (report eq. 18-21), plus the tilt.

For a frame with origin O = (O_x, O_y, O_z) and z axis z = (z_x, z_y, z_z), both in frame 0
whose z axis is the pipe axis, and rho = sqrt(O_x^2 + O_y^2):

- ``l = R atan2(O_y, O_x)``  arc length round the pipe [m], in (-pi R, pi R] unless unwrapped;
- ``z = O_z``                position along the pipe [m];
- ``h = rho - R``            height above the pipe surface [m];
- ``alpha = atan2(z_z, c)``, ``c = (-O_y z_x + O_x z_y) / rho``  heading [rad] of z projected
  on the surface, from the circumferential direction e_phi = (-O_y, O_x, 0) / rho towards
  the pipe axis direction;
- ``tilt = atan2(r, sqrt(c^2 + z_z^2))``, ``r = (O_x z_x + O_y z_y) / rho``  angle [rad] of z
  out of the surface's tangent plane, positive pointing away from the pipe axis, in
  [-pi/2, pi/2] (``asin(z . e_r)`` for a unit z, e_r = (O_x, O_y, 0) / rho).

l, z, h and alpha are the report's F (eq. 19, its gradient eq. 20 and Jacobian eq. 21,
:data:`REPORT_COORDINATES`); tilt is an addition of this project, not in the report. All
five are undefined on the pipe axis (rho = 0); alpha also for a radial z axis
(c = z_z = 0), where tilt = +-pi/2 is defined but not differentiable (an extremum: its
Jacobian row is taken as 0 there).

The functions take stacks of points so that one call serves every frame of a step.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from robin_pin.checks import LENGTH, POSITION, real
from robin_pin.core import core
from robin_pin.exceptions import ConfigurationError, ParameterError, SingularityError
from robin_pin.kinematics import cross

#: Index of each developed-view coordinate in F = [l, z, h, alpha, tilt].
COORDINATES: tuple[str, ...] = ("l", "z", "h", "alpha", "tilt")
#: The report's developed-view task (eq. 19): F = [l, z, h, alpha], the first four.
REPORT_COORDINATES: tuple[str, ...] = ("l", "z", "h", "alpha")
#: Below this distance from the pipe axis [m] (or this heading denominator) F is undefined.
SINGULAR_TOLERANCE = 1e-9


def check_radius(radius: object) -> float:
    """The pipe radius R [m] as a float in :data:`robin_pin.checks.LENGTH`, or a
    ParameterError."""
    return real("pipe radius", radius, within=LENGTH)


def _rho(origins: np.ndarray) -> np.ndarray:
    rho = np.sqrt(origins[..., 0] ** 2 + origins[..., 1] ** 2)
    if rho.size and rho.min() < SINGULAR_TOLERANCE:
        index = int(np.argmin(rho))
        raise SingularityError(
            f"point {index} at {origins.reshape(-1, 3)[index].tolist()} lies on the pipe axis "
            f"(rho = {rho.reshape(-1)[index]:.3g} m): its developed view is undefined"
        )
    return rho


def unwrap_l(l: np.ndarray | float, previous: np.ndarray | float, radius: float) -> np.ndarray:
    """``l`` shifted by whole turns 2 pi R to lie within pi R of ``previous`` [m]."""
    period = 2.0 * math.pi * radius
    return l + period * np.round((np.asarray(previous) - l) / period)


def wrap_l(dl: np.ndarray | float, radius: float) -> np.ndarray:
    """An arc-length difference [m] wrapped to [-pi R, pi R): the short way round the pipe."""
    period = 2.0 * math.pi * radius
    return (np.asarray(dl) + 0.5 * period) % period - 0.5 * period


def point_coordinates(origins: np.ndarray, radius: float) -> np.ndarray:
    """(l, z, h) of points, shape ``(..., 3)`` from origins ``(..., 3)`` in frame 0 [m]."""
    out = np.empty(origins.shape)
    out[..., 0] = radius * np.arctan2(origins[..., 1], origins[..., 0])
    out[..., 1] = origins[..., 2]
    out[..., 2] = _rho(origins) - radius
    return out


def point_gradient(origins: np.ndarray, radius: float) -> np.ndarray:
    """d(l, z, h)/dO, shape ``(..., 3, 3)``: the first three rows of eq. (20)."""
    x, y = origins[..., 0], origins[..., 1]
    rho = _rho(origins)
    out = np.zeros((*origins.shape[:-1], 3, 3))
    out[..., 0, 0] = -radius * y / rho**2
    out[..., 0, 1] = radius * x / rho**2
    out[..., 1, 2] = 1.0
    out[..., 2, 0] = x / rho
    out[..., 2, 1] = y / rho
    return out


def _axis_terms(origins: np.ndarray, axes: np.ndarray):
    """x, y, rho, and c, s, r: the components of the axes along e_phi, e_z and e_r."""
    x, y = origins[..., 0], origins[..., 1]
    rho = _rho(origins)
    c = (-y * axes[..., 0] + x * axes[..., 1]) / rho
    r = (x * axes[..., 0] + y * axes[..., 1]) / rho
    return x, y, rho, c, axes[..., 2], r


def _check_heading(axes: np.ndarray, norm2: np.ndarray) -> None:
    if np.any(norm2 < SINGULAR_TOLERANCE**2):
        index = int(np.argmin(norm2))
        raise SingularityError(
            f"axis {axes.reshape(-1, 3)[index].tolist()} of frame {index} is radial: its "
            "heading alpha on the pipe surface is undefined"
        )


def coordinates(origins: np.ndarray, axes: np.ndarray, radius: float) -> np.ndarray:
    """F = (l, z, h, alpha, tilt), shape ``(..., 5)``, of frames with origins and z axes
    ``(..., 3)`` in frame 0 (eq. 19, and the tilt). l in (-pi R, pi R]; unwrap it with
    :func:`unwrap_l`."""
    _, _, _, c, s, r = _axis_terms(origins, axes)
    norm2 = s**2 + c**2
    _check_heading(axes, norm2)
    return np.concatenate(
        [
            point_coordinates(origins, radius),
            np.arctan2(s, c)[..., None],
            np.arctan2(r, np.sqrt(norm2))[..., None],
        ],
        axis=-1,
    )


def gradient(origins: np.ndarray, axes: np.ndarray, radius: float) -> np.ndarray:
    """dF/dX with X = [O; z] (eq. 20, derived; and the tilt row), shape ``(..., 5, 6)``."""
    x, y, rho, c, s, r = _axis_terms(origins, axes)
    norm2 = s**2 + c**2
    _check_heading(axes, norm2)
    zx, zy = axes[..., 0], axes[..., 1]
    out = np.zeros((*origins.shape[:-1], 5, 6))
    out[..., :3, :3] = point_gradient(origins, radius)
    # alpha = atan2(s, c): d alpha = (c ds - s dc) / (s^2 + c^2)
    along = x * zx + y * zy
    dc = np.stack(
        [y * along / rho**3, -x * along / rho**3, np.zeros_like(x), -y / rho, x / rho],
        axis=-1,
    )
    out[..., 3, :5] = -s[..., None] * dc / norm2[..., None]
    out[..., 3, 5] = c / norm2
    out[..., 4, :] = _tilt_gradient(x, y, rho, c, s, r, norm2)
    return out


def _tilt_gradient(x, y, rho, c, s, r, norm2) -> np.ndarray:
    """d tilt / d[O; z] (..., 6); 0 where the axis is radial (p = 0, see frame_kernel)."""
    p = np.sqrt(norm2)
    defined = norm2 >= SINGULAR_TOLERANCE**2
    safe = np.where(defined, p, 1.0)
    u, w = np.where(defined, c / safe, 0.0), np.where(defined, s / safe, 0.0)
    n2 = r**2 + norm2
    out = np.zeros((*np.shape(x), 6))
    out[..., 0], out[..., 1] = -u * y / rho**2, u * x / rho**2
    out[..., 3] = (p * x + r * u * y) / (rho * n2)
    out[..., 4] = (p * y - r * u * x) / (rho * n2)
    out[..., 5] = -r * w / n2
    return out


def jacobian(
    frame_jacobians: np.ndarray, origins: np.ndarray, axes: np.ndarray, radius: float
) -> np.ndarray:
    """The developed-view Jacobian J_bar = dF/dX diag(I, -S(z)) J (eq. 21, and the tilt row),
    shape ``(..., 5, n)``.

    ``frame_jacobians``: ``(..., 6, n)`` in frame 0 (LOCAL_WORLD_ALIGNED). Since
    dz/dt = omega x z, the axis row v of dF/dX acts on omega as v (omega x z) = (z x v) omega.
    """
    rows = gradient(origins, axes, radius)
    rows[..., 3:] = cross(axes[..., None, :], rows[..., 3:])
    return rows @ frame_jacobians


def frame_terms(
    origin: np.ndarray,
    axis: np.ndarray | None,
    radius: float,
    rows: bool = True,
    alpha: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """F and the rows M with J_bar = M @ J (eq. 19-21) of one frame, in scalar arithmetic.

    With an ``axis`` (the frame's z axis): F = (l, z, h, alpha, tilt), shape (5,), and M,
    shape (5, 6); with ``alpha=False`` the heading is skipped (F[3] is nan, M[3] zero), and
    so is its radial-axis singularity. With ``axis=None``: (l, z, h) and (3, 6) (no axis, so
    no radial-axis singularity); ``rows=False`` skips M (None). ``J`` is the 6 x n frame
    Jacobian in frame 0 (LOCAL_WORLD_ALIGNED).
    The same values as :func:`coordinates` and :func:`jacobian`, ~10x faster for one frame.
    """
    x, y, oz = float(origin[0]), float(origin[1]), float(origin[2])
    with_axis = axis is not None
    heading = with_axis and alpha
    zx, zy, s = (float(axis[0]), float(axis[1]), float(axis[2])) if axis is not None else (0.0,) * 3
    f, m = np.zeros(5), np.zeros((5, 6))
    status = frame_kernel(x, y, oz, zx, zy, s, radius, heading, with_axis, rows, f, m)
    if status == ON_AXIS:
        raise SingularityError(
            f"point {[x, y, oz]} lies on the pipe axis (rho = {math.hypot(x, y):.3g} m): its "
            "developed view is undefined"
        )
    if status == RADIAL_AXIS:
        raise SingularityError(
            f"axis {[zx, zy, s]} is radial: its heading alpha on the pipe surface is undefined"
        )
    if with_axis and not heading:
        f[3] = math.nan
    size = 5 if with_axis else 3
    return f[:size], (m[:size] if rows else None)


#: Status codes of :func:`frame_kernel`.
ON_AXIS, RADIAL_AXIS = 1, 2


#: Compiled core of :func:`frame_terms` for origin (x, y, oz) and z axis (zx, zy, s): writes F =
#: (l, z, h, alpha, tilt) into ``f`` (5,) and, with ``rows``, M into ``m`` (5, 6): l, z, h always,
#: alpha (row 3) only with ``heading``, tilt (row 4) only with ``tilt`` (the entries that are zero
#: or not asked for are not written: pass zeros). Returns the status: 0, :data:`ON_AXIS`, or
#: :data:`RADIAL_AXIS` (only with ``heading``: the tilt is written before that check, so a tilt
#: alone never fails on a radial axis). (compiled: src/robin_core)
frame_kernel = core.frame_kernel


def developed_view(
    placement: pin.SE3, radius: float, previous_l: float | None = None
) -> np.ndarray:
    """F = [l, z, h, alpha, tilt] of a frame placement in frame 0, shape ``(5,)``
    ([m, m, m, rad, rad]); ``F[:4]`` is the report's F (eq. 19).

    With ``previous_l`` [m], l is unwrapped to stay continuous across the seam at +-pi R.
    Raises SingularityError on the pipe axis or for a radial z axis (no heading alpha).
    """
    if not isinstance(placement, pin.SE3):
        raise ParameterError(f"placement must be a pin.SE3, got {placement!r}")
    if not np.isfinite(placement.homogeneous).all():
        raise ConfigurationError(f"placement must be finite, got {placement.homogeneous.tolist()}")
    if np.abs(placement.translation).max() > POSITION.upper:
        raise ConfigurationError(
            f"placement translation {placement.translation.tolist()} is outside its range "
            f"{POSITION} (each coordinate)"
        )
    radius = check_radius(radius)
    f, _ = frame_terms(placement.translation, placement.rotation[:, 2], radius, rows=False)
    if previous_l is not None:
        f[0] = unwrap_l(f[0], real("previous_l", previous_l), radius)
    return f
