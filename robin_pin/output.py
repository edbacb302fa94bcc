"""Writing results safely: file-safe names, paths checked before a run, atomic writes.

A program checks every output path when it starts (:func:`check_targets`), so a run is
never lost to an unwritable folder at its end; every file is written to a temporary file in
the same folder and renamed over the target (:func:`atomic_open`, :func:`atomic_path`,
:func:`write_atomic`), so a reader never sees half a file, a symlink planted at the target
is replaced, not followed, and an earlier result is overwritten only with ``force``. A
program writing several files writes each one it can (:class:`Batch`) before it reports
the ones it could not.

CSV results share one shape, a header row then the rows (:func:`write_rows`).

The programs (:mod:`robin_pin.programs`, run by ``robin-pin`` and ``scripts/``) share the
rest: a user error is one line ``program: error: <message>`` on stderr and exit status 2
(:class:`ProgramParser`, :func:`user_errors`, :func:`number_flag`, :func:`folder_exists`),
a bug still shows its traceback. Ctrl-C, SIGTERM and SIGHUP end a program the same way
(:func:`ending_signals`): a KeyboardInterrupt, after which it keeps what it ran and says so
in one line, exit status 130 (:func:`interrupted`); no temporary file is left behind,
whenever the interrupt comes (temporary files are made and removed with these signals held
back).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import os
import re
import signal
import stat
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, NoReturn, SupportsFloat

from robin_pin.checks import Range, real
from robin_pin.exceptions import OutputError, ParameterError, RobinError

#: Longest file-name stem a result gets (file systems allow 255 bytes for the whole name).
MAX_STEM = 100
#: Longest file name when the file system does not say (NAME_MAX of Linux and macOS).
NAME_MAX = 255
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
#: Exit status of a program ended by Ctrl-C, SIGTERM or SIGHUP (128 + SIGINT, as shells give).
INTERRUPTED = 130
#: The signals that end a program as Ctrl-C does (those this platform has).
ENDING_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def safe_name(name: str, fallback: str = "result") -> str:
    """``name`` as a file-name stem: runs of characters other than letters, digits, ``.``,
    ``_`` and ``-`` become ``_``, leading dots are dropped (no ``.``, ``..`` or hidden
    files), at most :data:`MAX_STEM` characters; ``fallback`` (made safe the same way)
    when nothing is left but ``_``."""
    stem = _UNSAFE.sub("_", str(name)).lstrip(".")[:MAX_STEM]
    if stem.strip("_"):
        return stem
    fallback = _UNSAFE.sub("_", str(fallback)).lstrip(".")[:MAX_STEM]
    return fallback if fallback.strip("_") else "result"


def unique_names(names: Iterable[str], fallback: str = "result") -> list[str]:
    """:func:`safe_name` of each of ``names``, in order, made unique: a stem already given
    (compared case-insensitively, for case-insensitive file systems) gets ``-2``, ``-3``,
    ... (the stem shortened so that it stays within :data:`MAX_STEM`)."""
    used: set[str] = set()
    stems = []
    for name in names:
        stem = candidate = safe_name(name, fallback)
        count = 1
        while candidate.casefold() in used:
            count += 1
            suffix = f"-{count}"
            candidate = stem[: MAX_STEM - len(suffix)] + suffix
        used.add(candidate.casefold())
        stems.append(candidate)
    return stems


def _reason(error: BaseException) -> str:
    return error.strerror if isinstance(error, OSError) and error.strerror else str(error)


def _existing(path: Path) -> bool:
    """Whether ``path`` exists as a file (or a symlink, never followed) that a result may
    replace; an :class:`OutputError` when it is a directory or not a regular file (a device
    such as /dev/full, a pipe, a socket: renaming over it would replace the node)."""
    try:
        info = os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return False  # a parent that is not a folder: check_folder names it
    except (OSError, ValueError) as error:
        raise OutputError(f"cannot write {path}: {_reason(error)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise OutputError(f"{path} is a directory, not a file to write")
    if not (stat.S_ISREG(info.st_mode) or stat.S_ISLNK(info.st_mode)):
        raise OutputError(
            f"{path} is not a regular file (a device, pipe or socket): results are written "
            "to regular files only"
        )
    return True


def _check_name(path: Path) -> None:
    try:
        limit = os.pathconf(path.parent, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        limit = NAME_MAX
    if len(os.fsencode(path.name)) > limit:
        raise OutputError(f"cannot write {path}: file name longer than {limit} bytes")


def check_target(path: str | os.PathLike, *, force: bool = False) -> Path:
    """``path`` as a file that can be written now: its folder exists (created) and is
    writable, the path is not a directory nor a device, pipe or socket, its name is not
    too long, and it does not exist unless ``force`` (an :class:`OutputError` naming the
    path otherwise). A symlink at ``path`` counts as an existing file: it is replaced,
    never followed."""
    path = Path(path)
    check_folder(path.parent)
    _check_name(path)
    if _existing(path) and not force:
        raise OutputError(f"{path} exists: pass --force to overwrite it")
    return path


def check_targets(paths: Iterable[str | os.PathLike], *, force: bool = False) -> list[Path]:
    """:func:`check_target` of every path, before a run writes them: also refused, a path
    given twice (two results would overwrite each other); without ``force``, the existing
    ones are named together in one :class:`OutputError`."""
    checked: list[Path] = []
    seen: dict[str, Path] = {}
    existing: list[Path] = []
    for path in map(Path, paths):
        try:
            key = os.path.join(os.path.realpath(path.parent), path.name)
        except (OSError, ValueError):
            key = os.path.abspath(path)
        if key in seen:
            also = "" if str(seen[key]) == str(path) else f" (also as {seen[key]})"
            raise OutputError(f"{path} would be written twice{also}: two results, one file")
        seen[key] = path
        check_folder(path.parent)
        _check_name(path)
        if _existing(path):
            existing.append(path)
        checked.append(path)
    if existing and not force:
        more = f" (and {len(existing) - 1} more earlier results)" if len(existing) > 1 else ""
        raise OutputError(f"{existing[0]} exists{more}: pass --force to overwrite")
    return checked


def check_folder(folder: str | os.PathLike) -> Path:
    """``folder`` created if needed and checked writable by writing a temporary file in it
    (an :class:`OutputError` naming it otherwise)."""
    folder = Path(folder)
    try:
        if folder.exists() and not folder.is_dir():
            raise OutputError(f"{folder} is not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        with _signals_held(), tempfile.NamedTemporaryFile(dir=folder, prefix=".robin_pin-check-"):
            pass
    except (OSError, ValueError) as error:
        if isinstance(error, OutputError):
            raise
        raise OutputError(f"cannot write to {folder}: {_reason(error)}") from None
    return folder


def _hold_signals() -> tuple[dict, list] | None:
    """Hold back :data:`ENDING_SIGNALS` (until :func:`_release_signals`): their handlers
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
        _release_signals(held)  # nothing was made yet: the interrupt goes on
        raise
    return held


def _release_signals(held: tuple[dict, list] | None) -> None:
    """Undo :func:`_hold_signals`, every handler put back whatever a pending signal's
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
def _signals_held() -> Iterator[None]:
    """:data:`ENDING_SIGNALS` held back while a short step that must not be cut in two
    runs (a temporary file made and removed, or removed)."""
    previous = _hold_signals()
    try:
        yield
    finally:
        _release_signals(previous)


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


def _remove(temporary: str) -> None:
    with _signals_held():
        Path(temporary).unlink(missing_ok=True)


def _temporary(path: Path) -> tuple[int, str]:
    """A new temporary file beside ``path`` (hidden, its name short enough whatever the
    length of ``path``'s): its descriptor and name."""
    try:
        return tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:40]}.", suffix=".tmp")
    except (OSError, ValueError) as error:
        raise OutputError(f"cannot write {path}: {_reason(error)}") from None


def _commit(temporary: str, path: Path) -> None:
    """Rename the written ``temporary`` over ``path`` (a file or a symlink there is
    replaced, not followed), then sync the folder (best effort)."""
    os.chmod(temporary, 0o644)
    os.replace(temporary, path)
    with contextlib.suppress(OSError):
        folder = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)


def _discard(temporary: str, path: Path, error: BaseException) -> NoReturn:
    """Remove the temporary file of a failed atomic write and raise ``error`` again (an
    OSError as an :class:`OutputError` naming ``path``; a KeyboardInterrupt as it is)."""
    _remove(temporary)
    if isinstance(error, OSError) and not isinstance(error, OutputError):
        raise OutputError(f"cannot write {path}: {_reason(error)}") from None
    raise error


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; on success it is flushed, synced
    and renamed to ``path`` (replacing a file or symlink there, never following it); on
    failure it is removed and ``path`` is left as it was. Write errors (a full disk
    included: flush and sync report it) are :class:`OutputError` naming ``path``."""
    path = Path(path)
    if not set(mode) <= set("wbt"):
        raise ParameterError(f"atomic_open writes a new file: mode 'w' or 'wb', got {mode!r}")
    # an interrupt (Ctrl-C, SIGTERM: a KeyboardInterrupt) is held back from the moment the
    # temporary file is made until the code that removes it is in place
    held = _hold_signals()
    try:
        handle, temporary = _temporary(path)
    except BaseException:
        _release_signals(held)
        raise
    try:
        _release_signals(held)
        try:
            stream = os.fdopen(handle, mode, **kwargs)
        except BaseException:
            os.close(handle)
            raise
        with stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        _commit(temporary, path)
    except BaseException as error:
        _discard(temporary, path, error)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """As :func:`atomic_open`, for a writer that takes a file name (a library's
    ``save(path)``): the path of a new temporary file beside ``path``, for the writer to
    overwrite; on success it is synced and renamed to ``path``, on failure removed."""
    path = Path(path)
    held = _hold_signals()  # as atomic_open
    try:
        handle, temporary = _temporary(path)
        os.close(handle)
    except BaseException:
        _release_signals(held)
        raise
    try:
        _release_signals(held)
        yield Path(temporary)
        handle = os.open(temporary, os.O_RDONLY)
        try:
            os.fsync(handle)
        finally:
            os.close(handle)
        _commit(temporary, path)
    except BaseException as error:
        _discard(temporary, path, error)


def write_atomic(path: str | os.PathLike, content: str | bytes) -> Path:
    """Write ``content`` (text as UTF-8) to ``path`` atomically (:func:`atomic_open`)."""
    mode = "wb" if isinstance(content, bytes) else "w"
    kwargs = {} if isinstance(content, bytes) else {"encoding": "utf-8"}
    with atomic_open(path, mode, **kwargs) as stream:
        stream.write(content)
    return Path(path)


def write_rows(
    path: str | os.PathLike, header: Sequence[str], rows: Iterable[Iterable[str | SupportsFloat]]
) -> Path:
    """Write a CSV file to ``path`` atomically (:func:`atomic_open`): the ``header`` row, then
    ``rows``; a text cell is written as it is, any other cell is a number written as
    ``repr(float(cell))`` (the shortest text that reads back as the same float)."""
    with atomic_open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(
            [cell if isinstance(cell, str) else repr(float(cell)) for cell in row] for row in rows
        )
    return Path(path)


class Batch:
    """Several results written one by one, each whatever became of the ones before:
    :meth:`save` keeps a failure and goes on, :meth:`check` then raises one
    :class:`OutputError` naming the first failure and how many there were."""

    def __init__(self) -> None:
        self.written: list[Path] = []
        self.failed: list[str] = []

    def save(
        self,
        path: str | os.PathLike | Iterable[str | os.PathLike],
        write: Callable,
        what: str | None = None,
    ):
        """Call ``write()``, which writes ``path`` (or the paths given); returns what it
        returns, or None when it failed with a :class:`RobinError` (an
        :class:`OutputError` included), which is kept, named by ``what`` (default: the
        paths) unless it names the path itself."""
        paths = [Path(path)] if isinstance(path, str | os.PathLike) else list(map(Path, path))
        try:
            result = write()
        except RobinError as error:
            shown = what or ", ".join(map(str, paths))
            message = str(error) if isinstance(error, OutputError) else f"{shown}: {error}"
            self.failed.append(message)
            return None
        self.written += paths
        return result

    def check(self) -> None:
        """An :class:`OutputError` if a :meth:`save` failed."""
        if self.failed:
            more = len(self.failed) - 1
            tail = f" (and {more} more result{'s' if more > 1 else ''} not written)" if more else ""
            raise OutputError(self.failed[0] + tail)


# -- the programs' command lines ------------------------------------------------------------
_CONTROL = re.compile(r"[\x00-\x09\x0b-\x1f\x7f]")


def printable(text: str) -> str:
    """``text`` on one line for a terminal or a plot title: line breaks become spaces,
    other control characters (a NUL in a name) are shown escaped (``\\x00``)."""
    return " ".join(_CONTROL.sub(lambda m: repr(m[0])[1:-1], str(text)).splitlines())


def error_line(error: BaseException) -> str:
    """The message of ``error`` on one line (:func:`printable`); an OSError as
    ``file: reason``."""
    if isinstance(error, OSError) and not isinstance(error, RobinError) and error.strerror:
        text = f"{error.filename}: {error.strerror}" if error.filename else error.strerror
    else:
        text = str(error) or type(error).__name__
    return printable(text)


def fail(prog: str, error: BaseException | str) -> NoReturn:
    """Print ``prog: error: <message>`` (one line) on stderr and exit with status 2."""
    message = error if isinstance(error, str) else error_line(error)
    with contextlib.suppress(OSError):
        print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2)


@contextlib.contextmanager
def user_errors(prog: str) -> Iterator[None]:
    """Around a program's work: a :class:`RobinError` (bad input, a result that cannot be
    written) or an OSError (an input file that cannot be read) ends it with one line on
    stderr and exit status 2 (:func:`fail`); anything else, a bug, keeps its traceback."""
    try:
        yield
    except (RobinError, OSError) as error:
        fail(prog, error)


def folder_exists(path: str | os.PathLike, flag: str) -> bool:
    """Whether ``path``, given to the option ``flag`` as a folder, is one now (False: it
    does not exist yet, a program creates it); an :class:`OutputError` naming ``flag`` when
    it is something else or cannot be looked up (a name too long, a NUL byte, a part of the
    path that is a file, no permission)."""
    shown = repr(str(path))
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return False
    except NotADirectoryError as error:
        raise OutputError(
            f"{flag} {shown}: {_reason(error)} (a part of the path is a file, not a folder)"
        ) from None
    except (OSError, ValueError) as error:  # ValueError: a NUL byte
        raise OutputError(f"{flag} {shown}: {_reason(error)}") from None
    if not stat.S_ISDIR(info.st_mode):
        raise OutputError(f"{flag} {shown} exists and is not a folder")
    return True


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


def interrupted(prog: str, kept: str) -> int:
    """Print ``prog: interrupted: <kept>`` (one line, what was kept) on stderr; returns
    :data:`INTERRUPTED`, the exit status."""
    interrupt_taken()
    with contextlib.suppress(OSError):
        print(f"{prog}: interrupted: {printable(kept)}", file=sys.stderr, flush=True)
    return INTERRUPTED


class ProgramParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``prog: error: <message>`` with exit
    status 2 (``--help`` shows the usage)."""

    def error(self, message: str) -> NoReturn:
        fail(self.prog, printable(message))


def number_flag(
    within: Range, *, above: float | None = None, what: str = "a number"
) -> Callable[[str], float]:
    """An argparse ``type``: the text as a float in ``within`` (and > ``above`` when given),
    checked with :func:`robin_pin.checks.real`; an error names the text given and the
    range."""
    lower = f"({above:g}" if above is not None else f"[{within.lower:g}"
    shown = f"{lower}, {within.upper:g}] {within.unit}".rstrip()

    def parse(text: str) -> float:
        try:
            value: float | None = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None
        try:
            value = real("value", value, within=within)
        except ParameterError:
            value = None
        if value is None or (above is not None and value <= above):
            raise argparse.ArgumentTypeError(f"must be in {shown}, got {text!r}")
        return value

    parse.__name__ = what  # argparse names the type in some messages
    return parse
