"""Command line, ``robin-pin`` (or ``python -m robin_pin``):

- ``urdf [--variant V] [--L1 0.3 ...]`` prints the URDF, ``srdf`` the SRDF;
- ``jog``, ``weld``, ``clearance [options]`` run the programs (robin_pin.programs) that
  ``scripts/jog_demo.py``, ``scripts/inspect_weld.py`` and ``scripts/clearance_report.py``
  run, with the same options (``robin-pin jog --help``);
- ``ranges`` prints the accepted ranges of the settings (``docs/ranges.md``)."""

from __future__ import annotations

import argparse
import importlib
import sys

from robin_pin.checks import ranges_table
from robin_pin.exceptions import RobinError
from robin_pin.model import LENGTHS, LIMITS, VARIANTS, srdf_string, urdf_string

#: The programs: the subcommand (a module of robin_pin.programs) and its help.
PROGRAMS = {
    "jog": "the JOG demo: keyboard or scripted JOG (scripts/jog_demo.py)",
    "weld": "inspect the welds of a weld scenario (scripts/inspect_weld.py)",
    "clearance": "exact 3D clearances along a scenario's run (scripts/clearance_report.py)",
}


def main(argv: list[str] | None = None, prog: str = "robin-pin") -> int:
    """The command line ``prog``: exit status 0, or 2 for a user error; a program's own
    (``robin-pin jog --help``)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in PROGRAMS:  # its options, all of them, are the program's
        program = importlib.import_module(f"robin_pin.programs.{argv[0]}")
        return program.main(argv[1:], prog=f"{prog} {argv[0]}")
    parser = argparse.ArgumentParser(
        prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (("urdf", "print the expanded URDF"), ("srdf", "print the SRDF")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("--variant", default="full", choices=VARIANTS)
        sub.add_argument("--cells", type=int, help="number of 2-DoF snake cells (default 3)")
        for param in ("pipe_radius", *LENGTHS, *LIMITS):
            sub.add_argument(f"--{param}", type=float, metavar="VALUE")
    for name, help_text in PROGRAMS.items():  # listed here, run above
        commands.add_parser(name, help=help_text, add_help=False)
    commands.add_parser("ranges", help="print the accepted ranges of the settings (Markdown)")
    args = parser.parse_args(argv)
    try:
        if args.command == "ranges":
            print(ranges_table())
        else:
            params = {
                key: value
                for key, value in vars(args).items()
                if key not in ("command", "variant") and value is not None
            }
            expand = urdf_string if args.command == "urdf" else srdf_string
            try:
                sys.stdout.write(expand(args.variant, **params))
            except RobinError as error:
                parser.exit(2, f"{parser.prog}: error: {error}\n")
        sys.stdout.flush()  # here, not at exit: a reader gone is caught below
    except BrokenPipeError:  # e.g. piped into head: the reader left, nothing to report
        sys.stdout = None
    return 0


if __name__ == "__main__":
    sys.exit(main(prog="python -m robin_pin"))
