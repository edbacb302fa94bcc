"""Writing results safely: file-safe names, paths checked before a run, atomic writes.

A program checks every output path when it starts (:func:`check_target`), so a run is never
lost to an unwritable folder at its end; every file is written to a temporary file in the
same folder and renamed over the target (:func:`write_atomic`), so a reader never sees half
a file, a symlink planted at the target is replaced, not followed, and an earlier result is
overwritten only with ``force``.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from robin_pin.exceptions import OutputError

#: Longest file-name stem a result gets (file systems allow 255 bytes for the whole name).
MAX_STEM = 100
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(name: str, fallback: str = "result") -> str:
    """``name`` as a file-name stem: runs of characters other than letters, digits, ``.``,
    ``_`` and ``-`` become ``_``, leading dots are dropped (no ``.``, ``..`` or hidden
    files), at most :data:`MAX_STEM` characters; ``fallback`` when nothing is left."""
    stem = _UNSAFE.sub("_", str(name)).lstrip(".")[:MAX_STEM]
    return stem if stem.strip("_") else fallback


def check_target(path: str | os.PathLike, *, force: bool = False) -> Path:
    """``path`` as a file that can be written now: its folder exists (created) and is
    writable, the path is not a directory, and it does not exist unless ``force``
    (an :class:`OutputError` naming the path otherwise)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path} is a directory, not a file to write")
    if (path.exists() or path.is_symlink()) and not force:
        raise OutputError(f"{path} exists: pass --force to overwrite it")
    check_folder(path.parent)
    return path


def check_folder(folder: str | os.PathLike) -> Path:
    """``folder`` created if needed and checked writable by writing a temporary file in it
    (an :class:`OutputError` naming it otherwise)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".robin_pin-check-"):
            pass
    except OSError as error:
        raise OutputError(f"cannot write to {folder}: {error.strerror or error}") from None
    return folder


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; on success it is flushed, synced
    and renamed to ``path`` (replacing a file or symlink there, never following it); on
    failure it is removed and ``path`` is left as it was. Write errors are
    :class:`OutputError` naming ``path``."""
    path = Path(path)
    try:
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except OSError as error:
        raise OutputError(f"cannot write {path}: {error.strerror or error}") from None
    try:
        with os.fdopen(handle, mode, **kwargs) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {error.strerror or error}") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_atomic(path: str | os.PathLike, content: str | bytes) -> Path:
    """Write ``content`` (text as UTF-8) to ``path`` atomically (:func:`atomic_open`)."""
    mode = "wb" if isinstance(content, bytes) else "w"
    kwargs = {} if isinstance(content, bytes) else {"encoding": "utf-8"}
    with atomic_open(path, mode, **kwargs) as stream:
        stream.write(content)
    return Path(path)
