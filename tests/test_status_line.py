"""The status line of the JOG at every terminal width: whole fields dropped by priority,
never a cut number, no ``nan``, the line never wider than the terminal; at 80 columns the
operator's fields (jog=, ns=, v=) and the probe's coordinates stay."""

from __future__ import annotations

import fcntl
import io
import math
import os
import random
import struct
import termios

import numpy as np
import pytest

import robin_pin
from robin_pin.jog import GuardReport
from robin_pin.keyboard import (
    MODES,
    SPEEDS,
    JogSession,
    Keyboard,
    ScriptPlayer,
    Status,
    help_text,
    parse_status,
)
from robin_pin.safety_report import GroupClearance, SafetyReport
from robin_pin.ui.status import FIELDS, PLACEHOLDER, PRIORITY
from robin_pin.ui.terminal import _Screen

#: The keys parse_status gives for each field of the line.
KEYS = {
    "mode": ("mode",),
    "l": ("l",),
    "z": ("z",),
    "h": ("h",),
    "alpha": ("alpha",),
    "clr": ("clr",),
    "smin": ("smin",),
    "3d": ("d3", "closest"),
    "safety": ("safety", "reason"),
    "lim": ("lim",),
    "jog": ("jog",),
    "ns": ("ns",),
    "v": ("v",),
}
#: The decimals each number is shown with: the largest rounding error, a little over half
#: a unit of the last digit.
ROUNDING = {"l": 5.01e-5, "z": 5.01e-5, "h": 5.01e-5, "alpha": 5.01e-5, "clr": 5.01e-4}
ROUNDING |= {"smin": 5.01e-5, "d3": 5.01e-5}
PAIRS = ("ee - pipe", "cell_11 - inlet_0", "actuator_12 - rail_ring", "p - q")


def _value(rng: random.Random) -> float:
    """A number as a status may hold one: small, large, negative, nan or infinite."""
    kind = rng.random()
    if kind < 0.1:
        return math.nan
    if kind < 0.15:
        return rng.choice([math.inf, -math.inf])
    return rng.choice([1.0, 1e-3, 1e3, 1e6]) * rng.uniform(-1.0, 1.0)


def random_status(rng: random.Random) -> Status:
    """A status with random values, limits, axes, reports (a seeded generator)."""
    guard = safety = None
    if rng.random() < 0.3:
        guard = GuardReport(rng.choice([0.0, 0.5, 1.0]), _value(rng), rng.choice(PAIRS))
    elif rng.random() < 0.7:
        scale = rng.choice([0.0, 0.3, 1.0, 1.0])
        pair = rng.choice(PAIRS)
        reason = f"{pair} {rng.uniform(0, 20):.1f} mm" if scale < 1.0 else ""
        clearance = GroupClearance(*(rng.uniform(-0.01, 0.1) for _ in range(4)))
        safety = SafetyReport(scale, scale == 0.0, reason, pair, _value(rng), clearance)
    axes = [f"{rng.choice('+-')}{a}" for a in ("l", "z", "h", "alpha") if rng.random() < 0.4]
    limits = [x for x in ("v", "acc", "damp", "guard", "halt", "j3", "j12") if rng.random() < 0.2]
    return Status(
        mode=rng.choice(["dev", "alt", "conv", "x" * rng.randint(1, 12)]),
        coordinates=(_value(rng), _value(rng), _value(rng), _value(rng)),
        clearance=_value(rng),
        sigma_min=math.nan if rng.random() < 0.3 else abs(_value(rng)),
        limits=tuple(limits),
        jog="".join(axes) or "-",
        null_space=rng.choice([None, True, False]),
        speed=rng.choice([*SPEEDS, 0.125, 10.0]),
        guard=guard,
        safety=safety,
    )


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)


def _shown(fields: dict) -> list[str]:
    """The names of the fields that ``fields`` (parsed from a line) hold."""
    return [name for name in FIELDS if any(key in fields for key in KEYS[name])]


def _expected(status: Status) -> dict[str, object]:
    """What the whole line must read back as, from the status's own values."""
    l, z, h, alpha = status.coordinates
    out: dict[str, object] = {"mode": status.mode, "l": l, "z": z, "h": h, "alpha": alpha}
    out |= {"clr": status.clearance, "smin": status.sigma_min}
    if status.guard is not None:
        out |= {"d3": status.guard.clearance, "closest": status.guard.closest.replace(" ", "")}
    elif status.safety is not None:
        out |= {"d3": status.safety.distance, "closest": status.safety.closest.replace(" ", "")}
        if status.safety.slowed:
            out["safety"] = "halt" if status.safety.halted else "slow"
    out |= {"lim": ",".join(status.limits) or "-", "jog": status.jog, "v": status.speed}
    out["ns"] = {None: "-", True: "on", False: "off"}[status.null_space]
    return out


def test_whole_line_reads_back_the_status_values():
    rng = random.Random(1214)
    for _ in range(2000):
        status = random_status(rng)
        line = status.line()
        assert "nan" not in line, line
        fields = parse_status(line)
        assert fields is not None, line
        for key, value in _expected(status).items():
            got = fields[key]
            if key in ROUNDING and not math.isnan(value):
                assert math.isclose(got, value, rel_tol=1e-12, abs_tol=ROUNDING[key]), (key, line)
            elif key in ROUNDING:
                assert math.isnan(got) and f"={PLACEHOLDER}" in line, (key, line)
            else:
                assert got == value, (key, got, value, line)
        assert line == " ".join(status.fields()[name] for name in _shown(fields))


@pytest.mark.parametrize("seed", range(4))
def test_narrow_lines_drop_whole_fields_by_priority(seed):
    """At every width from 20 to 200: the line fits, every field it shows is the whole
    line's field (no number cut), the fields shown are the first of PRIORITY that fit
    (one more would not), in the line's order."""
    rng = random.Random(seed)
    for _ in range(60):
        status = random_status(rng)
        texts = status.fields()
        whole = parse_status(status.line())
        present = [name for name in PRIORITY if name in texts]
        for width in range(20, 201):
            line = status.line(width)
            assert len(line) <= width and "nan" not in line, (width, line)
            fields = parse_status(line)
            assert fields is not None, (width, line)
            shown = _shown(fields)
            assert line.split(" ") == [texts[name] for name in shown], (width, line)
            for key, value in fields.items():
                assert _same(value, whole[key]), (key, value, whole[key], line)
            k = len(shown)
            assert set(shown) == set(present[:k]), (width, shown, present)
            if k < len(present):
                assert len(line) + 1 + len(texts[present[k]]) > width, (width, line)
            else:
                assert line == status.line()


def test_widths_where_nothing_or_only_the_mode_fits():
    status = Status("dev", (0.1, 0.2, 0.03, 0.4), 0.05, 0.3, (), "-", True, 1.0)
    for width in (-5, 0, 1, 4):
        assert status.line(width) == ""
    assert status.line(5) == status.line(10) == "[dev]"
    assert status.line(11) == "[dev] jog=-"
    assert parse_status(status.line(5)) == {"mode": "dev"}
    for width in ("40", 40.5, True, None.__class__):
        with pytest.raises(robin_pin.ParameterError, match="width"):
            status.line(width)


def test_help_text_and_prose_are_not_status_lines():
    for mode in MODES:
        assert parse_status(help_text(mode)) is None, mode
    assert parse_status("see [1] and [dev] mode for more") is None


@pytest.fixture(scope="module")
def seed():
    scenario = robin_pin.load_scenario("seed")
    return scenario, scenario.load_robot()


def test_the_first_status_line_has_no_nan(seed):
    for status in (JogSession(*seed).status(Keyboard(), 0.0), ScriptPlayer(*seed).status()):
        line = status.line()
        assert "nan" not in line and f"smin={PLACEHOLDER}" in line, line
        assert math.isnan(parse_status(line)["smin"])


def test_80_columns_keep_the_operator_fields_and_the_coordinates(seed, monkeypatch):
    """A seeded random keyboard JOG of the seed scenario: at 80 columns the keyboard's line
    (79 characters) shows the mode, jog, lim, v, ns and l, z, h (alpha where the jogged
    axes leave room); the script's, after its time, the same but h."""
    rng = np.random.default_rng(1415)
    session = JogSession(*seed)
    keyboard = Keyboard()
    monkeypatch.setenv("COLUMNS", "80")
    screen = _Screen(io.StringIO())
    t, alphas = 0.0, 0
    keys = "dawsrfqe+-"
    for _ in range(60):
        keyboard.press(str(rng.choice(list(keys))), t)
        for _ in range(10):
            session.step(keyboard.command(t))
            t += session.dt
        status = session.status(keyboard, t)
        line = status.line(79)
        fields = parse_status(line)
        assert {"mode", "jog", "lim", "v", "ns", "l", "z", "h"} <= set(fields), line
        alphas += "alpha" in fields
        screen.status(status)
        assert screen.last == line
        screen.status(status, f"t={t:6.2f} s ")
        assert len(screen.last) <= 79 and screen.last.startswith("t=")
        fields = parse_status(screen.last)
        assert {"mode", "jog", "lim", "v", "ns", "l", "z"} <= set(fields), screen.last
    assert alphas > 30  # most of the time: one or two axes jogged, a short speed factor


def test_screen_fits_every_width_keeping_the_time_while_the_mode_fits(monkeypatch):
    rng = random.Random(7)
    for _ in range(50):
        status = random_status(rng)
        prefix = f"t={rng.uniform(0, 100):6.2f} s "
        for columns in range(1, 201):
            monkeypatch.setenv("COLUMNS", str(columns))
            screen = _Screen(io.StringIO())
            screen.status(status, prefix)
            shown = screen.last
            assert len(shown) <= columns - 1, (columns, shown)
            mode = len(status.mode) + 2
            if columns - 1 >= len(prefix) + mode:
                assert shown == prefix + status.line(columns - 1 - len(prefix))
            else:  # no room for the time and the mode: the status alone
                assert shown == status.line(max(columns - 1, 0))
            assert screen.out.getvalue().endswith("\r" + shown + "\x1b[K")


def _set_size(fd: int, rows: int, columns: int) -> None:
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))


def test_screen_columns_of_a_terminal_and_of_one_that_reports_no_size(monkeypatch):
    master, slave = os.openpty()
    try:
        out = os.fdopen(slave, "w", closefd=False)
        _set_size(slave, 24, 57)
        monkeypatch.setenv("COLUMNS", "91")
        assert _Screen(out).columns() == 57  # the terminal's own width first
        _set_size(slave, 0, 0)  # a terminal without a size (some CI ptys)
        assert _Screen(out).columns() == 91
    finally:
        os.close(master)
        os.close(slave)
