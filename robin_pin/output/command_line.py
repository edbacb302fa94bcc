"""What the programs' command lines share: a user error is one line ``program: error:
<message>`` on stderr and exit status 2 (:class:`ProgramParser`, :func:`user_errors`,
:func:`fail`, :func:`number_flag`), an interrupt one line saying what was kept and exit
status :data:`INTERRUPTED` (:func:`interrupted`)."""

from __future__ import annotations

import argparse
import contextlib
import re
import sys
from collections.abc import Callable, Iterator
from typing import NoReturn

from robin_pin.checks import Range, real
from robin_pin.exceptions import ParameterError, RobinError
from robin_pin.output.signals import interrupt_taken

#: Exit status of a program ended by Ctrl-C, SIGTERM or SIGHUP (128 + SIGINT, as shells give).
INTERRUPTED = 130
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
