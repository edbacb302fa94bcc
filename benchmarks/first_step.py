"""Start-up cost of robin_pin (issue 13): a fresh process's first step, and the peak
resident memory of the headless JOG demo.

Usage::

    python benchmarks/first_step.py [--repeats 5]

First ``scripts/jog_demo.py --no-viewer --script`` runs once as a child and its peak resident
set size (``ru_maxrss`` of the children, before any other child ran) is printed. Then each
repeat runs a new Python process that imports robin_pin, loads the robot, builds the
seed scenario's controller (3D safety layer on) and makes one step, and reports the time of
each phase; the medians are printed. Nothing is asserted: this is a measurement.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import time, json
t0 = time.perf_counter()
import numpy as np
import robin_pin
from robin_pin.scenario import load_scenario
t1 = time.perf_counter()
scenario = load_scenario("seed")
robot = scenario.load_robot()
t2 = time.perf_counter()
controller = scenario.controller(robot)
q = scenario.start_configuration(robot, controller)  # the SRDF home, checked in 3D
t3 = time.perf_counter()
step = controller.step(q, np.asarray(scenario.script[0].xdot, float), scenario.dt)
t4 = time.perf_counter()
assert np.isfinite(step.q).all()
phases = {"import": t1 - t0, "load": t2 - t1, "controller": t3 - t2, "first step": t4 - t3,
          "total": t4 - t0}
print(json.dumps(phases))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    demo = [sys.executable, str(ROOT / "scripts" / "jog_demo.py"), "--no-viewer", "--script"]
    subprocess.run(demo, capture_output=True, check=True, cwd=ROOT)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # KiB -> MiB
    print(f"peak resident memory of the headless JOG demo: {peak:.0f} MiB")
    runs = []
    for _ in range(args.repeats):
        out = subprocess.run(
            [sys.executable, "-c", CHILD], capture_output=True, text=True, check=True, cwd=ROOT
        )
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(f"fresh process, median of {args.repeats} [ms] (import to first step):")
    for phase in runs[0]:
        values = [1e3 * run[phase] for run in runs]
        print(f"  {phase:<11} {statistics.median(values):8.2f}  (min {min(values):.2f})")


if __name__ == "__main__":
    main()
