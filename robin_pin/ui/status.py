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

#: The fields of the status line, in the order the line shows them.
FIELDS: tuple[str, ...] = (
    "mode", "l", "z", "h", "alpha", "clr", "smin", "3d", "safety", "lim", "jog", "ns", "v"
)  # fmt: skip
#: Their priority, highest first. A line narrower than the whole status keeps the longest
#: run of fields from the start of this order that fits, each field whole (in the order of
#: :data:`FIELDS`): it drops whole fields from the end of this order, never cuts one. The
#: mode, then what stops or limits the motion (``halt=``/``slow=``, ``jog=``, ``lim=``) and
#: the operator's settings (``v=``, ``ns=``), then where the probe is (l, z, h, alpha), then
#: the clearances (3D, then the developed view's) and the smallest singular value.
PRIORITY: tuple[str, ...] = (
    "mode", "safety", "jog", "lim", "v", "ns", "l", "z", "h", "alpha", "3d", "clr", "smin"
)  # fmt: skip
#: What a number not known (nan) shows, e.g. ``smin=--`` before the first step.
PLACEHOLDER = "--"


def _number(value: float, spec: str) -> str:
    """``value`` formatted by ``spec``, or :data:`PLACEHOLDER` for nan."""
    return PLACEHOLDER if math.isnan(value) else format(value, spec)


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
    ``acc`` limit when it shortened the step. A number not known (nan) shows as
    :data:`PLACEHOLDER`."""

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

    def fields(self) -> dict[str, str]:
        """The fields that apply, by name (:data:`FIELDS`, in that order), as shown."""
        l, z, h, alpha = self.coordinates
        out = {
            "mode": f"[{self.mode}]",
            "l": f"l={_number(l, '+.4f')}",
            "z": f"z={_number(z, '+.4f')}",
            "h": f"h={_number(h, '+.4f')}",
            "alpha": f"alpha={_number(alpha, '+.4f')}",
            "clr": f"clr={_number(self.clearance, '+.3f')}",
            "smin": f"smin={_number(self.sigma_min, '.4f')}",
        }
        if self.guard is not None:  # the guard's 3D clearance, in place of the layer's
            closest = self.guard.closest.replace(" ", "")
            out["3d"] = f"3d={_number(self.guard.clearance, '+.4f')}({closest})"
        else:
            out.update(_safety_fields(self.safety))
        ns = "-" if self.null_space is None else ("on" if self.null_space else "off")
        out["lim"] = f"lim={','.join(self.limits) or '-'}"
        out["jog"] = f"jog={self.jog}"
        out["ns"] = f"ns={ns}"
        out["v"] = f"v=x{self.speed:g}"
        return out

    def line(self, width: int | None = None) -> str:
        """The status as one line; with ``width``, of at most ``width`` characters: whole
        fields are left out, the lowest :data:`PRIORITY` first, until it fits ("" when not
        even the mode fits)."""
        if width is not None and (isinstance(width, bool) or not isinstance(width, int)):
            raise ParameterError(f"width must be an integer number of characters, got {width!r}")
        fields = self.fields()
        if width is None:
            return " ".join(fields[name] for name in FIELDS if name in fields)
        shown: set[str] = set()
        length = -1  # of the fields shown, with a space between two
        for name in PRIORITY:
            if name not in fields:
                continue
            if length + 1 + len(fields[name]) > width:
                break
            shown.add(name)
            length += 1 + len(fields[name])
        return " ".join(fields[name] for name in FIELDS if name in shown)


_NUMBER = r"(?:--|[-+]?(?:inf|nan|\d+(?:\.\d*)?(?:e[-+]?\d+)?))"
_NAMES = "|".join(["[lzh]", "alpha", "clr", "smin", "3d", "halt", "slow", "lim", "jog", "ns", "v"])
#: A status line, whole or with fields left out (each optional but the mode, in the order
#: of :data:`FIELDS`); the mode must be followed by a field or end the line.
STATUS_PATTERN = re.compile(
    rf"\[(?P<mode>\w+)\](?=(?: (?:{_NAMES})=)|$|[\r\n\x1b])"
    rf"(?: l=(?P<l>{_NUMBER}))?(?: z=(?P<z>{_NUMBER}))?(?: h=(?P<h>{_NUMBER}))?"
    rf"(?: alpha=(?P<alpha>{_NUMBER}))?(?: clr=(?P<clr>{_NUMBER}))?"
    rf"(?: smin=(?P<smin>{_NUMBER}))?"
    rf"(?: 3d=(?P<d3>{_NUMBER})\((?P<closest>[^\s)]*)\))?"
    r"(?: (?P<safety>halt|slow)=(?P<reason>[^\s\x1b]+))?"
    r"(?: lim=(?P<lim>[^\s\x1b]+))?(?: jog=(?P<jog>[^\s\x1b]+))?(?: ns=(?P<ns>[^\s\x1b]+))?"
    r"(?: v=x(?P<v>\d+(?:\.\d*)?(?:e[-+]?\d+)?))?"
)


def parse_status(text: str) -> dict[str, str | float] | None:
    """The fields of the last status line in ``text`` (numbers as floats, nan for
    :data:`PLACEHOLDER`; fields left out of a narrow line are missing), or None."""
    matches = list(STATUS_PATTERN.finditer(text))
    if not matches:
        return None
    out: dict[str, str | float] = {
        k: v for k, v in matches[-1].groupdict().items() if v is not None
    }
    for key in ("l", "z", "h", "alpha", "clr", "smin", "d3", "v"):
        if key in out:
            out[key] = math.nan if out[key] == PLACEHOLDER else float(out[key])
    return out


def _safety_fields(safety: SafetyReport | None) -> dict[str, str]:
    """The status fields of a 3D safety report: ``3d=<clearance>(<pair>)`` and, when the
    motion was slowed or halted, ``halt=`` / ``slow=`` with the pair and its distance."""
    if safety is None:
        return {}
    closest = safety.closest.replace(" ", "")
    fields = {"3d": f"3d={_number(safety.distance, '+.4f')}({closest})"}
    if safety.slowed:
        kind = "halt" if safety.halted else "slow"
        parts = safety.reason.rsplit(" ", 2)  # "<pair> <distance> mm"
        if len(parts) == 3 and parts[2] == "mm":
            fields["safety"] = f"{kind}={parts[0].replace(' ', '')}@{parts[1]}mm"
        else:
            fields["safety"] = f"{kind}={safety.reason.replace(' ', '') or '-'}"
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
