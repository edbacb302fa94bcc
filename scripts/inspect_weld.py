"""Weld inspection, also ``robin-pin weld``: the program is robin_pin.programs.weld
(options: ``python scripts/inspect_weld.py --help``)."""

import sys

from robin_pin.programs.weld import main

if __name__ == "__main__":
    sys.exit(main())
