"""Keyboard JOG of ROBIN in a terminal: key maps, release detection, status line, sessions.

Terminals send no key-release events. A held key arrives as one press, then, after the
terminal's *repeat delay* (typically 0.25 to 0.66 s), as auto-repeats every *repeat interval*
(typically 30 to 40 ms). :class:`Keyboard` therefore holds a motion key for as long as its
repeats keep coming: the key is dropped (its command zeroed) when no repeat of it arrived
for ``key_timeout`` (0.1 s). A fresh press, before any repeat can have come, is held for
``key_delay`` (0.6 s) instead, so that a hold does not stutter while the first repeat is on
its way. So:

- releasing a held key stops its motion at most ``key_timeout`` after its last repeat, that
  is within 0.1 s of the release;
- a single tap jogs for ``key_delay`` (0.6 s at the chosen speed);
- if the terminal's repeat delay exceeds ``key_delay``, a hold pauses once, from
  ``key_delay`` until the first repeat: it errs on the side of stopping.

The classes here take keys with timestamps and need no terminal: :class:`KeyDecoder` turns
bytes into key names, :class:`Keyboard` key events into the current command,
:class:`JogSession` runs the three controllers of the report on one robot state and
records what was run, :class:`ScriptPlayer` plays a scenario's JOG script the same way.
:func:`run_keyboard` and :func:`play_live` are the real-time loops; :func:`cbreak` puts a
terminal in the mode they need and restores it on exit, exceptions, Ctrl-C and Ctrl-\\
included (Ctrl-\\, SIGQUIT, raises KeyboardInterrupt there instead of ending the process
at once). The loops never wait for the browser view: a keyboard JOG whose view is gone
stops (:class:`ViewLostError`), a script goes on without it.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
import re
import select
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TextIO

import numpy as np
import pinocchio as pin

from robin_pin.checks import Range, real
from robin_pin.description import load
from robin_pin.developed_view import REPORT_COORDINATES
from robin_pin.exceptions import ParameterError, RobinError, ScenarioError
from robin_pin.jog import (
    Guard,
    GuardReport,
    JogController,
    JogStep,
    alternative_controller,
    conventional_controller,
)
from robin_pin.runs import (
    Run,
    commanded_states,
    final_safety_row,
    safety_columns,
    safety_row,
    state_labels,
    task_states,
)
from robin_pin.safety_report import SafetyReport
from robin_pin.scenario import Scenario

__all__ = [
    "ACTIONS",
    "MODES",
    "SPEEDS",
    "Axis",
    "JogSession",
    "KeyDecoder",
    "Keyboard",
    "ModeKeys",
    "Recorder",
    "ScriptPlayer",
    "Status",
    "ViewLostError",
    "cbreak",
    "help_text",
    "parse_status",
    "play_live",
    "run_keyboard",
]

#: Default time [s] a fresh key press is held before its first auto-repeat must arrive.
KEY_DELAY = 0.6
#: Default time [s] without a repeat after which a held key counts as released.
KEY_TIMEOUT = 0.1
#: Speed factors selectable with + and - (the axes' speeds are given at factor 1).
SPEEDS: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0, 2.0)
#: Accepted key_delay and key_timeout [s].
KEY_TIME = Range(1e-3, 5.0, "s")


class ViewLostError(RobinError, RuntimeError):
    """The browser view of a keyboard JOG is gone (its server ended or stopped answering):
    the JOG stops with it, so that the operator does not jog blind."""


def _time(t: object) -> float:
    """A key event time [s]: a finite real number, else a ParameterError."""
    if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
        raise ParameterError(f"a key time must be a finite number of seconds, got {t!r}")
    return float(t)


# --------------------------------------------------------------------------- key maps


@dataclass(frozen=True)
class Axis:
    """One commanded coordinate: ``label``, ``speed`` at factor 1 in ``unit``, the keys that
    jog it up (``plus``) and down (``minus``), and what it is."""

    label: str
    unit: str
    speed: float
    plus: tuple[str, ...]
    minus: tuple[str, ...]
    description: str


@dataclass(frozen=True)
class ModeKeys:
    """A controller mode: its ``name`` (as in the scenario format), a short ``tag`` for the
    status line, a ``title`` and its axes, in the order of the controller's command xdot."""

    name: str
    tag: str
    title: str
    axes: tuple[Axis, ...]

    @property
    def bindings(self) -> dict[str, tuple[int, float]]:
        """key -> (axis index, +1 or -1)."""
        out: dict[str, tuple[int, float]] = {}
        for i, axis in enumerate(self.axes):
            out.update({key: (i, 1.0) for key in axis.plus})
            out.update({key: (i, -1.0) for key in axis.minus})
        return out


_L = Axis("l", "m/s", 0.05, ("d", "right"), ("a", "left"), "arc length round the pipe")
_Z = Axis("z", "m/s", 0.05, ("w", "up"), ("s", "down"), "position along the pipe")
_ALPHA = Axis("alpha", "rad/s", 0.3, ("q",), ("e",), "heading on the surface")

#: The three controllers of the report with their key maps (1, 2, 3 select them).
MODES: dict[str, ModeKeys] = {
    "developed_view": ModeKeys(
        "developed_view",
        "dev",
        "13-DoF developed-view JOG of the probe (null-space optimisation)",
        (
            _L,
            _Z,
            Axis("h", "m/s", 0.02, ("r",), ("f",), "height above the surface"),
            _ALPHA,
        ),
    ),
    "alternative": ModeKeys(
        "alternative",
        "alt",
        "6-DoF alternative part: 5-DoF JOG of the tool in the moving frame F_f",
        (
            Axis("x", "m/s", 0.03, ("d", "right"), ("a", "left"), "along x_f = x_6 x e_z"),
            Axis("y", "m/s", 0.03, ("w", "up"), ("s", "down"), "along y_f = x_6 x x_f"),
            Axis("z", "m/s", 0.03, ("r",), ("f",), "along z_f = x_6, the tool axis"),
            Axis("rot_x", "rad/s", 0.3, ("t",), ("g",), "rotation about x_f"),
            Axis("rot_y", "rad/s", 0.3, ("y",), ("h",), "rotation about y_f"),
        ),
    ),
    "conventional": ModeKeys(
        "conventional",
        "conv",
        "7-DoF conventional part: O7 (l, z, h), alpha of z_6, heights of O3 and O5",
        (
            _L,
            _Z,
            Axis("h", "m/s", 0.02, ("r",), ("f",), "height of O7 above the surface"),
            Axis("alpha", "rad/s", 0.3, ("q",), ("e",), "heading of the last link (z_6)"),
            Axis("h3", "m/s", 0.02, ("t",), ("g",), "height of O3"),
            Axis("h5", "m/s", 0.02, ("y",), ("h",), "height of O5"),
        ),
    ),
}
MODE_ORDER: tuple[str, ...] = ("developed_view", "alternative", "conventional")

#: Keys common to every mode -> action.
ACTIONS: dict[str, str] = {
    "x": "quit",
    "ctrl-d": "quit",
    " ": "stop",
    "+": "faster",
    "=": "faster",
    "-": "slower",
    "_": "slower",
    "n": "null_space",
    "0": "reset",
    "m": "next_mode",
    "1": "mode:developed_view",
    "2": "mode:alternative",
    "3": "mode:conventional",
    "?": "help",
}
ACTION_HELP: tuple[tuple[str, str], ...] = (
    ("+ -", "speed x0.1 .. x2"),
    ("space", "stop"),
    ("n", "null space on/off"),
    ("0", "reset to start"),
    ("1 2 3 m", "mode: developed view, alternative, conventional, next"),
    ("?", "help"),
    ("x", "quit (also Ctrl-D, Ctrl-C, Ctrl-\\)"),
)
_KEY_NAMES = {"right": "->", "left": "<-", "up": "^", "down": "v", " ": "space"}


def help_text(mode: str) -> str:
    """The key map of ``mode`` and the common keys, a few lines of text."""
    keys = MODES[mode]
    name = lambda ks: ", ".join(_KEY_NAMES.get(k, k) for k in ks)  # noqa: E731
    lines = [f"[{keys.tag}] {keys.title}"]
    for axis in keys.axes:
        lines.append(
            f"  {name(axis.plus):>8} / {name(axis.minus):<8} {axis.label:>5} +/- "
            f"{axis.speed:g} {axis.unit}  ({axis.description})"
        )
    common = [f"{k} {v}" for k, v in ACTION_HELP]
    lines.append("  " + " | ".join(common[:4]))
    lines.append("  " + " | ".join(common[4:]))
    return "\n".join(lines)


# --------------------------------------------------------------------------- keys


_ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}


class KeyDecoder:
    """Bytes read from a terminal -> key names: printable characters as themselves, the
    arrow keys as ``up``, ``down``, ``right``, ``left``, Ctrl-D as ``ctrl-d``, a lone Escape
    as ``esc`` and other escape sequences as ``unknown``. A sequence split across reads is
    completed by the next :meth:`feed`; :meth:`flush` ends a pending lone Escape."""

    def __init__(self) -> None:
        self._pending = b""

    def feed(self, data: bytes) -> list[str]:
        data = self._pending + data
        self._pending = b""
        keys: list[str] = []
        i = 0
        while i < len(data):
            byte = data[i]
            if byte != 0x1B:
                keys.append("ctrl-d" if byte == 0x04 else chr(byte))
                i += 1
                continue
            if i + 1 == len(data):
                self._pending = data[i:]
                break
            kind = data[i + 1]
            if kind == ord("O"):  # SS3: ESC O <final>
                if i + 2 == len(data):
                    self._pending = data[i:]
                    break
                keys.append(_ARROWS.get(chr(data[i + 2]), "unknown"))
                i += 3
            elif kind == ord("["):  # CSI: ESC [ <parameters> <final 0x40-0x7E>
                j = i + 2
                while j < len(data) and not 0x40 <= data[j] <= 0x7E:
                    j += 1
                if j == len(data):
                    self._pending = data[i:]
                    break
                keys.append(_ARROWS.get(chr(data[j]), "unknown"))
                i = j + 1
            else:
                keys.append("esc")
                i += 1
        return keys

    def flush(self) -> list[str]:
        pending, self._pending = self._pending, b""
        return ["esc"] if pending == b"\x1b" else (["unknown"] if pending else [])


class Keyboard:
    """Key events with timestamps [s] -> the current JOG command of the current mode.

    ``key_delay`` [s]: how long a fresh press is held (it must exceed the terminal's
    auto-repeat delay for a hold not to pause once); ``key_timeout`` [s]: how long a held
    key survives without a repeat (the release latency). ``speed`` is one of
    :data:`SPEEDS`. Several motion keys may be held at once (opposite ones cancel).
    """

    def __init__(
        self,
        mode: str = "developed_view",
        *,
        key_delay: float = KEY_DELAY,
        key_timeout: float = KEY_TIMEOUT,
        speed: float = 1.0,
    ) -> None:
        if not isinstance(mode, str) or mode not in MODES:
            raise ParameterError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        key_delay = real("key_delay", key_delay, within=KEY_TIME)
        key_timeout = real("key_timeout", key_timeout, within=KEY_TIME)
        if key_timeout > key_delay:
            raise ParameterError(
                f"key_timeout ({key_timeout!r} s) must not exceed key_delay ({key_delay!r} s)"
            )
        if isinstance(speed, bool) or speed not in SPEEDS:
            raise ParameterError(f"speed must be one of {SPEEDS}, got {speed!r}")
        self.key_delay = float(key_delay)
        self.key_timeout = float(key_timeout)
        self._speed = SPEEDS.index(speed)
        self._held: dict[str, float] = {}  # key -> deadline [s]
        self.mode = mode

    @property
    def mode(self) -> str:
        return self._mode

    @mode.setter
    def mode(self, mode: str) -> None:
        if not isinstance(mode, str) or mode not in MODES:
            raise ParameterError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        self._mode = mode
        self._keys = MODES[mode]
        self._bindings = self._keys.bindings
        self.release_all()

    @property
    def keys(self) -> ModeKeys:
        return self._keys

    @property
    def speed(self) -> float:
        """The speed factor applied to every axis."""
        return SPEEDS[self._speed]

    def release_all(self) -> None:
        """Drop every held key (the command becomes zero)."""
        self._held.clear()

    def press(self, key: str, t: float) -> str | None:
        """A key event at time ``t`` [s]. Returns ``"jog"`` for a motion key of this mode,
        the action of a common key (``quit``, ``stop``, ``speed``, ``null_space``,
        ``reset``, ``mode``, ``help``) or None for a key without meaning here. ``mode`` and
        ``speed`` are applied to this keyboard already, ``stop`` too."""
        t = _time(t)
        if not isinstance(key, str):
            raise ParameterError(f"a key must be a key name (str), got {key!r}")
        if key in self._bindings:
            deadline = self._held.get(key)
            if deadline is not None and t <= deadline:  # an auto-repeat of a held key
                self._held[key] = t + self.key_timeout
            else:  # a fresh press: the first auto-repeat comes after the repeat delay
                self._held[key] = t + self.key_delay
            return "jog"
        action = ACTIONS.get(key)
        if action is None:
            return None
        if action == "stop":
            self.release_all()
        elif action in ("faster", "slower"):
            step = 1 if action == "faster" else -1
            self._speed = min(max(self._speed + step, 0), len(SPEEDS) - 1)
            return "speed"
        elif action == "next_mode":
            self.mode = MODE_ORDER[(MODE_ORDER.index(self.mode) + 1) % len(MODE_ORDER)]
            return "mode"
        elif action.startswith("mode:"):
            self.mode = action.removeprefix("mode:")
            return "mode"
        return action

    def _expire(self, t: float) -> None:
        for key in [k for k, deadline in self._held.items() if t > deadline]:
            del self._held[key]

    def held(self, t: float) -> tuple[str, ...]:
        """The motion keys held at time ``t``."""
        self._expire(_time(t))
        return tuple(self._held)

    def next_deadline(self) -> float | None:
        """When the next held key will count as released [s], None if none is held."""
        return min(self._held.values()) if self._held else None

    def _directions(self, t: float) -> np.ndarray:
        signs = np.zeros(len(self._keys.axes))
        for key in self.held(t):
            axis, sign = self._bindings[key]
            signs[axis] += sign
        return np.sign(signs)

    def command(self, t: float) -> np.ndarray:
        """The command xdot at time ``t``: for each axis + or - its speed times the speed
        factor, or 0; shape (number of axes of the mode,), in the axes' units."""
        speeds = np.array([axis.speed for axis in self._keys.axes])
        return self._directions(t) * speeds * self.speed

    def jogging(self, t: float) -> str:
        """The jogged axes at ``t`` as text, e.g. ``+l-z``; ``-`` when none."""
        signs = self._directions(t)
        text = "".join(
            f"{'+' if s > 0 else '-'}{axis.label}"
            for axis, s in zip(self._keys.axes, signs, strict=True)
            if s
        )
        return text or "-"


# --------------------------------------------------------------------------- status line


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
        out.append("halt" if step.guard.scale == 0.0 else "guard")
    for name in step.limited_joints:
        index = name.removeprefix("joint_")
        out.append(f"j{int(index) + joint_offset}" if index.isdigit() else name)
    return tuple(out)


# --------------------------------------------------------------------------- recording


def _clearances(controller: JogController, q: np.ndarray) -> tuple[float, float, float]:
    """(smallest point clearance, smallest link clearance, largest |h_i - h*|) [m]."""
    if not controller.points:
        return math.nan, math.nan, math.nan
    terms = controller.objective_terms(q)
    points = float(terms.point_clearance.min()) if terms.point_clearance.size else math.inf
    links = float(terms.link_clearance.min()) if terms.link_clearance.size else math.inf
    h_star = controller.objective_function.h_star
    return points, links, float(np.abs(terms.heights - h_star).max())


class Recorder:
    """Rows of a run, one per recorded instant, measured with ``monitor`` (a controller of
    the recorded robot): its task coordinates and the clearances of its extremal points."""

    def __init__(self, monitor: JogController, optimize: bool = True) -> None:
        self.monitor = monitor
        self.optimize = optimize
        self.rows: list[tuple] = []

    @property
    def last_time(self) -> float:
        return self.rows[-1][0] if self.rows else -math.inf

    def add(
        self,
        t: float,
        q: np.ndarray,
        x: np.ndarray | None = None,
        sigma_min: float = math.nan,
        limited: bool = False,
        safety: SafetyReport | None = None,
    ) -> None:
        """Record instant ``t`` [s] at configuration ``q``; ``x`` its task coordinates
        (measured by the monitor when None), ``sigma_min``, ``limited`` and the 3D
        ``safety`` report of its step (measured by the monitor when None)."""
        if x is None:
            previous = self.rows[-1][2] if self.rows else None
            x = task_states(self.monitor, q, previous)
        row = (t, q.copy(), np.array(x, dtype=float), *_clearances(self.monitor, q))
        measured = safety_row(safety) if safety is not None else final_safety_row(self.monitor, q)
        self.rows.append((*row, sigma_min, limited, measured))  # one append: Ctrl-C safe

    def run(
        self,
        t: float,
        q: np.ndarray,
        commands: list[np.ndarray] | None = None,
        dt: float | None = None,
    ) -> Run:
        """The :class:`~robin_pin.runs.Run` of the rows plus a last one at (``t``, ``q``).
        ``commands`` (one per row, each held ``dt`` [s]) give ``Run.commanded`` = x(0) +
        their integral, as :func:`~robin_pin.runs.run_scenario` does; without them it is
        nan."""
        rows = list(self.rows)
        if commands is not None:
            commands = commands[: len(rows)]
        last_sigma = rows[-1][6] if rows else math.nan
        previous = rows[-1][2] if rows else None
        x_end = task_states(self.monitor, q, previous)
        end = (t, q.copy(), x_end, *_clearances(self.monitor, q), last_sigma, False)
        rows.append((*end, final_safety_row(self.monitor, q)))
        times, qs, xs, points, links, heights, sigma, limited, safety = (
            list(c) for c in zip(*rows, strict=True)
        )
        x = np.array(xs)
        if commands is not None:
            steps = np.diff(np.array(times)) if dt is None else dt
            commanded = commanded_states(self.monitor, x[0], commands, steps)
        else:
            commanded = np.full_like(x, math.nan)
        return Run(
            times=np.array(times),
            q=np.array(qs),
            x=x,
            commanded=commanded,
            labels=state_labels(self.monitor),
            point_clearance=np.array(points),
            link_clearance=np.array(links),
            height_error=np.array(heights),
            sigma_min=np.array(sigma),
            limited=np.array(limited, dtype=bool),
            optimize=self.optimize,
            **safety_columns(safety),
        )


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


# --------------------------------------------------------------------------- sessions


class JogSession:
    """One robot state (the full 13-DoF ROBIN of a developed-view ``scenario``) jogged by
    the report's three controllers, switched with :meth:`set_mode`:

    - ``developed_view``: the scenario's controller on the full robot, command
      [dl, dz, dh, dalpha] of the probe, null-space optimisation of w(q);
    - ``alternative``: :func:`~robin_pin.jog.alternative_controller` on
      ``load("alternative")`` mounted where the conventional part holds it (its base at
      frame dh_7 of the current pose); it moves the snake joints 8..13, command
      [x, y, z, rot_x, rot_y] in F_f;
    - ``conventional``: :func:`~robin_pin.jog.conventional_controller` on
      ``load("conventional")``; it moves joints 1..6 (q7 locked), the snake carried
      along, command [dl, dz, dh of O7, dalpha, dh3, dh5].

    Every step is recorded (idle instants at 10 Hz) for :meth:`run`. A ``guard``
    (e.g. :class:`robin_pin.clearance.ClearanceGuard`) checks the developed-view
    controller's steps.
    """

    IDLE_RECORD_PERIOD = 0.1
    MOVED = 1e-9  # [rad] a smaller step counts as idle

    def __init__(
        self,
        scenario: Scenario,
        robot: pin.RobotWrapper | None = None,
        guard: Guard | None = None,
    ) -> None:
        if scenario.variant != "full" or scenario.mode != "developed_view":
            raise ScenarioError(
                f"{scenario.source or scenario.name}: the keyboard JOG needs a scenario of "
                f"mode 'developed_view' on robot.variant 'full' (got mode {scenario.mode!r}, "
                f"variant {scenario.variant!r}); play it with --script"
            )
        self.scenario = scenario
        self.robot = robot or scenario.load_robot()
        self.dt = scenario.dt
        self.start = scenario.start_configuration(self.robot)
        self.q = self.start.copy()
        self.time = 0.0
        options = scenario.controller_options
        self._generic = {
            k: options[k]
            for k in ("feedback_gain", "damping_threshold", "max_damping")
            if k in options
        }
        self._params = dict(scenario.robot_parameters)
        self._controllers: dict[str, JogController] = {
            "developed_view": scenario.controller(self.robot, guard=guard)
        }
        conventional = load(
            "conventional", **{k: v for k, v in self._params.items() if k != "cells"}
        )
        self._controllers["conventional"] = conventional_controller(
            conventional, scenario.pipe_radius, **self._generic
        )
        self._conventional_joints = conventional.model.nq
        self._alternative_base: np.ndarray | None = None
        self.monitor = scenario.controller(self.robot)
        self.recorder = Recorder(self.monitor, optimize=True)
        self.last_step: JogStep | None = None
        self._previous: dict[str, np.ndarray] = {}  # last status coordinates per mode
        self.mode = "developed_view"

    # -- modes ---------------------------------------------------------------------------
    def _slice(self, mode: str) -> slice:
        n = self._conventional_joints
        return {"developed_view": slice(None), "conventional": slice(0, n)}.get(
            mode, slice(n, None)
        )

    def _mount_alternative(self) -> None:
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, self.q)
        base = data.oMf[model.getFrameId(f"dh_{self._conventional_joints}")].homogeneous.copy()
        if self._alternative_base is not None and np.allclose(base, self._alternative_base):
            return
        robot = load("alternative", base=pin.SE3(base), **self._params)
        self._controllers["alternative"] = alternative_controller(robot, **self._generic)
        self._alternative_base = base

    def set_mode(self, mode: str) -> None:
        """Switch to ``mode`` (``developed_view``, ``alternative``, ``conventional``) at the
        current pose; the new controller holds where the robot is."""
        if not isinstance(mode, str) or mode not in MODES:
            raise ParameterError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        if mode == "alternative":
            self._mount_alternative()
        self._controllers[mode].reset()
        self.mode = mode
        self.last_step = None

    @property
    def controller(self) -> JogController:
        return self._controllers[self.mode]

    @property
    def null_space(self) -> bool:
        """The null-space optimisation of the developed-view controller."""
        return self._controllers["developed_view"].optimize

    @null_space.setter
    def null_space(self, on: bool) -> None:
        self._controllers["developed_view"].optimize = bool(on)

    # -- motion --------------------------------------------------------------------------
    def step(self, xdot: np.ndarray) -> JogStep:
        """One control period ``dt`` with command ``xdot`` of the current mode."""
        part = self._slice(self.mode)
        step = self.controller.step(self.q[part], xdot, self.dt)
        q_next = self.q.copy()
        q_next[part] = step.q
        moved = float(np.max(np.abs(q_next - self.q))) > self.MOVED
        if moved or self.time - self.recorder.last_time >= self.IDLE_RECORD_PERIOD - 1e-9:
            self.recorder.add(
                self.time,
                self.q,
                sigma_min=step.sigma_min,
                limited=step.limited,
                safety=step.safety if self.mode == "developed_view" else None,
            )
        self.q = q_next
        self.time += self.dt
        self.last_step = step
        return step

    def reset(self) -> None:
        """Back to the start pose, every controller holding there."""
        self.q = self.start.copy()
        for controller in self._controllers.values():
            controller.reset()
        self.set_mode(self.mode)

    # -- output --------------------------------------------------------------------------
    def status(self, keyboard: Keyboard, t: float) -> Status:
        """The status line at time ``t``: l, z, h, alpha of the probe, or in the
        conventional mode of O7 (alpha of z_6), the jogged frame there."""
        if self.mode == "conventional":
            controller, q = self.controller, self.q[self._slice(self.mode)]
        else:
            controller, q = self.monitor, self.q
        x = _coordinates(controller, q, self._previous.get(self.mode))
        if x is not None:
            self._previous[self.mode] = x
        return _status(
            MODES[self.mode].tag,
            x,
            self.monitor,
            self.q,
            self.last_step,
            keyboard.jogging(t),
            self.null_space if self.mode == "developed_view" else None,
            keyboard.speed,
            self._conventional_joints if self.mode == "alternative" else 0,
        )

    def run(self) -> Run:
        """What was run so far, the current pose last (Run.commanded is nan)."""
        return self.recorder.run(self.time, self.q)


class ScriptPlayer:
    """Plays a scenario's JOG script step by step with the scenario's controller (any mode),
    as :func:`robin_pin.runs.run_scenario` does; :meth:`run` gives what was played so far,
    so an interrupted script still leaves its trajectory; ``guard`` checks its steps."""

    def __init__(
        self,
        scenario: Scenario,
        robot: pin.RobotWrapper | None = None,
        optimize: bool = True,
        guard: Guard | None = None,
    ) -> None:
        self.scenario = scenario
        self.robot = robot or scenario.load_robot()
        self.dt = scenario.dt
        self.controller = scenario.controller(self.robot, optimize=optimize, guard=guard)
        self.q = scenario.start_configuration(self.robot)
        self.commands = [
            seg.xdot for seg in scenario.script for _ in range(round(seg.duration / self.dt))
        ]
        self.index = 0
        self.recorder = Recorder(self.controller, optimize=optimize)
        self.last_step: JogStep | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.commands)

    @property
    def time(self) -> float:
        return self.index * self.dt

    def step(self) -> JogStep:
        xdot = self.commands[self.index]
        step = self.controller.step(self.q, xdot, self.dt)
        self.recorder.add(
            self.time,
            self.q,
            step.x,
            step.sigma_min,
            step.limited,
            step.safety,
        )
        self.q = step.q
        self.index += 1
        self.last_step = step
        return step

    def play(self) -> Run:
        """Play the rest of the script as fast as possible."""
        while not self.done:
            self.step()
        return self.run()

    def status(self) -> Status:
        jog = "-"
        if self.index:
            labels = [label.split(".")[-1] for label in self.controller.labels]
            xdot = self.commands[self.index - 1]
            # a script of the report's four coordinates leaves the tilt (held) out
            signs = zip(labels[: len(xdot)], xdot, strict=True)
            jog = "".join(f"{'+' if v > 0 else '-'}{k}" for k, v in signs if v) or "-"
        previous = self.recorder.rows[-1][2] if self.recorder.rows else None
        mode = MODES[self.scenario.mode].tag
        ns = self.controller.optimize if self.controller.points else None
        x = _coordinates(self.controller, self.q, previous)
        return _status(mode, x, self.controller, self.q, self.last_step, jog, ns, 1.0)

    def run(self) -> Run:
        return self.recorder.run(self.time, self.q, self.commands, self.dt)


# --------------------------------------------------------------------------- terminal


def _quit_signal(signum: int, frame: object) -> None:
    raise KeyboardInterrupt("Ctrl-\\ (SIGQUIT)")


@contextlib.contextmanager
def _quit_interrupts() -> Iterator[None]:
    """SIGQUIT (Ctrl-\\) raises KeyboardInterrupt, as Ctrl-C does, instead of ending the
    process at once with the terminal left without echo: in the main thread, unless the
    program handles SIGQUIT itself."""
    sigquit = getattr(signal, "SIGQUIT", None)
    if sigquit is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(sigquit)
    if previous != signal.SIG_DFL:
        yield
        return
    signal.signal(sigquit, _quit_signal)
    try:
        yield
    finally:
        signal.signal(sigquit, previous)


@contextlib.contextmanager
def cbreak(fd: int, out: TextIO | None = None) -> Iterator[None]:
    """The terminal ``fd`` without line buffering nor echo (signals kept: Ctrl-C and Ctrl-\\
    raise KeyboardInterrupt), the cursor hidden on ``out``; everything restored on exit."""
    import termios  # POSIX only: the rest of this module works without a terminal

    with _quit_interrupts(), _raw(termios, fd, out):
        yield


@contextlib.contextmanager
def _raw(termios, fd: int, out: TextIO | None) -> Iterator[None]:
    saved = termios.tcgetattr(fd)
    mode = termios.tcgetattr(fd)
    mode[3] &= ~(termios.ICANON | termios.ECHO)
    mode[6][termios.VMIN] = 1
    mode[6][termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, mode)
    if out is not None:
        out.write("\x1b[?25l")
        out.flush()
    try:
        yield
    finally:
        with _interrupts_deferred(), contextlib.suppress(termios.error, OSError):
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)  # (the terminal may be gone)
            if out is not None:
                out.write("\x1b[?25h\n")
                out.flush()


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[None]:
    """Ctrl-C and Ctrl-\\ held back until the block is done (the terminal restored)."""
    names = ("SIGINT", "SIGQUIT", "SIGTERM", "SIGHUP")
    signals = {getattr(signal, name) for name in names if hasattr(signal, name)}
    if not hasattr(signal, "pthread_sigmask") or not signals:
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class _Screen:
    """A status line refreshed in place, with messages printed above it."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.last = ""

    def columns(self) -> int:
        try:
            return os.get_terminal_size(self.out.fileno()).columns
        except (AttributeError, OSError, ValueError):  # not a terminal
            return shutil.get_terminal_size((120, 24)).columns

    def status(self, status: Status, prefix: str = "") -> None:
        self.last = prefix + status.line(self.columns() - 1 - len(prefix))
        self.out.write("\r" + self.last + "\x1b[K")
        self.out.flush()

    def message(self, text: str) -> None:
        self.out.write("\r\x1b[K" + text.replace("\n", "\r\n") + "\r\n" + self.last + "\x1b[K")
        self.out.flush()


TICK = 0.01  # [s] the loop wakes at least this often
STATUS_PERIOD = 0.1  # [s] between status refreshes (and at every change of the command)
DISPLAY_PERIOD = 0.04  # [s] between viewer frames
MAX_LAG = 0.1  # [s] of control steps caught up at most after a stall


def run_keyboard(
    session: JogSession,
    keyboard: Keyboard,
    *,
    fd: int | None = None,
    out: TextIO | None = None,
    viewer=None,
    clock: Callable[[], float] = time.monotonic,
) -> str:
    """Jog ``session`` from the keyboard on terminal ``fd`` (default stdin) in real time
    until a quit key or end of input; returns ``"quit"`` or ``"eof"``. The status line goes
    to ``out`` (default stdout); ``viewer`` (a :class:`~robin_pin.viewer.RobinViewer`)
    is redrawn at 25 Hz, without waiting for its server. Control steps of ``session.dt``
    follow the wall clock. When the viewer's view is gone (its server ended or stopped
    answering) the JOG stops: :class:`ViewLostError` says why. KeyboardInterrupt (Ctrl-C,
    Ctrl-\\) and ViewLostError propagate after the terminal is restored."""
    fd = sys.stdin.fileno() if fd is None else fd
    out = sys.stdout if out is None else out
    screen = _Screen(out)
    decoder = KeyDecoder()
    keyboard.mode = session.mode
    with cbreak(fd, out):
        out.write(help_text(keyboard.mode).replace("\n", "\r\n") + "\r\n")
        t_sim = clock()
        last_status = last_display = -math.inf
        last_jog = None
        while True:
            deadline = keyboard.next_deadline()
            now = clock()
            wait = TICK if deadline is None else min(TICK, max(deadline - now, 0.0) + 1e-4)
            ready, _, _ = select.select([fd], [], [], wait)
            now = clock()
            data = os.read(fd, 1024) if ready else None
            # the steps since the last wake-up, with the command held until now
            xdot = keyboard.command(now)
            steps = int((now - t_sim) / session.dt)
            if steps * session.dt > MAX_LAG:  # stalled: drop the lost time
                steps = int(MAX_LAG / session.dt)
                t_sim = now - steps * session.dt
            t_sim += steps * session.dt
            try:
                for _ in range(steps):
                    session.step(xdot)
            except RobinError as error:
                keyboard.release_all()
                screen.message(f"stopped: {error}")
            if data == b"":
                return "eof"
            keys = decoder.feed(data) if data else decoder.flush()
            for key in keys:
                action = keyboard.press(key, now)
                if action == "quit":
                    screen.status(session.status(keyboard, now))
                    return "quit"
                if action == "reset":
                    keyboard.release_all()
                    session.reset()
                    if viewer is not None:
                        viewer.clear_trail()
                    screen.message("reset: back to the start pose")
                elif action == "mode":
                    session.set_mode(keyboard.mode)
                    screen.message(help_text(keyboard.mode))
                elif action == "null_space":
                    session.null_space = not session.null_space
                    state = "on" if session.null_space else "off"
                    screen.message(f"null-space optimisation {state}")
                elif action == "help":
                    screen.message(help_text(keyboard.mode))
            jog = keyboard.jogging(now)
            if keys or jog != last_jog or now - last_status >= STATUS_PERIOD:
                screen.status(session.status(keyboard, now))
                last_status, last_jog = now, jog
            if viewer is not None and now - last_display >= DISPLAY_PERIOD:
                last_display = now
                try:
                    viewer.display(session.q)
                except RobinError as error:  # no jogging blind: stop, and say why
                    keyboard.release_all()
                    raise ViewLostError(
                        f"the browser view is gone ({error}): the keyboard JOG stopped, "
                        "not to jog blind"
                    ) from None


def _display(viewer, q: np.ndarray, screen: _Screen | None):
    """Draw ``q``; on a viewer error say so (once: the viewer is dropped) and return None,
    the script going on without the view."""
    try:
        viewer.display(q)
    except RobinError as error:
        if screen is not None:
            screen.message(f"the browser view is gone ({error}); the script goes on without it")
        return None
    return viewer


def play_live(
    player: ScriptPlayer,
    viewer=None,
    *,
    out: TextIO | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> Run:
    """Play the script in real time, the status line on ``out`` and ``viewer`` redrawn at
    25 Hz (without waiting for its server); returns the run. When the view is gone, the
    script goes on without it, after one message."""
    out = sys.stdout if out is None else out
    screen = _Screen(out)
    t0 = clock()
    last = -math.inf
    try:
        while not player.done:
            now = clock()
            target = min(int((now - t0) / player.dt), len(player.commands))
            while player.index < target:
                player.step()
            if now - last >= DISPLAY_PERIOD:
                if viewer is not None:
                    viewer = _display(viewer, player.q, screen)
                screen.status(player.status(), f"t={player.time:6.2f} s ")
                last = now
            time.sleep(max(0.0, min(TICK, t0 + (player.index + 1) * player.dt - clock())))
    finally:
        out.write("\n")
        out.flush()
    return player.run()
