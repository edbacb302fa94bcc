"""Coverage of a weld: which stations were inspected, out of reach or blocked
(:data:`STATES`, :class:`Coverage`, :func:`coverage`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robin_pin.checks import (
    DISTANCE,
    real,
)
from robin_pin.weld.bounds import HEADING_TOLERANCE, SPACING, _count
from robin_pin.weld.path import WeldPath
from robin_pin.weld.tracking import PHASES, Tracking

#: Coverage states of a weld station, best first.
STATES: tuple[str, ...] = ("inspected", "out_of_reach", "blocked_arm", "blocked_inlet")


@dataclass(frozen=True)
class Coverage:
    """What of the weld was inspected: weld stations binned along u, bin ``edges`` (B + 1,)
    [m] and ``state`` (B,) index into :data:`STATES` (the worst state of the bin's path
    samples); ``length`` of the weld [m]."""

    edges: np.ndarray
    state: np.ndarray
    length: float

    def fractions(self) -> dict[str, float]:
        """Share of the weld length in each state."""
        width = np.diff(self.edges)
        total = float(width.sum()) or 1.0
        return {name: float(width[self.state == i].sum() / total) for i, name in enumerate(STATES)}

    def intervals(self) -> list[tuple[str, float, float]]:
        """Runs of equal state along the weld: (state, u_start, u_end) [m]."""
        out: list[tuple[str, float, float]] = []
        if not len(self.state):
            return out
        start = 0
        for i in range(1, len(self.state) + 1):
            if i == len(self.state) or self.state[i] != self.state[start]:
                out.append(
                    (STATES[int(self.state[start])], float(self.edges[start]), float(self.edges[i]))
                )
                start = i
        return out


def _row_states(
    tracking: Tracking, clearance: np.ndarray, tolerance: float, heading_tolerance: float
) -> np.ndarray:
    """The state of each row: out of reach where the probe is off the path by more than the
    tolerance or the task Jacobian is (nearly) singular (damped); blocked for the arm where a
    point or link of the chain is inside an inlet circle."""
    e = np.abs(tracking.error)
    out = np.zeros(len(tracking.times), dtype=int)
    reach = (
        (e[:, :3].max(axis=1) > tolerance)
        | (e[:, 3] > heading_tolerance)
        | (tracking.damping > 0.0)
    )
    out[reach] = STATES.index("out_of_reach")
    out[clearance < 0.0] = STATES.index("blocked_arm")
    # off the path because the 3D safety layer held the robot: by an inlet, or by anything else
    held = reach & (tracking.safety_scale < 1.0)
    by_inlet = np.array([" - inlet_" in reason for reason in tracking.safety_reason], dtype=bool)
    out[held & by_inlet] = STATES.index("blocked_inlet")
    out[held & ~by_inlet] = STATES.index("blocked_arm")
    return out


def _stalled_state(tracking: Tracking, rows: np.ndarray) -> int:
    """The state of the stations a stalled time law never reached: blocked by an inlet (or
    for the arm) when the 3D safety layer was holding the robot there at the end (the last
    row before the one at rest), else out of reach."""
    last = rows[-2] if rows.size > 1 else rows[-1]
    if tracking.safety_scale[last] < 1.0:
        by_inlet = " - inlet_" in tracking.safety_reason[last]
        return STATES.index("blocked_inlet" if by_inlet else "blocked_arm")
    return STATES.index("out_of_reach")


def coverage(
    path: WeldPath,
    tracking: Tracking,
    clearance: np.ndarray,
    tolerance: float = 1e-4,
    heading_tolerance: float = math.radians(0.5),
    resolution: float = 1e-3,
) -> Coverage:
    """The coverage of the weld of ``path`` by the inspection rows of ``tracking`` (with the
    arm's ``clearance`` (T,) [m] per row), in bins of ``resolution`` [m] along the weld:
    blocked by an inlet where the path point is inside (or on) an inlet circle, blocked for
    the arm where its clearance is negative (:func:`inspect_weld`: a point or link inside an
    inlet circle or below the pipe surface), out of reach where the tracking error is above
    ``tolerance`` [m] / ``heading_tolerance`` [rad], the Jacobian nearly singular (damped)
    or the time law stalled before reaching the station; blocked by an inlet (or for the
    arm) also where the 3D safety layer held the robot off the path by an inlet (or by
    anything else), and beyond, when it stalled so; inspected elsewhere."""
    length = path.length
    resolution = real("resolution", resolution, within=SPACING)
    tolerance = real("tolerance", tolerance, positive=True, within=DISTANCE)
    heading_tolerance = real(
        "heading_tolerance", heading_tolerance, positive=True, within=HEADING_TOLERANCE
    )
    nb = max(1, _count("coverage", length, resolution) - 1)
    edges = np.linspace(0.0, length, nb + 1)
    state = np.full(nb, -1)
    rows = np.flatnonzero(tracking.phase == PHASES.index("inspect"))
    row_state = _row_states(tracking, clearance, tolerance, heading_tolerance)[rows]
    if rows.size:
        samples = np.flatnonzero(path.inspect)
        k = np.clip(np.searchsorted(tracking.s[rows], path.s[samples]), 0, rows.size - 1)
        worst = np.maximum(row_state[k], row_state[np.maximum(k - 1, 0)])
        reached = path.s[samples] <= tracking.s[rows[-1]] + 1e-9  # a stalled time law
        worst = np.where(reached, worst, _stalled_state(tracking, rows))
        bins = np.clip(np.searchsorted(edges, path.u[samples], side="right") - 1, 0, nb - 1)
        np.maximum.at(state, bins, worst)
    if path.blocked.size:
        bins = np.clip(np.searchsorted(edges, path.blocked, side="right") - 1, 0, nb - 1)
        state[bins] = STATES.index("blocked_inlet")
    # bins no sample fell in (finer than the path): take the nearest sampled bin
    known = np.flatnonzero(state >= 0)
    if known.size == 0:
        state[:] = STATES.index("blocked_inlet")
    elif known.size < nb:
        nearest = known[np.clip(np.searchsorted(known, np.arange(nb)), 0, known.size - 1)]
        state = np.where(state >= 0, state, state[nearest])
    return Coverage(edges, state, length)
