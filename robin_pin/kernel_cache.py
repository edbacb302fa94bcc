"""The compiled kernels' decorator, and a tool that keeps numba's on-disk cache of them in
step with the sources.

:func:`kernel` is ``numba.njit(cache=True)`` where numba finds a writable cache (next to
the sources, in ``NUMBA_CACHE_DIR`` or the user's cache folder), and plain ``numba.njit``
where it finds none (a read-only install without a writable HOME): the kernels are then
compiled in each process instead of failing at import.

numba invalidates a cached function only when its own file changes, not when a function it
calls in another module does (a known numba limitation): after an edit of ``solver.py``, the
kernel in ``jog.py`` that calls it would run the old code. :func:`drop_stale_kernels` drops
the cache files next to the sources when any source of the package differs from the one
they were compiled from. Importing robin_pin never calls it (import writes and deletes
nothing); the test suite does at its start (``tests/conftest.py``), and so does ``python -m
robin_pin kernels`` after an edit. An installed package never changes. Caches elsewhere
(``NUMBA_CACHE_DIR``) are not touched: clear them after editing a kernel.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path

from numba import njit

PACKAGE = Path(__file__).resolve().parent
CACHE = PACKAGE / "__pycache__"
STAMP = CACHE / "robin_pin-kernels.sha256"


def kernel(function: Callable) -> Callable:
    """``function`` compiled by numba (nopython), cached on disk where numba can."""
    try:
        return njit(cache=True)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return njit(function)


def sources_digest() -> str:
    """SHA-256 of the package's Python sources, in name order."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def drop_stale_kernels() -> bool:
    """Delete the cached kernels (``*.nbi``, ``*.nbc`` in ``__pycache__``) when they were
    compiled from other sources; True when some were. Quiet where the cache is not
    writable (numba then caches elsewhere, for an installed package)."""
    digest = sources_digest()
    try:
        if STAMP.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        CACHE.mkdir(exist_ok=True)
        dropped = False
        for path in [*CACHE.glob("*.nbi"), *CACHE.glob("*.nbc")]:
            path.unlink(missing_ok=True)
            dropped = True
        partial = STAMP.with_suffix(f".{os.getpid()}")
        partial.write_text(digest)
        partial.replace(STAMP)
    except OSError:
        return False
    return dropped
