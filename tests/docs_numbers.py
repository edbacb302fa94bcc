"""Numbers quoted in the README and docs, read back for the tests that rerun them
(issue 14: deterministic numbers are checked to their stated precision)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = r"([-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?)"


def text(name: str) -> str:
    """The file ``name`` (relative to the checkout) as text."""
    return (ROOT / name).read_text(encoding="utf-8")


def code_block_after(name: str, marker: str) -> str:
    """The first fenced code block after the line containing ``marker`` in ``name``."""
    source = text(name)
    start = source.index(marker)
    block = re.search(r"```\n(.*?)```", source[start:], flags=re.S)
    assert block is not None, f"{name}: no code block after {marker!r}"
    return block.group(1)


def quoted(name: str, pattern: str) -> list[str]:
    """The numbers the regular expression ``pattern`` captures in ``name`` (``{n}`` marks
    each number); one match required."""
    found = re.findall(pattern.replace("{n}", NUMBER), text(name))
    assert len(found) == 1, f"{name}: {pattern!r} matched {len(found)} times"
    return list(found[0]) if isinstance(found[0], tuple) else [found[0]]


def agrees(written: str, value: float) -> bool:
    """``written`` is ``value`` to its precision: within half a unit of its last digit."""
    mantissa, _, exponent = written.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    unit = 10.0 ** (-decimals + (int(exponent) if exponent else 0))
    return abs(float(written) - value) <= 0.5 * unit * (1 + 1e-9)
