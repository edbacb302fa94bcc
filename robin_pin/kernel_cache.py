"""Keeps numba's on-disk cache of the compiled kernels in step with the sources.

numba (``cache=True``) invalidates a cached function only when its own file changes, not
when a function it calls in another module does (a known numba limitation): after an edit
of ``solver.py``, the kernel in ``jog.py`` that calls it would run the old code. Here the
cache files next to the sources are dropped whenever any source of the package differs from
the one they were compiled from. This matters only for a checkout being edited (an
installed package never changes); it runs once at import and costs about a millisecond.
Caches elsewhere (``NUMBA_CACHE_DIR``) are not touched: clear them after editing a kernel.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
CACHE = PACKAGE / "__pycache__"
STAMP = CACHE / "robin_pin-kernels.sha256"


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
