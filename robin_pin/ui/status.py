"""The status line of the keyboard JOG: :class:`Status`, its one-line text, the pattern
that reads it back (:func:`parse_status`), and how a controller's state becomes a Status."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from robin_pin.developed_view import REPORT_COORDINATES
from robin_pin.exceptions import ParameterError, RobinError
from robin_pin.jog import GuardReport, JogController, JogStep
from robin_pin.safety_report import SafetyReport


@dataclass(frozen=True)
class Status:
    """What the status line shows: the mode tag; l, z, h [m] and alpha [rad] of the probe;
    the smallest clearance [m] of the extremal points and links to the obstacles (inf with
    none); the smallest singular value of the task Jacobian (nan before the first step);
    the active limits (``v`` velocity, ``damp`` damping, ``j<k>`` joint k at a position
    limit, numbered as in the full robot, ``guard``/``halt`` the 3D guard slowed/halted the
    step); the jogged axes; the null-space optimisation (None where the mode has none); the
    speed factor; the 3D ``guard`` report of the last step (None without a guard), shown as
    ``3d=<clearance>(<link>-<object>)``; the 3D ``safety`` report of the last step (None
    without the safety layer): its closest pair as ``3d=...`` (when there is no guard) and,
    when it slowed or halted the motion, ``halt=<pair>@<distance>mm`` or ``slow=...``; the
    ``acc`` limit when it shortened the step."""

    mode: str
    coordinates: tuple[float, float, float, float]
    clearance: float
    sigma_min: float
    limits: tuple[str, ...]
    jog: str
    null_space: bool | None
    speed: float
    guard: GuardReport | None = None
    safety: SafetyReport | None = None

    def line(self, width: int | None = None) -> str:
        """The status as one line of at most ``width`` characters: the last fields (speed,
        null-space, jogged axes, limits) are left out whole when it is too narrow."""
        if width is not None and (isinstance(width, bool) or not isinstance(width, int)):
            raise ParameterError(f"width must be an integer number of characters, got {width!r}")
        l, z, h, alpha = self.coordinates
        safety = _safety_fields(self.safety) if self.guard is None else []
        ns = "-" if self.null_space is None else ("on" if self.null_space else "off")
        fields = [
            f"[{self.mode}]",
            f"l={l:+.4f}",
            f"z={z:+.4f}",
            f"h={h:+.4f}",
            f"alpha={alpha:+.4f}",
            f"clr={self.clearance:+.3f}",
            f"smin={self.sigma_min:.4f}",
            *(
                [f"3d={self.guard.clearance:+.4f}({self.guard.closest.replace(' ', '')})"]
                if self.guard is not None
                else []
            ),
            *safety,
            f"lim={','.join(self.limits) or '-'}",
            f"jog={self.jog}",
            f"ns={ns}",
            f"v=x{self.speed:g}",
        ]
        text = " ".join(fields)
        if width is None:
            return text
        while len(text) > width and len(fields) > 7 + len(safety):  # the 3D words stay
            fields.pop()
            text = " ".join(fields)
        return text[: max(width, 0)]


STATUS_PATTERN = re.compile(
    r"\[(?P<mode>\w+)\] l=(?P<l>[-+.\dnaif]+) z=(?P<z>[-+.\dnaif]+) h=(?P<h>[-+.\dnaif]+) "
    r"alpha=(?P<alpha>[-+.\dnaif]+) clr=(?P<clr>[-+.\dnaif]+) smin=(?P<smin>[-+.\dnaif]+)"
    r"(?: 3d=(?P<d3>[-+.\dnaif]+)\((?P<closest>[^\s)]*)\))?"
    r"(?: (?P<safety>halt|slow)=(?P<reason>[^\s\x1b]+))?"
    r"(?: lim=(?P<lim>[^\s\x1b]+))?(?: jog=(?P<jog>[^\s\x1b]+))?(?: ns=(?P<ns>[^\s\x1b]+))?"
    r"(?: v=x(?P<v>[\d.]+))?"
)


def parse_status(text: str) -> dict[str, str | float] | None:
    """The fields of the last status line in ``text`` (numbers as floats; fields left out
    of a narrow line are missing), or None."""
    matches = list(STATUS_PATTERN.finditer(text))
    if not matches:
        return None
    out = {k: v for k, v in matches[-1].groupdict().items() if v is not None}
    for key in ("l", "z", "h", "alpha", "clr", "smin", "d3", "v"):
        if key in out:
            out[key] = float(out[key])
    return out


def _safety_fields(safety: SafetyReport | None) -> list[str]:
    """The status fields of a 3D safety report: ``3d=<clearance>(<pair>)`` and, when the
    motion was slowed or halted, ``halt=`` / ``slow=`` with the pair and its distance."""
    if safety is None:
        return []
    fields = [f"3d={safety.distance:+.4f}({safety.closest.replace(' ', '')})"]
    if safety.slowed:
        pair, distance, _ = safety.reason.rsplit(" ", 2)
        kind = "halt" if safety.halted else "slow"
        fields.append(f"{kind}={pair.replace(' ', '')}@{distance}mm")
    return fields


def _limits(step: JogStep | None, joint_offset: int) -> tuple[str, ...]:
    if step is None:
        return ()
    out = ["v"] if step.velocity_limited else []
    if step.acceleration_limited:
        out.append("acc")
    if step.damped:
        out.append("damp")
    if step.guarded:
        assert step.guard is not None  # guarded: there is a guard report
        out.append("halt" if step.guard.scale == 0.0 else "guard")
    for name in step.limited_joints:
        index = name.removeprefix("joint_")
        out.append(f"j{int(index) + joint_offset}" if index.isdigit() else name)
    return tuple(out)


def _coordinates(
    controller: JogController, q: np.ndarray, previous: np.ndarray | None
) -> np.ndarray | None:
    """The task coordinates of ``controller`` at ``q`` when its first four are l, z, h,
    alpha (l unwrapped near ``previous``), else None."""
    if tuple(label.split(".")[-1] for label in controller.labels[:4]) != REPORT_COORDINATES:
        return None
    try:
        return controller.task_coordinates(q, previous=previous)
    except RobinError:  # e.g. the probe on the pipe axis
        return None


def _status(
    tag: str,
    x: np.ndarray | None,
    monitor: JogController,
    q: np.ndarray,
    step: JogStep | None,
    jog: str,
    null_space: bool | None,
    speed: float,
    joint_offset: int = 0,
) -> Status:
    """The status from task coordinates ``x`` (l, z, h, alpha first) and the clearances of
    ``monitor``'s extremal points at ``q``."""
    coords = (math.nan,) * 4 if x is None else tuple(float(v) for v in x[:4])
    try:
        clearance = monitor.objective_terms(q).min_clearance if monitor.points else math.nan
    except RobinError:
        clearance = math.nan
    return Status(
        mode=tag,
        coordinates=coords,  # type: ignore[arg-type]
        clearance=clearance,
        sigma_min=math.nan if step is None else step.sigma_min,
        limits=_limits(step, joint_offset),
        jog=jog,
        null_space=null_space,
        speed=speed,
        guard=None if step is None else step.guard,
        safety=None if step is None else step.safety,
    )
