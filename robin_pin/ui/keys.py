"""Keys of the keyboard JOG: the key maps of the three modes, bytes -> key names
(:class:`KeyDecoder`) and key events -> the current command (:class:`Keyboard`, which holds
a key while its auto-repeats keep coming and drops it ``key_timeout`` after the last one).

:class:`Keyboard` is also the arbiter of the JOG's inputs: the terminal (:data:`TERMINAL`)
and the inputs of a :class:`Remote` such as the console page (a page's keys and buttons, a
gamepad). One input holds control at a time (:attr:`Keyboard.holder`, the terminal at
first; another takes it explicitly, with the ``c`` key); only its motion counts, and an
other input's command is held for :data:`REMOTE_TIMEOUT` after its last message (its
heartbeat), on the JOG loop's clock. Every input can stop: ``esc`` latches the stop (and a
stop from an input that does not hold control latches it too), which stays until the holder
re-enables the JOG (``u``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robin_pin.checks import Range, real
from robin_pin.exceptions import ParameterError

#: Default time [s] a fresh key press is held before its first auto-repeat must arrive.
KEY_DELAY = 0.6
#: Default time [s] without a repeat after which a held key counts as released.
KEY_TIMEOUT = 0.1
#: Speed factors selectable with + and - (the axes' speeds are given at factor 1).
SPEEDS: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0, 2.0)
#: Accepted key_delay and key_timeout [s].
KEY_TIME = Range(1e-3, 5.0, "s")
#: The terminal's name among the JOG's inputs (a :class:`Remote` names its own).
TERMINAL = "terminal"
#: How long [s] the command of an input other than the terminal holds after its last
#: message: its heartbeat must come sooner, or the JOG stops (a hidden tab, a lost socket).
REMOTE_TIMEOUT = 0.1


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
    "esc": "latch",
    "u": "unlatch",
    "c": "take_control",
}
ACTION_HELP: tuple[tuple[str, str], ...] = (
    ("+ -", "speed x0.1 .. x2"),
    ("space", "stop"),
    ("esc", "latched stop (u: re-enable)"),
    ("n", "null space on/off"),
    ("0", "reset to start"),
    ("c", "take control"),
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
    lines += ["  " + " | ".join(common[i : i + 3]) for i in range(0, len(common), 3)]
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


class Remote(Protocol):
    """Inputs of the JOG other than the terminal (e.g. :class:`robin_pin.viewer.Console`):
    :meth:`Keyboard.poll` lets it deliver its messages, at the JOG loop's time ``t`` [s],
    through the keyboard's :meth:`~Keyboard.remote_key`, :meth:`~Keyboard.remote_jog` and
    :meth:`~Keyboard.leave`."""

    def poll(self, keyboard: Keyboard, t: float) -> None: ...


class Keyboard:
    """Key events with timestamps [s] -> the current JOG command of the current mode, and
    the arbiter of the JOG's inputs (the terminal and those of a :class:`Remote`).

    ``key_delay`` [s]: how long a fresh press is held (it must exceed the terminal's
    auto-repeat delay for a hold not to pause once); ``key_timeout`` [s]: how long a held
    key survives without a repeat (the release latency). ``speed`` is one of
    :data:`SPEEDS`. Several motion keys may be held at once (opposite ones cancel).

    Control: :attr:`holder` is the input whose motion counts (:data:`TERMINAL` at first,
    None once a holder has gone); an input takes it with the ``c`` key. The terminal's
    motion keys count only while it holds control; another input jogs with
    :meth:`remote_jog`, each message holding its command for :data:`REMOTE_TIMEOUT` s.
    :attr:`latched` (the input that latched the stop, or None) zeroes the command until the
    holder re-enables the JOG. Every input can stop (``space``, ``esc``); the terminal can
    always quit; the other common keys count from the holder only. ``remote``: the other
    inputs, asked for their messages by :meth:`poll`.
    """

    def __init__(
        self,
        mode: str = "developed_view",
        *,
        key_delay: float = KEY_DELAY,
        key_timeout: float = KEY_TIMEOUT,
        speed: float = 1.0,
        remote: Remote | None = None,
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
        self.remote = remote
        #: The input whose motion counts (None: nobody, until an input takes control).
        self.holder: str | None = TERMINAL
        #: The input that latched the stop, None while the JOG is enabled.
        self.latched: str | None = None
        self._speed = SPEEDS.index(speed)
        self._held: dict[str, float] = {}  # terminal key -> deadline [s]
        # the holder's remote command: (input, fractions of the axes' speeds, deadline [s])
        self._remote: tuple[str, np.ndarray, float] | None = None
        self._actions: list[str] = []  # actions of the other inputs, for poll()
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
        """Drop every held key and the other inputs' command (the command becomes zero)."""
        self._held.clear()
        self._remote = None

    # -- the terminal
    def press(self, key: str, t: float) -> str | None:
        """A terminal key event at time ``t`` [s]. Returns ``"jog"`` for a motion key of
        this mode, the action of a common key (``quit``, ``stop``, ``speed``,
        ``null_space``, ``reset``, ``mode``, ``help``, ``latch``, ``unlatch``,
        ``control``) or None for a key without meaning here, or refused (a motion key
        while another input holds control or the stop is latched). ``mode``, ``speed``,
        ``stop``, ``latch``, ``unlatch`` and ``control`` are applied to this keyboard
        already."""
        t = _time(t)
        if not isinstance(key, str):
            raise ParameterError(f"a key must be a key name (str), got {key!r}")
        if key in self._bindings:
            if self.holder != TERMINAL or self.latched is not None:
                return None
            deadline = self._held.get(key)
            if deadline is not None and t <= deadline:  # an auto-repeat of a held key
                self._held[key] = t + self.key_timeout
            else:  # a fresh press: the first auto-repeat comes after the repeat delay
                self._held[key] = t + self.key_delay
            return "jog"
        action = ACTIONS.get(key)
        return None if action is None else self._act(TERMINAL, action)

    def _act(self, source: str, action: str) -> str | None:
        """Apply a common key's ``action`` from input ``source``; what the loop must know
        (as :meth:`press` returns it), or None if refused."""
        if action == "take_control":
            self.holder = source
            self.release_all()
            return "control"
        if action == "latch" or (action == "stop" and source != self.holder):
            self.latched = source  # a non-holder could not keep the motion stopped otherwise
            self.release_all()
            return "latch"
        if action == "stop":
            self.release_all()
            return "stop"
        if source == TERMINAL and action in ("quit", "help"):  # the program's own terminal
            return action
        if source != self.holder:
            return None
        if action == "unlatch":
            if self.latched is None:
                return None
            self.latched = None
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

    # -- the other inputs
    def poll(self, t: float) -> list[str]:
        """Let :attr:`remote` deliver its messages at time ``t`` [s]; returns the actions
        of the other inputs since the last poll that the JOG loop runs as it runs a
        terminal key's (``quit``, ``reset``, ``null_space``, ``mode``, ...)."""
        t = _time(t)
        if self.remote is not None:
            self.remote.poll(self, t)
        actions, self._actions = self._actions, []
        return actions

    def remote_key(self, source: str, key: str) -> str | None:
        """A common key (of :data:`ACTIONS`) from input ``source``: applied as
        :meth:`press` applies it, and its action kept for :meth:`poll`. Returns the
        action, or None for a key without meaning or refused."""
        action = ACTIONS.get(key) if isinstance(key, str) else None
        done = None if action is None else self._act(source, action)
        if done is not None:
            self._actions.append(done)
        return done

    def remote_jog(self, source: str, mode: str, fractions: Sequence[float], t: float) -> bool:
        """The command of input ``source`` at time ``t`` [s]: for each axis of ``mode`` a
        fraction in [-1, 1] of its speed (times the speed factor), held until
        ``t + REMOTE_TIMEOUT``. Counts (returns True) only from the holder, in the current
        mode, while the stop is not latched; otherwise the holder's command is zero.
        ParameterError for an unknown mode or fractions that are not one finite number per
        axis of it."""
        t = _time(t)
        if not isinstance(mode, str) or mode not in MODES:
            raise ParameterError(f"unknown mode {mode!r:.40}; modes: {', '.join(MODES)}")
        count = len(MODES[mode].axes)
        try:
            values = np.array(fractions, dtype=float)
        except (TypeError, ValueError):
            values = np.zeros(0)
        if values.shape != (count,) or not np.isfinite(values).all():
            raise ParameterError(
                f"a JOG command of mode {mode!r} is {count} finite numbers, got {fractions!r:.80}"
            )
        if source != self.holder or self.latched is not None or mode != self.mode:
            if self._remote is not None and self._remote[0] == source:
                self._remote = None
            return False
        self._remote = (source, np.clip(values, -1.0, 1.0), t + REMOTE_TIMEOUT)
        return True

    def leave(self, source: str) -> None:
        """Input ``source`` is gone (its page closed): its command stops at once, and if it
        held control nobody does until an input takes it."""
        if self._remote is not None and self._remote[0] == source:
            self._remote = None
        if self.holder == source:
            self.holder = None

    # -- the command
    def _expire(self, t: float) -> None:
        for key in [k for k, deadline in self._held.items() if t > deadline]:
            del self._held[key]

    def held(self, t: float) -> tuple[str, ...]:
        """The terminal's motion keys held at time ``t``."""
        self._expire(_time(t))
        return tuple(self._held)

    def next_deadline(self) -> float | None:
        """When the next held key or the other input's command will count as released
        [s], None if none is held."""
        deadlines = list(self._held.values())
        if self._remote is not None:
            deadlines.append(self._remote[2])
        return min(deadlines) if deadlines else None

    def _fractions(self, t: float) -> np.ndarray:
        """The command at ``t`` as fractions of the axes' speeds."""
        if self.latched is None and self.holder == TERMINAL:
            signs = np.zeros(len(self._keys.axes))
            for key in self.held(t):
                axis, sign = self._bindings[key]
                signs[axis] += sign
            return np.sign(signs)
        remote = self._remote
        if self.latched is None and remote is not None and _time(t) <= remote[2]:
            return remote[1]
        return np.zeros(len(self._keys.axes))

    def command(self, t: float) -> np.ndarray:
        """The command xdot at time ``t``: for each axis its speed times the speed factor
        times the holder's fraction (+1, -1 or 0 for a key), 0 while the stop is latched;
        shape (number of axes of the mode,), in the axes' units."""
        speeds = np.array([axis.speed for axis in self._keys.axes])
        return self._fractions(t) * speeds * self.speed

    def jogging(self, t: float) -> str:
        """The jogged axes at ``t`` as text, e.g. ``+l-z``; ``-`` when none; ``STOP`` while
        the stop is latched; ``@`` and the holder (``+l@page2``, ``-@nobody``) while the
        terminal does not hold control."""
        if self.latched is not None:
            return "STOP"
        signs = np.sign(self._fractions(t))
        text = "".join(
            f"{'+' if s > 0 else '-'}{axis.label}"
            for axis, s in zip(self._keys.axes, signs, strict=True)
            if s
        )
        text = text or "-"
        if self.holder != TERMINAL:
            text += "@" + (self.holder or "nobody").replace(" ", "")
        return text
