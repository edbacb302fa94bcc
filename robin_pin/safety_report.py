"""What the 3D safety layer of a JOG step reports (:attr:`robin_pin.JogStep.safety`)."""

from __future__ import annotations

import math
from typing import NamedTuple

#: Body groups of the safety model, in the order of :class:`GroupClearance` (whose fourth
#: entry, ``contact``, is the probe against the main pipe).
GROUPS: tuple[str, ...] = ("arm", "holder", "probe")
#: Index of ``contact`` in :class:`GroupClearance`.
CONTACT = 3
#: Depth [m] into the main pipe tolerated for the probe body (its face's contact) when a
#: start or an inspection is judged; every other body must keep a clearance >= 0.
CONTACT_DEPTH = 0.002


class GroupClearance(NamedTuple):
    """A length [m] per body group: the smallest 3D signed distance (negative =
    penetration) of the group to anything it must not touch, or the safety distance d_s of
    the group (:attr:`robin_pin.safety.SafetySettings.clearance`). ``arm``: carriage, arm and
    snake links and actuators, against the main pipe, the inlets, the scene obstacles and
    the other bodies of the SRDF's collision pairs (the rail ring included); ``holder``: the
    probe holder link, the same; ``probe``: the probe body against all that but the main
    pipe; ``contact``: the probe body against the main pipe, which its face may touch."""

    arm: float
    holder: float
    probe: float
    contact: float


#: The clearances of a run without a safety layer.
UNKNOWN_CLEARANCE = GroupClearance(math.nan, math.nan, math.nan, math.nan)


def touches(clearance: GroupClearance) -> bool:
    """Whether ``clearance`` has a body inside something: a negative arm, holder or probe
    clearance, or the probe deeper than :data:`CONTACT_DEPTH` in the main pipe."""
    return min(clearance.arm, clearance.holder, clearance.probe) < 0.0 or (
        clearance.contact < -CONTACT_DEPTH
    )


class SafetyReport(NamedTuple):
    """The 3D safety layer's account of one step.

    ``scale`` in [0, 1]: the share of the commanded task motion kept (1 = as commanded,
    0 = halted); ``halted``: the commanded motion was stopped; ``reason``: why the motion
    was slowed or halted (``""`` when free), e.g. ``"cell_11 - pipe 2.0 mm"``;
    ``closest`` / ``distance`` [m]: the body pair with the smallest clearance at the input
    configuration and that clearance; ``clearance``: per body group (:class:`GroupClearance`);
    ``task_limited``: the task coordinates stopped at a task-space limit (e.g. ``"ee.h"``
    when the probe face reached the surface); ``acceleration_limited``: a joint acceleration
    limit shortened the step; ``heading_singular``: the probe axis is near the surface
    normal, where alpha is ill-defined (it is then held by damping, never swung)."""

    scale: float
    halted: bool
    reason: str
    closest: str
    distance: float
    clearance: GroupClearance
    task_limited: tuple[str, ...] = ()
    acceleration_limited: bool = False
    heading_singular: bool = False

    @property
    def slowed(self) -> bool:
        """The 3D layer slowed or halted the commanded motion."""
        return self.scale < 1.0
