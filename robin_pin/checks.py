"""Checks of scalar parameters shared by the modules (one message style everywhere), and the
documented physical ranges of the values a user can give (``docs/ranges.md``)."""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from robin_pin.exceptions import ParameterError


class Range(NamedTuple):
    """A closed interval [lower, upper] of accepted values, in ``unit``."""

    lower: float
    upper: float
    unit: str

    def __str__(self) -> str:
        return f"[{self.lower:g}, {self.upper:g}] {self.unit}".rstrip()


#: Lengths of the robot, the pipe, inlets and obstacles: 1 mm to 10 m.
LENGTH = Range(1e-3, 10.0, "m")
#: Signed positions on or along the pipe (l, z, offsets): within 1 km of the origin.
POSITION = Range(-1e3, 1e3, "m")
#: Small distances that may be zero: clearances, margins of influence, tolerances (0 to 1 m).
DISTANCE = Range(0.0, 1.0, "m")
#: Angles given in radians: a few turns either way.
ANGLE = Range(-100.0, 100.0, "rad")
#: Angles given in degrees.
DEGREES = Range(-3600.0, 3600.0, "deg")
#: Weights and gains of the objective and the controller: 0 to 1e6.
GAIN = Range(0.0, 1e6, "")
#: Feedback gains K [1/s]: 0 to 1e4 (the step is stable for K dt < 2).
FEEDBACK = Range(0.0, 1e4, "1/s")
#: A control period dt: 10 us to 20 ms (the report's loop runs at 4 ms). The 3D safety layer
#: predicts each step linearly and constrains the pairs within its influence zone: a body
#: must not cross that zone (4 cm) in one step, which longer periods allow (at dt = 0.1 s a
#: random jog put the arm 0.1 m into the pipe).
PERIOD = Range(1e-5, 0.02, "s")
#: Durations of a run or a timing setting: 1 ms to one day.
DURATION = Range(1e-3, 86400.0, "s")
#: Linear speeds: 10 um/s to 10 m/s.
SPEED = Range(1e-5, 10.0, "m/s")
#: Joint accelerations: 1e-3 to 1e6 rad/s^2.
ACCELERATION = Range(1e-3, 1e6, "rad/s^2")
#: Heights above the pipe, h* among them: 0 to 10 m.
HEIGHT = Range(0.0, 10.0, "m")
#: A margin of influence that is not 0 (0 switches a margin off): 0.1 mm to 1 m.
MARGIN = Range(1e-4, 1.0, "m")
#: Symmetric joint position limits: 1 mrad to 100 rad (the rail may wind round the pipe).
JOINT_LIMIT = Range(1e-3, 100.0, "rad")
#: Joint velocity limits: 1 mrad/s to 100 rad/s.
JOINT_SPEED = Range(1e-3, 100.0, "rad/s")
#: Relative weights (joint weights of the least-norm inverse): 1e-6 to 1e6.
WEIGHT = Range(1e-6, 1e6, "")
#: Damping thresholds on the smallest singular value [-] and the largest damping [-].
THRESHOLD = Range(1e-9, 1.0, "")
DAMPING = Range(0.0, 10.0, "")
#: Relative tolerances, e.g. of the as-built pipe radius: 0 to 10 %.
RELATIVE = Range(0.0, 0.1, "")


def real(
    name: str,
    value: object,
    *,
    positive: bool = False,
    non_negative: bool = False,
    within: Range | None = None,
) -> float:
    """``value`` as a finite float (> 0 with ``positive``, >= 0 with ``non_negative``, in
    ``within`` when given), or a ParameterError naming ``name``, the value and the range."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an int of 400 digits
        raise ParameterError(f"{name} must be a finite real number, got {value!r}") from None
    bound = " and > 0" if positive else (" and >= 0" if non_negative else "")
    if not math.isfinite(value) or (positive and value <= 0.0) or (non_negative and value < 0.0):
        raise ParameterError(f"{name} must be finite{bound}, got {value!r}")
    if within is not None and not within.lower <= value <= within.upper:
        raise ParameterError(f"{name} = {value!r} is outside its range {within}")
    return value


def real_array(name: str, values: object, error: type[Exception] = ParameterError) -> np.ndarray:
    """``values`` (a number, a sequence or an array of real numbers: no bools, strings, bytes,
    complex, objects or records) as a float array of the same shape, or ``error`` naming
    ``name``; non-finite entries are left to the caller."""
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be real numbers, got {values!r}") from None
    if raw.dtype.kind not in "fiu":
        raise error(f"{name} must be real numbers (not {raw.dtype.name} values), got {values!r}")
    return raw.astype(float, copy=False)


def ranges_table() -> str:
    """The named ranges of this module as a Markdown table (``docs/ranges.md`` quotes it)."""
    rows = ["| range | lower | upper | unit |", "|---|---|---|---|"]
    for name, value in globals().items():
        if isinstance(value, Range):
            rows.append(f"| `{name}` | {value.lower:g} | {value.upper:g} | {value.unit} |")
    return "\n".join(rows)
