"""The operator's console: a browser page that shows the JOG's numbers and warnings over
the live scene and takes the JOG's inputs (the terminal's keys, press-and-hold buttons, a
gamepad through the browser's Gamepad API).

:class:`Console` is the JOG program's side of it, a :class:`~robin_pin.ui.keys.Remote` of
the session's :class:`~robin_pin.ui.keys.Keyboard`: at every :meth:`Console.poll` (the JOG
loop's ``keyboard.poll(now)``) it hands the pages' messages to the keyboard, stamped with
the loop's clock, and sends the pages the session's state every :data:`STATE_PERIOD` s. The
keyboard arbitrates: one input holds control, a page's command holds
:data:`~robin_pin.ui.keys.REMOTE_TIMEOUT` s after its last message (the page's heartbeat),
and a page that closes stops at once. The page itself (``static/console.html``, ``.js``,
``.css``) is served by the viewer's server (:mod:`robin_pin.viewer.server`) at
:attr:`Console.url`, which holds the server's page token; :class:`ConsoleLink` is the ZMQ
link to it. The messages, JSON objects with a ``type``:

- page -> program: ``{"type": "key", "input": "page" | "gamepad", "key": K}``, a common key
  of :data:`~robin_pin.ui.keys.ACTIONS` (``c`` takes control, ``esc`` latches the stop,
  ``u`` re-enables, ``x`` quits, ...); ``{"type": "jog", "input": ..., "mode": M, "axes":
  [f, ...]}``, the command as fractions of the axes' speeds, sent every
  :data:`HEARTBEAT` s while it is not zero and once when it becomes zero. The input is
  ``page N`` or ``gamepad N`` to the keyboard (N: the page's number);
- program -> page: ``setup`` (the key maps, the speeds, the scene: R, h*, the inlets, the
  sheet's extent), when the page opens; ``state`` (the numbers, the words of the terminal's
  status line with their warning level, the holder of control, the latch), every
  :data:`STATE_PERIOD` s. The server adds ``hello`` (the page's number) and closes the
  socket with code 1001 when the program ends.
"""

from __future__ import annotations

import contextlib
import json
import math
import webbrowser
from typing import TYPE_CHECKING, Any

import numpy as np
import zmq

from robin_pin.developed_view import wrap_l
from robin_pin.exceptions import RobinError
from robin_pin.ui.keys import (
    ACTION_HELP,
    ACTIONS,
    MODE_ORDER,
    MODES,
    REMOTE_TIMEOUT,
    SPEEDS,
    Keyboard,
)
from robin_pin.ui.session import JogSession
from robin_pin.ui.status import Status
from robin_pin.viewer.channel import _context
from robin_pin.viewer.process import MeshcatServer

if TYPE_CHECKING:
    from robin_pin.viewer.viewer import RobinViewer

#: Time [s] between two state messages to the pages.
STATE_PERIOD = 0.05
#: Time [s] between two messages of a page that jogs (its heartbeat): well under
#: :data:`~robin_pin.ui.keys.REMOTE_TIMEOUT`.
HEARTBEAT = 0.03
#: How long [s] a failed step's message stays among the warnings.
ERROR_SHOWN = 3.0
#: The longest key name a page may send.
MAX_KEY = 16
#: What the limits of the status line (``lim=``) mean, and how loud they are: ``warn``
#: (the motion is limited), ``alert`` (the controller departs from the command), ``stop``.
LIMITS = {
    "v": ("warn", "velocity limit: the task motion is scaled down"),
    "acc": ("warn", "acceleration limit: the step is shortened"),
    "damp": ("alert", "damping: near a singularity, the command is not followed exactly"),
    "guard": ("alert", "3D guard: slowed near contact"),
    "halt": ("stop", "3D guard: halted before contact"),
}


def _number(value: float) -> float | None:
    """A float for JSON: None for nan and infinities (JSON has no such numbers)."""
    value = float(value)
    return value if math.isfinite(value) else None


class ConsoleLink:
    """The console's ZMQ link to the viewer's server: a DEALER socket that logs in with the
    server's token and never waits (a message the server cannot take now is dropped)."""

    def __init__(self, server: MeshcatServer) -> None:
        self._token = server.token
        socket = _context().socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.SNDHWM, 100)
        socket.setsockopt(zmq.PLAIN_USERNAME, b"robin_pin")
        socket.setsockopt(zmq.PLAIN_PASSWORD, self._token)
        socket.connect(server.zmq_url)
        self._socket = socket

    def send(self, page: int | None, message: dict[str, Any]) -> None:
        """``message`` to console page number ``page``, or to every page (None)."""
        target = b"" if page is None else str(page).encode()
        data = json.dumps(message, separators=(",", ":")).encode()
        with contextlib.suppress(zmq.Again):  # the server is not reading: dropped
            self._socket.send_multipart(
                [b"", self._token, b"console", target, data], flags=zmq.NOBLOCK
            )

    def receive(self) -> list[tuple[str, int, str]]:
        """The server's events since the last call: (``open`` | ``close`` | ``page``, the
        page's number, the page's message or "")."""
        events: list[tuple[str, int, str]] = []
        while True:
            try:
                frames = self._socket.recv_multipart(flags=zmq.NOBLOCK)
            except zmq.Again:
                return events
            if len(frames) == 4 and frames[0] == b"" and frames[2].isdigit():
                kind, number, data = frames[1].decode(errors="replace"), frames[2], frames[3]
                events.append((kind, int(number), data.decode(errors="replace")))

    def close(self) -> None:
        self._socket.close(linger=0)


class Console:
    """The console page of a live ``viewer`` for a keyboard JOG ``session`` (see the
    module's docstring). Give it to the keyboard (``keyboard.remote = console``): the JOG
    loop's ``keyboard.poll(now)`` then runs :meth:`poll`. ``link``: the transport (default:
    a :class:`ConsoleLink` to the viewer's server); ``verbose`` prints :attr:`url`,
    ``open_browser`` opens it. :meth:`close` (or the viewer's close) ends the link."""

    def __init__(
        self,
        viewer: RobinViewer,
        session: JogSession,
        *,
        link: ConsoleLink | None = None,
        verbose: bool = True,
        open_browser: bool = False,
    ) -> None:
        self.viewer = viewer
        self.session = session
        self.url = viewer.server.console_url
        self.link = ConsoleLink(viewer.server) if link is None else link
        self.pages: set[int] = set()
        self._next_state = -math.inf
        self._closed = False
        self.setup = self._setup()
        self.link.send(None, self.setup)  # the pages open already; the server learns of us
        if verbose:
            print(f"robin_pin console: {self.url}", flush=True)
        if open_browser:
            webbrowser.open(self.url, new=2)

    # ------------------------------------------------------------------ messages

    def poll(self, keyboard: Keyboard, t: float) -> None:
        """Hand the pages' messages to ``keyboard`` at time ``t`` [s] of the JOG loop, and
        send the pages the state when it is due (every :data:`STATE_PERIOD` s, and at once
        after a key or a page that opened or closed)."""
        if self._closed:
            return
        for kind, page, data in self.link.receive():
            if kind == "open":
                self.pages.add(page)
                self.link.send(page, self.setup)
                self._next_state = t
            elif kind == "close":
                self.pages.discard(page)
                for name in ("page", "gamepad"):
                    keyboard.leave(f"{name} {page}")
                self._next_state = t
            elif kind == "page" and page in self.pages and self._message(keyboard, page, data, t):
                self._next_state = t
        if self.pages and t >= self._next_state:
            self._next_state = t + STATE_PERIOD
            self.link.send(None, self.state(keyboard, t))

    def _message(self, keyboard: Keyboard, page: int, data: str, t: float) -> bool:
        """Apply one message of page number ``page``; True for a key (the state is sent at
        once). Anything malformed is dropped."""
        try:
            message = json.loads(data)
        except ValueError:
            return False
        if not isinstance(message, dict) or message.get("input") not in ("page", "gamepad"):
            return False
        source = f"{message['input']} {page}"
        kind = message.get("type")
        try:
            if kind == "key" and isinstance(message.get("key"), str):
                if len(message["key"]) <= MAX_KEY:
                    keyboard.remote_key(source, message["key"])
                return True
            mode, axes = message.get("mode"), message.get("axes")
            if kind == "jog" and isinstance(mode, str) and isinstance(axes, list):
                keyboard.remote_jog(source, mode, axes, t)
        except RobinError:  # a command of the wrong size, not finite: dropped
            pass
        return False

    # ------------------------------------------------------------------ contents

    def _setup(self) -> dict[str, Any]:
        """What a page needs once: the key maps, the speeds and the scene."""
        viewer, objective = self.viewer, self.session.monitor.objective_function
        radius = viewer.radius
        return {
            "type": "setup",
            "scenario": self.session.scenario.name,
            "modes": {
                name: {
                    "tag": keys.tag,
                    "title": keys.title,
                    "axes": [
                        {
                            "label": axis.label,
                            "unit": axis.unit,
                            "speed": axis.speed,
                            "plus": list(axis.plus),
                            "minus": list(axis.minus),
                            "description": axis.description,
                        }
                        for axis in keys.axes
                    ],
                }
                for name, keys in MODES.items()
            },
            "mode_order": list(MODE_ORDER),
            "actions": ACTIONS,
            "help": [list(item) for item in ACTION_HELP],
            "speeds": list(SPEEDS),
            "heartbeat": HEARTBEAT,
            "timeout": REMOTE_TIMEOUT,
            "scene": {
                "radius": radius,
                "h_star": objective.h_star,
                "margin": objective.margin,
                "z_range": [
                    viewer.pipe_centre - 0.5 * viewer.pipe_length,
                    viewer.pipe_centre + 0.5 * viewer.pipe_length,
                ],
                "inlets": [
                    {
                        "name": f"inlet_{j}",
                        "l": float(wrap_l(inlet.l, radius)),
                        "z": inlet.z,
                        "radius": inlet.radius,
                    }
                    for j, inlet in enumerate(viewer.obstacles)
                ],
            },
        }

    def state(self, keyboard: Keyboard, t: float) -> dict[str, Any]:
        """The state message at time ``t`` [s]: the terminal's status and its words, the
        coordinates (l, z, h [m], alpha, tilt [rad]) and what they are of, the commanded
        velocity, the extremal points, the inlets they are inside of and the probe in the
        developed view, the holder of control and the latch."""
        session = self.session
        status = session.status(keyboard, t)
        coordinates: list[float | None] = [None] * 5
        frames: list[str] = []
        if session.shown is not None:
            labels, x = session.shown
            coordinates[:4] = [_number(v) for v in x[:4]]
            frames = [label.split(".")[0] for label in labels[:4]]
            if len(labels) > 4 and labels[4].endswith(".tilt"):
                coordinates[4] = _number(x[4])
        points: list[list[float | None]] = []
        hit: list[bool] = []
        probe = None
        with contextlib.suppress(RobinError):  # the probe on the pipe axis: not drawn
            terms = session.monitor.objective_terms(session.q)
            points = [[_number(v) for v in point] for point in terms.points]
            inside = [terms.point_clearance < 0, terms.link_clearance < 0]
            hit = np.logical_or(*(np.any(c, axis=0) for c in inside)).tolist()
            l, z, _, alpha, tilt = session.monitor.task_coordinates(session.q)[:5]
            probe = [_number(float(wrap_l(l, self.viewer.radius))), _number(z), _number(alpha)]
            if coordinates[4] is None:  # the conventional mode: the probe's tilt anyway
                coordinates[4] = _number(tilt)
        return {
            "type": "state",
            "time": session.time,
            "resets": session.resets,
            "mode": session.mode,
            "line": status.line(),
            "coordinates": coordinates,
            "frames": frames,
            "command": [_number(v) for v in keyboard.command(t)],
            "jog": keyboard.jogging(t),
            "speed": keyboard.speed,
            "null_space": status.null_space,
            "holder": keyboard.holder,
            "latched": keyboard.latched,
            "warnings": self.warnings(status),
            "points": points,
            "inlets_hit": hit,
            "probe": probe,
        }

    def warnings(self, status: Status) -> list[dict[str, str]]:
        """The words of the terminal's status line that warn (limits, a halt and its reason,
        the 3D and the developed view's clearance, the smallest singular value), each with
        its level (``ok``, ``warn``, ``alert``, ``stop``) and what it means; a failed
        step's message last."""
        words = status.fields()
        out = []
        for name in status.limits:
            level, text = LIMITS.get(name, ("warn", f"joint {name.removeprefix('j')} at a limit"))
            out.append({"word": f"lim={name}", "level": level, "text": text})
        if not status.limits:
            out.append({"word": words["lim"], "level": "ok", "text": "no limit active"})
        safety = status.safety if status.guard is None else None
        if "safety" in words and safety is not None:
            kind = "halted" if safety.halted else "slowed"
            out.append(
                {
                    "word": words["safety"],
                    "level": "stop" if safety.halted else "alert",
                    "text": f"3D safety layer: {kind}",
                }
            )
        if "3d" in words:
            slowed = status.guard.scale < 1.0 if status.guard else bool(safety and safety.slowed)
            out.append(
                {
                    "word": words["3d"],
                    "level": "alert" if slowed else "ok",
                    "text": "3D clearance [m], closest pair",
                }
            )
        margin = self.session.monitor.objective_function.margin
        clearance = status.clearance
        level = "ok" if not clearance < margin else ("alert" if clearance >= 0 else "stop")
        text = "developed-view clearance [m] to the inlets"
        if clearance < 0:
            text += ": inside an inlet"
        out.append({"word": words["clr"], "level": level, "text": text})
        damped = "damp" in status.limits
        text = "smallest singular value of the task Jacobian" + (": damped" if damped else "")
        out.append({"word": words["smin"], "level": "alert" if damped else "ok", "text": text})
        error = self.session.last_error
        if error is not None and self.session.time - error[0] <= ERROR_SHOWN:
            out.append({"word": "stopped", "level": "stop", "text": error[1]})
        return out

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """End the link (the pages see the program end when the server does). Idempotent."""
        if not self._closed:
            self._closed = True
            self.link.close()
