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

The modules, one concept each, in the order they build on one another:

- :mod:`robin_pin.ui.keys`: the key maps (:data:`MODES`, :data:`ACTIONS`, :func:`help_text`),
  :class:`KeyDecoder` (bytes -> key names) and :class:`Keyboard` (key events with
  timestamps -> the current command, and the arbiter of the JOG's inputs: the terminal and
  a :class:`Remote` such as the console page, one holding control at a time, the latched
  stop); no terminal needed;
- :mod:`robin_pin.ui.status`: :class:`Status`, the status line, and :func:`parse_status`,
  which reads it back;
- :mod:`robin_pin.ui.session`: :class:`JogSession` runs the three controllers of the report
  on one robot state and records what was run, :class:`ScriptPlayer` plays a scenario's JOG
  script the same way, :class:`Recorder` keeps the rows of a run;
- :mod:`robin_pin.ui.terminal`: :func:`run_keyboard` and :func:`play_live`, the real-time
  loops; :func:`cbreak` puts a terminal in the mode they need and restores it on exit,
  exceptions, Ctrl-C and Ctrl-\\ included (Ctrl-\\, SIGQUIT, raises KeyboardInterrupt there
  instead of ending the process at once). The loops never wait for the browser view: a
  keyboard JOG whose view is gone stops (:class:`ViewLostError`), a script goes on without
  it.

Every public name is importable from this package; :mod:`robin_pin.keyboard` re-exports them
for compatibility.
"""

from robin_pin.ui.keys import (
    ACTION_HELP,
    ACTIONS,
    KEY_DELAY,
    KEY_TIME,
    KEY_TIMEOUT,
    MODE_ORDER,
    MODES,
    REMOTE_TIMEOUT,
    SPEEDS,
    TERMINAL,
    Axis,
    Keyboard,
    KeyDecoder,
    ModeKeys,
    Remote,
    help_text,
)
from robin_pin.ui.session import JogSession, Recorder, ScriptPlayer
from robin_pin.ui.status import STATUS_PATTERN, Status, parse_status
from robin_pin.ui.terminal import (
    DISPLAY_PERIOD,
    MAX_LAG,
    STATUS_PERIOD,
    TICK,
    ViewLostError,
    cbreak,
    play_live,
    run_keyboard,
)

__all__ = [
    "ACTIONS",
    "ACTION_HELP",
    "DISPLAY_PERIOD",
    "KEY_DELAY",
    "KEY_TIME",
    "KEY_TIMEOUT",
    "MAX_LAG",
    "MODES",
    "MODE_ORDER",
    "REMOTE_TIMEOUT",
    "SPEEDS",
    "STATUS_PATTERN",
    "STATUS_PERIOD",
    "TERMINAL",
    "TICK",
    "Axis",
    "JogSession",
    "KeyDecoder",
    "Keyboard",
    "ModeKeys",
    "Recorder",
    "Remote",
    "ScriptPlayer",
    "Status",
    "ViewLostError",
    "cbreak",
    "help_text",
    "parse_status",
    "play_live",
    "run_keyboard",
]
