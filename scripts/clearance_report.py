"""The 3D clearance report, also ``robin-pin clearance``: the program is
robin_pin.programs.clearance (options: ``python scripts/clearance_report.py --help``)."""

import sys

from robin_pin.programs.clearance import main

if __name__ == "__main__":
    sys.exit(main())
