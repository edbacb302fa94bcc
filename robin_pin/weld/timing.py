"""The planned time law of a path (:class:`TimeLaw`, :func:`time_law`) and the least heading
turn along a weld (:func:`heading_turn`), which bounds it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robin_pin.checks import (
    SPEED,
    real,
)
from robin_pin.exceptions import ParameterError
from robin_pin.plant import Inlet
from robin_pin.weld.bounds import ANGULAR_SPEED, PATH_ACCELERATION, _set
from robin_pin.weld.geometry import Weld
from robin_pin.weld.path import WeldPath, _inside


@dataclass(frozen=True)
class TimeLaw:
    """Limits of the planned motion: probe ``speed`` [m/s] in (l, z, h), heading rate
    ``alpha_rate`` [rad/s], path ``acceleration`` [m/s^2]."""

    speed: float = 0.03
    alpha_rate: float = 0.5
    acceleration: float = 0.1

    def __post_init__(self) -> None:
        for name, within in (
            ("speed", SPEED), ("alpha_rate", ANGULAR_SPEED), ("acceleration", PATH_ACCELERATION),
        ):  # fmt: skip
            _set(self, name, real(name, getattr(self, name), within=within))


def time_law(path: WeldPath, law: TimeLaw) -> np.ndarray:
    """Planned times (N,) [s] of the path samples: as fast as the probe speed, heading rate
    and acceleration limits allow, at rest at every break (corners, ends). No interval is
    planned faster than its limits: it takes at least its (l, z, h) length / ``speed`` and
    its heading change / ``alpha_rate``."""
    ds = np.diff(path.s)
    dlzh = np.linalg.norm(np.diff(path.x[:, :3], axis=0), axis=1)
    dalpha = np.abs(np.diff(path.x[:, 3]))
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.minimum(
            np.where(dlzh > 0, law.speed * ds / dlzh, np.inf),
            np.where(dalpha > 0, law.alpha_rate * ds / dalpha, np.inf),
        )
    # a sample's speed limit is the tighter of its two neighbouring intervals
    vmax = np.minimum(np.concatenate([[cap[0]], cap]), np.concatenate([cap, [cap[-1]]]))
    vmax[list(path.breaks)] = 0.0
    v = vmax.copy()
    a2 = 2.0 * law.acceleration
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + a2 * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + a2 * ds[i]))
    mean = 0.5 * (v[:-1] + v[1:])
    # an interval between two stops: accelerate and brake (a triangle profile), with a cruise
    # at the interval's speed limit where the triangle's peak would pass it (a trapezoid)
    peak = np.sqrt(law.acceleration * ds)
    with np.errstate(divide="ignore", invalid="ignore"):
        stops = np.where(
            peak <= cap, 2.0 * np.sqrt(ds / law.acceleration), ds / cap + cap / law.acceleration
        )
    dt = np.where(mean > 0, ds / np.maximum(mean, 1e-300), stops)
    return np.concatenate([[0.0], np.cumsum(dt)])


def heading_turn(
    weld: Weld,
    pipe_radius: float,
    obstacles: Sequence[Inlet] = (),
    spacing: float = 5e-4,
) -> float:
    """A lower bound [rad] of the heading change along the path of ``weld``
    (:func:`plan_path`), from its centreline alone: the probe heading follows the weld
    tangent (alpha = tangent + heading), so the path turns by at least the tangent's net
    change (a full turn round a saddle, 0 on a straight weld), unless an inlet blocks an end
    of the path (samples there are dropped), when 0 is returned. Its
    :func:`time_law` takes at least this / ``alpha_rate``."""
    try:
        line = weld.geometry.centreline(pipe_radius, spacing)
    except ParameterError:
        return 0.0
    tangent = np.unwrap(line.tangent)
    turn = abs(float(tangent[-1] - tangent[0]))
    if turn < 1e-9:
        return 0.0
    half = 0.5 * weld.pattern.band_width if weld.pattern.kind == "raster" else 0.0
    ends = np.array([0, -1])
    for offset in (weld.standoff - half, weld.standoff + half):  # the ends of the path
        l = line.l[ends] + offset * np.sin(line.tangent[ends])
        z = line.z[ends] - offset * np.cos(line.tangent[ends])
        if np.any(_inside(l, z, tuple(obstacles), pipe_radius) >= 0):
            return 0.0
    return turn
