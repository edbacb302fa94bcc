"""Result files: file-safe names (:func:`safe_name`, :func:`unique_names`), the output
paths checked before a run (:func:`check_targets`, :func:`check_folder`,
:func:`folder_exists`), atomic writes (:func:`atomic_open`, :func:`atomic_path`,
:func:`write_atomic`, :func:`write_rows` for CSV) and several results written one by one
(:class:`Batch`)."""

from __future__ import annotations

import contextlib
import csv
import os
import re
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, NoReturn, SupportsFloat

from robin_pin.exceptions import OutputError, ParameterError, RobinError
from robin_pin.output.signals import hold_signals, release_signals, signals_held

#: Longest file-name stem a result gets (file systems allow 255 bytes for the whole name).
MAX_STEM = 100
#: Longest file name when the file system does not say (NAME_MAX of Linux and macOS).
NAME_MAX = 255
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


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
        with signals_held(), tempfile.NamedTemporaryFile(dir=folder, prefix=".robin_pin-check-"):
            pass
    except (OSError, ValueError) as error:
        if isinstance(error, OutputError):
            raise
        raise OutputError(f"cannot write to {folder}: {_reason(error)}") from None
    return folder


def _remove(temporary: str) -> None:
    with signals_held():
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
    held = hold_signals()
    try:
        handle, temporary = _temporary(path)
    except BaseException:
        release_signals(held)
        raise
    try:
        release_signals(held)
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
    held = hold_signals()  # as atomic_open
    try:
        handle, temporary = _temporary(path)
        os.close(handle)
    except BaseException:
        release_signals(held)
        raise
    try:
        release_signals(held)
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
