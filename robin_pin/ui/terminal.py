"""The keyboard JOG in a real terminal: :func:`cbreak` (no line buffering nor echo, the
terminal restored on exit, exceptions, Ctrl-C and Ctrl-\\ included; Ctrl-\\ raises
KeyboardInterrupt instead of ending the process), the status line refreshed in place, and the
real-time loops :func:`run_keyboard` and :func:`play_live`, which never wait for the browser
view (a keyboard JOG whose view is gone stops with :class:`ViewLostError`)."""

from __future__ import annotations

import contextlib
import math
import os
import select
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import TextIO

import numpy as np

from robin_pin.exceptions import RobinError
from robin_pin.runs import Run
from robin_pin.ui.keys import Keyboard, KeyDecoder, help_text
from robin_pin.ui.session import JogSession, ScriptPlayer
from robin_pin.ui.status import Status


class ViewLostError(RobinError, RuntimeError):
    """The browser view of a keyboard JOG is gone (its server ended or stopped answering):
    the JOG stops with it, so that the operator does not jog blind."""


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
    """A status line refreshed in place, with messages printed above it. The line fits the
    terminal (its last column left free, so that it never wraps): the status drops whole
    fields (:meth:`Status.line`); a prefix (the script's time) goes first when not even the
    mode fits beside it."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.last = ""

    def columns(self) -> int:
        """The terminal's width; for a stream that is not a terminal (or a terminal that
        reports no size), ``COLUMNS`` or the controlling terminal's, else 120."""
        try:
            columns = os.get_terminal_size(self.out.fileno()).columns
        except (AttributeError, OSError, ValueError):  # not a terminal
            columns = 0
        return columns if columns > 0 else shutil.get_terminal_size((120, 24)).columns

    def fit(self, status: Status, prefix: str = "") -> str:
        """``prefix`` and the status as one line that fits the terminal."""
        width = self.columns() - 1
        line = status.line(max(width - len(prefix), 0))
        return prefix + line if line else status.line(max(width, 0))

    def status(self, status: Status, prefix: str = "") -> None:
        self.last = self.fit(status, prefix)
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
            # the terminal's keys, then the other inputs' actions (the console page's)
            for action in [keyboard.press(key, now) for key in keys] + keyboard.poll(now):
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
