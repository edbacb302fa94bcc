"""The 3D safety layer's settings (:class:`SafetySettings`): clearances per body group,
allowances, the velocity dampers' influence zone and approach speed, the joint
acceleration limits, each checked against its range; and the layer's tolerances."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robin_pin.checks import ACCELERATION, DISTANCE, DURATION, MARGIN, RELATIVE, SPEED, real
from robin_pin.core import core
from robin_pin.exceptions import ParameterError
from robin_pin.safety_report import GroupClearance

#: A pair farther than this beyond its d_s and the influence zone [m] is only bounded (by
#: its bounding sphere: one distance call), not solved; its distance is then a lower bound.
FAR = 0.02
#: Resolution of the largest share s of the task motion that the null space can make safe.
BISECTION_TOLERANCE: float = core.BISECTION_TOLERANCE  # defined in src/robin_core
#: Tolerance [m/s] on a damper inequality.
RATE_TOLERANCE: float = core.RATE_TOLERANCE


#: d_s of each body group against the pipe, the inlets and the scene [m] by default.
DEFAULT_CLEARANCE = GroupClearance(arm=0.003, holder=0.003, probe=0.003, contact=0.0)


#: The accepted range of each scalar setting of :class:`SafetySettings` (``docs/ranges.md``).
_RANGES = {
    "pipe_tolerance": RELATIVE,
    "weld_cap": DISTANCE,
    "self_clearance": DISTANCE,
    "influence": MARGIN,
    "approach_speed": SPEED,
    "acceleration_time": DURATION,
}


@dataclass(frozen=True)
class SafetySettings:
    """Settings of the 3D safety layer (lengths in [m], speeds in [m/s], times in [s]).

    ``clearance``: d_s of each body group against everything (:class:`GroupClearance`; its
    ``contact`` is the probe body's against the main pipe, 0: its face may touch the surface,
    never go into it); ``pipe_tolerance`` [-] and ``weld_cap`` [m]: the as-built allowance
    added to arm and holder against the main pipe, ``pipe_tolerance`` R + ``weld_cap``
    (radius tolerance of 0.5 % and a weld cap of 2 mm by default); ``self_clearance``: d_s
    between robot bodies; ``influence``: how far beyond d_s a damper starts; ``approach_speed`` xi:
    the fastest approach at the start of the influence zone; ``acceleration_time``: the
    joint acceleration limits are the velocity limits over this time (0.1 s: the rail 5,
    the arm 10 and the snake 15 rad/s^2 by default) unless ``joint_acceleration`` (n,)
    [rad/s^2] is given.
    """

    clearance: GroupClearance = DEFAULT_CLEARANCE
    pipe_tolerance: float = 0.005
    weld_cap: float = 0.002
    self_clearance: float = 0.002
    influence: float = 0.04
    approach_speed: float = 0.2
    acceleration_time: float = 0.1
    joint_acceleration: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.clearance, GroupClearance):
            raise ParameterError(
                "clearance must be a GroupClearance(arm, holder, probe, contact), got "
                f"{self.clearance!r}"
            )
        for name, value in zip(GroupClearance._fields, self.clearance, strict=True):
            real(f"clearance.{name}", value, within=DISTANCE)
        for name, within in _RANGES.items():
            real(name, getattr(self, name), within=within)
        if self.joint_acceleration is not None:
            if isinstance(self.joint_acceleration, str | bytes) or not isinstance(
                self.joint_acceleration, Sequence | np.ndarray
            ):
                raise ParameterError(
                    f"joint_acceleration must be a sequence of numbers, got "
                    f"{self.joint_acceleration!r}"
                )
            values = tuple(
                real("joint_acceleration", v, within=ACCELERATION) for v in self.joint_acceleration
            )
            object.__setattr__(self, "joint_acceleration", values)
