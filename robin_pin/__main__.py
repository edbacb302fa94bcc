"""Command line: ``python -m robin_pin urdf [--variant V] [--L1 0.3 ...]`` prints the URDF;
``srdf`` the SRDF; ``ranges`` the accepted ranges of the settings (``docs/ranges.md``);
``kernels`` drops numba's cached kernels when the sources changed (after an edit)."""

from __future__ import annotations

import argparse
import sys

from robin_pin.checks import ranges_table
from robin_pin.description import LENGTHS, LIMITS, VARIANTS, srdf_string, urdf_string
from robin_pin.exceptions import RobinError
from robin_pin.kernel_cache import drop_stale_kernels


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m robin_pin", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (("urdf", "print the expanded URDF"), ("srdf", "print the SRDF")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("--variant", default="full", choices=VARIANTS)
        sub.add_argument("--cells", type=int, help="number of 2-DoF snake cells (default 3)")
        for param in ("pipe_radius", *LENGTHS, *LIMITS):
            sub.add_argument(f"--{param}", type=float, metavar="VALUE")
    commands.add_parser("ranges", help="print the accepted ranges of the settings (Markdown)")
    commands.add_parser("kernels", help="drop the cached kernels if the sources changed")
    args = parser.parse_args(argv)
    if args.command == "ranges":
        print(ranges_table())
        return 0
    if args.command == "kernels":
        print("dropped stale kernels" if drop_stale_kernels() else "kernels up to date")
        return 0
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
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:  # e.g. piped into head: the reader left, nothing to report
        sys.stdout = None
        sys.exit(0)
