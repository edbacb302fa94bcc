"""The JOG demo, also ``robin-pin jog``: the program is robin_pin.programs.jog
(options: ``python scripts/jog_demo.py --help``)."""

import sys

from robin_pin.programs.jog import main

if __name__ == "__main__":
    sys.exit(main())
