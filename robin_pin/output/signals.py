"""The signals that end a program as Ctrl-C does (:data:`ENDING_SIGNALS`: SIGINT, SIGTERM,
SIGHUP): held back while a temporary file is made or removed (:func:`signals_held`), and
turned into a KeyboardInterrupt around a program (:func:`ending_signals`), raised again if
Python drops it until the program takes it (:func:`interrupt_taken`)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

#: The signals that end a program as Ctrl-C does (those this platform has).
ENDING_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def hold_signals() -> tuple[dict, list] | None:
    """Hold back :data:`ENDING_SIGNALS` (until :func:`release_signals`): their handlers
    replaced by one that notes the signal. Python runs signal handlers in the main thread
    only (whichever thread the signal reaches), so that is where this is needed and
    possible; elsewhere None, nothing held."""
    if threading.current_thread() is not threading.main_thread():
        return None
    caught: list[int] = []
    held: tuple[dict, list] = ({}, caught)
    try:
        for number in ENDING_SIGNALS:
            if signal.getsignal(number) not in (signal.SIG_IGN, None):
                # (signal.signal runs the handlers of signals pending first: may raise)
                held[0][number] = signal.signal(number, lambda signum, frame: caught.append(signum))
    except BaseException:
        release_signals(held)  # nothing was made yet: the interrupt goes on
        raise
    return held


def release_signals(held: tuple[dict, list] | None) -> None:
    """Undo :func:`hold_signals`, every handler put back whatever a pending signal's
    handler raises meanwhile; then a signal that came is raised again, for its own handler
    (a KeyboardInterrupt raised in the caller, for Ctrl-C)."""
    if held is None:
        return
    previous, caught = held
    raised = _set_handlers(previous)
    if raised is not None:
        raise raised
    for number in dict.fromkeys(caught):
        signal.raise_signal(number)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """:data:`ENDING_SIGNALS` held back while a short step that must not be cut in two
    runs (a temporary file made and removed, or removed)."""
    previous = hold_signals()
    try:
        yield
    finally:
        release_signals(previous)


def _set_handlers(handlers: dict) -> BaseException | None:
    """Put every signal's handler of ``handlers`` in place, whatever a pending signal's
    handler raises meanwhile (signal.signal runs them first, then sets nothing): the first
    exception so raised, None when none was."""
    raised = None
    for number, handler in handlers.items():
        while True:
            try:
                signal.signal(number, handler)
                break
            except BaseException as error:  # try again: the signal is no longer pending
                raised = raised or error
    return raised


#: How long [s] a program has to take an interrupt (:func:`interrupt_taken`) before it is
#: raised again: Python drops an exception raised in a weakref callback or ``__del__``
#: (garbage collection), where a signal's handler may run.
SWALLOWED_AFTER = 1.0


class _Interrupts:
    """The interrupts raised (a count), the last one taken, the timers of those to raise
    again."""

    def __init__(self) -> None:
        self.raised = 0
        self.taken = 0
        self.timers: list[threading.Timer] = []
        self.lock = threading.Lock()

    def later(self, signum: int, delay: float, ticket: int) -> None:
        """Raise ``signum`` again after ``delay`` [s] (unless interrupt ``ticket`` has been
        taken by then)."""

        def again() -> None:
            if self.taken < ticket:
                signal.raise_signal(signum)  # its handler then runs in the main thread

        timer = threading.Timer(delay, again)
        timer.daemon = True
        with self.lock:
            self.timers = [t for t in self.timers if t.is_alive()] + [timer]
        timer.start()

    def cancel(self) -> None:
        with self.lock:
            for timer in self.timers:
                timer.cancel()
            self.timers = []


_INTERRUPTS = _Interrupts()


def _raise_interrupt(signum, frame) -> None:
    """A KeyboardInterrupt, raised again after :data:`SWALLOWED_AFTER` unless the program
    takes it."""
    _INTERRUPTS.raised += 1
    _INTERRUPTS.later(signum, SWALLOWED_AFTER, _INTERRUPTS.raised)
    raise KeyboardInterrupt


def interrupt_taken() -> None:
    """Say that the program has caught the KeyboardInterrupt of a signal (first thing in
    its ``except KeyboardInterrupt``): it is not raised again (:func:`ending_signals`)."""
    _INTERRUPTS.taken = _INTERRUPTS.raised


@contextlib.contextmanager
def ending_signals() -> Iterator[None]:
    """Around a program: Ctrl-C, SIGTERM and SIGHUP all raise KeyboardInterrupt, so that it
    ends through its interrupt path (keeping what it ran, temporary files removed,
    :func:`interrupt_taken` then :func:`interrupted`); one dropped by Python (in a garbage
    collector's callback) is raised again (a compiled call is never cut: Python runs the
    handler after it). An ignored signal stays ignored; the handlers are put back at the end.
    Only in the main thread (elsewhere nothing is changed)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    try:
        for number in ENDING_SIGNALS:
            if signal.getsignal(number) not in (signal.SIG_IGN, None):
                previous[number] = signal.signal(number, _raise_interrupt)
        yield
    finally:
        _INTERRUPTS.cancel()
        _set_handlers(previous)  # a signal that comes now is dropped: the program ends
