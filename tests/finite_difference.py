"""The one finite-difference helper of the test suite (central differences)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def numerical_jacobian(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, step: float = 1e-6
) -> np.ndarray:
    """d f / d x by central differences, shape ``f(x).shape + x.shape``."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    out = np.zeros((*f0.shape, x.size))
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx.flat[i] = step
        out[..., i] = (np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * step)
    return out.reshape(*f0.shape, *x.shape)
