"""Ranges and size caps of the weld numbers (``docs/weld-format.md``), and the small
checks the weld modules share."""

from __future__ import annotations

import math

from robin_pin.checks import (
    LENGTH,
    Range,
    real,
)
from robin_pin.exceptions import ParameterError

#: Path sample spacing: 10 um to 10 cm.
SPACING = Range(1e-5, 0.1, "m")
#: Heading rate limits: 1 mrad/s to 100 rad/s.
ANGULAR_SPEED = Range(1e-3, 100.0, "rad/s")
#: Path acceleration limits: 1 mm/s^2 to 100 m/s^2.
PATH_ACCELERATION = Range(1e-3, 100.0, "m/s^2")
#: Shares of a limit (joint_speed_share, min_slowdown): (0, 1].
SHARE = Range(0.0, 1.0, "")
#: Heading tolerance: (0, pi] rad, (0, 180] deg in a file.
HEADING_TOLERANCE = Range(0.0, math.pi, "rad")
HEADING_TOLERANCE_DEG = Range(0.0, 180.0, "deg")
#: How many times its planned duration a tracked trajectory may take (``max_stretch``).
STRETCH = Range(1.0, 1000.0, "")
#: A tracked trajectory not done after this many times its planned duration is cut off.
MAX_STRETCH = 10.0
#: Most samples of a path (weld, raster, start-up move, transit arc) or coverage bins.
MAX_SAMPLES = 1_000_000
#: Most planned control steps of one inspection (start-up and weld): 10 min at dt = 4 ms.
#: An inspection keeps about 3.3 kB per control step it tracks (its rows, the trajectory
#: arrays, the clearances and the report: measured with /usr/bin/time on the girth weld), so
#: the plans and :data:`MAX_TRACKED_STEPS` keep one under about 1 GB with the robot loaded.
MAX_PLANNED_STEPS = 150_000
#: Most control steps one inspection tracks (start-up and weld together, however slowed
#: down): beyond it the trajectory is cut off like one not done in :data:`MAX_STRETCH` times
#: its plan, and reported (13.3 min at dt = 4 ms; about 0.7 GB of rows).
MAX_TRACKED_STEPS = 200_000
#: Most approach points of a weld.
MAX_APPROACH = 100


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def check_radius(radius: object) -> float:
    """The pipe radius R [m] in :data:`robin_pin.checks.LENGTH`, or a ParameterError."""
    return real("pipe radius", radius, within=LENGTH)


def _count(what: str, length: float, spacing: float) -> int:
    """Samples of ``length`` [m] every ``spacing`` [m] or less (at least 2), at most
    :data:`MAX_SAMPLES` (a ParameterError naming the values otherwise)."""
    n = length / spacing
    if not n <= MAX_SAMPLES - 1:
        raise ParameterError(
            f"{what}: {length:.6g} m sampled every spacing = {spacing!r} m is {n + 1:.3g} "
            f"samples; at most {MAX_SAMPLES} (a larger spacing or a shorter path)"
        )
    return max(2, math.ceil(n) + 1)
