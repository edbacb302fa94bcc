"""Checks of scalar parameters shared by the modules (one message style everywhere)."""

from __future__ import annotations

import math
import numbers

from robin_pin.exceptions import ParameterError


def real(name: str, value: object, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float (> 0 with ``positive``, >= 0 with ``non_negative``), or a
    ParameterError naming ``name`` and the value."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    bound = " and > 0" if positive else (" and >= 0" if non_negative else "")
    if not math.isfinite(value) or (positive and value <= 0.0) or (non_negative and value < 0.0):
        raise ParameterError(f"{name} must be finite{bound}, got {value!r}")
    return value
