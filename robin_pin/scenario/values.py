"""Checking one value of a scenario file: its type, finiteness and range, a table's keys
(none unknown, the required ones there), a 3-vector; every failure a :class:`ScenarioError`
naming the file and the key. The weld scenarios (:mod:`robin_pin.weld.files`) check theirs
the same way."""

from __future__ import annotations

import math
import reprlib
from collections.abc import Iterator
from typing import Any

from robin_pin.checks import Range
from robin_pin.exceptions import ScenarioError


def located(source: str, key: str) -> str:
    """``key`` of file ``source``, as an error message names it."""
    return f"{source}: {key}"


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 3, 8, 8
_SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 80, 80, 40


def show(value: Any) -> str:
    """``repr(value)`` cut short for a message (deep nesting, long strings, 400-digit ints)."""
    return _SHORT.repr(value)


def typed(
    source: str,
    key: str,
    value: Any,
    kind: type | tuple[type, ...],
    element: type | None = float,
    within: Range | None = None,
    *,
    zero: bool = False,
    check_range: bool = True,
) -> Any:
    """``value`` of ``key`` in file ``source`` checked to be of ``kind`` (an int is a float;
    a bool is not), finite if a float, a list's items of ``element`` (unchecked if None);
    a float (or each float item) in ``within`` when given (also exactly 0 with ``zero``;
    with ``check_range=False`` the range only names what an int too large for a float
    misses, and the caller checks it)."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        try:
            value = float(value)
        except OverflowError:  # an int of 400 digits
            limits = f"its range {within}" if within is not None else "the range of a float"
            raise ScenarioError(
                f"{located(source, key)} = {show(value)} is outside {limits}"
            ) from None
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise ScenarioError(f"{located(source, key)} must be {names}, got {show(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{located(source, key)} must be finite, got {value!r}")
    if (
        isinstance(value, float)
        and within is not None
        and check_range
        and not (zero and value == 0.0)
        and not within.lower <= value <= within.upper
    ):
        also = " (or 0)" if zero else ""
        raise ScenarioError(
            f"{located(source, key)} = {value!r} is outside its range {within}{also}"
        )
    if isinstance(value, list) and element is not None:
        return [
            typed(source, f"{key}[{i}]", v, element, None, within, zero=zero,
                  check_range=check_range)
            for i, v in enumerate(value)
        ]  # fmt: skip
    return value


def as_table(source: str, key: str, value: Any) -> dict[str, Any]:
    """``value`` of ``key``, checked to be a table."""
    if not isinstance(value, dict):
        raise ScenarioError(f"{located(source, key)} must be a table, got {show(value)}")
    return value


def array_of_tables(
    source: str, name: str, raw: Any, limit: int, counted: str, non_empty: bool = False
) -> Iterator[tuple[int, str, dict[str, Any]]]:
    """(index, key, table) of each table of the ``[[name]]`` array ``raw``, checked one by
    one as they are taken: at most ``limit`` of them (``counted``: what the count is of, in
    the message), at least one when ``non_empty``."""
    if not isinstance(raw, list) or (non_empty and not raw):
        what = "a non-empty array" if non_empty else "an array"
        raise ScenarioError(f"{source}: {name} must be {what} of tables ([[{name}]])")
    if len(raw) > limit:
        raise ScenarioError(f"{source}: {len(raw)} {counted}; at most {limit}")
    for i, item in enumerate(raw):
        key = f"{name}[{i}]"
        yield i, key, as_table(source, key, item)


def no_unknown(source: str, key: str, table: dict, allowed) -> None:
    """Every key of ``table`` (the table ``key``) is one of ``allowed``."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ScenarioError(
            f"{located(source, key)}: unknown key {show(unknown[0])}; valid: {', '.join(allowed)}"
        )


def required_key(source: str, key: str, table: dict, name: str) -> Any:
    """The value of ``name`` in ``table`` (the table ``key``), which must have it."""
    if name not in table:
        raise ScenarioError(f"{located(source, key)}: missing key {name!r}")
    return table[name]


def vector3(
    source: str, key: str, value: Any, within: Range | None = None, check_range: bool = True
) -> list[float]:
    """3 finite floats of ``key`` (each in ``within`` when given)."""
    if isinstance(value, list) and len(value) != 3:
        raise ScenarioError(f"{located(source, key)} must have 3 values, got {len(value)}")
    return typed(source, key, value, list, within=within, check_range=check_range)
