"""The 3D truth behind the developed view: exact clearances (coal) along a scenario's run.

    python scripts/clearance_report.py --scenario seed [--out DIR]
    robin-pin clearance --scenario seed [--out DIR]

Runs the scenario's JOG script (robin_pin.runs.run_scenario), computes the exact 3D
distances between the robot's collision geometry and the pipe and every branch inlet
(robin_pin.clearance) at every instant, and prints them next to what the developed-view
objective believed (its point and link clearances to the obstacle circles), per inlet, with
the closest link. With --out, writes trajectory.csv, clearance.csv and report.txt there
(checked writable before the run, written atomically, earlier ones overwritten only with
--force). A user error is one line on stderr and exit status 2. Ctrl-C (or SIGTERM,
SIGHUP) keeps what was computed: trajectory.csv of the run so far, clearance.csv once the
3D distances are done; one line says what was kept, exit status 130.

The report itself, its computation and text, is :mod:`robin_pin.clearance.report`; this
module is the program: its options, the files it writes and its interrupts.
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

from robin_pin.checks import LENGTH
from robin_pin.clearance import ClearanceTrace
from robin_pin.clearance.report import PIPE_MARGIN, Progress, Report, build_report, format_report
from robin_pin.exceptions import RobinError
from robin_pin.output import (
    ProgramParser,
    check_targets,
    ending_signals,
    error_line,
    fail,
    folder_exists,
    interrupt_taken,
    interrupted,
    number_flag,
    user_errors,
    write_atomic,
    write_rows,
)
from robin_pin.plant import DEFAULT_INLET_HEIGHT, DEFAULT_PIPE_LENGTH, PIPE_LENGTH
from robin_pin.runs import Run, jog_scenarios, load_jog_scenario, write_csv

PROG = "clearance_report.py"
#: The files --out receives.
OUT_FILES = ("trajectory.csv", "clearance.csv", "report.txt")
#: --inlet-height: the branch pipes' height above the surface, a length (1 mm to 10 m).
INLET_HEIGHT = LENGTH


def write_outputs(report: Report, folder: Path, text: str) -> list[Path]:
    """trajectory.csv, clearance.csv and report.txt in ``folder``, each written whatever
    became of the others; returns them, or an OutputError afterwards naming what could not
    be written."""
    progress = Progress(report.run, report.trace, text)
    save_progress(progress, folder)
    progress.batch.check()
    return progress.batch.written


def save_progress(progress: Progress, folder: Path) -> None:
    """Write into ``folder`` each result ``progress`` holds and has not saved or tried yet:
    trajectory.csv (the run), clearance.csv (the run and its 3D trace), report.txt (the
    text); a failure is kept in ``progress.batch``."""
    trajectory, clearance, report_txt = (folder / name for name in OUT_FILES)
    run, trace, text = progress.run, progress.trace, progress.text
    # each write is called only when it is ready (its results are not None)
    jobs = (
        (trajectory, run is not None, lambda: write_csv(cast(Run, run), trajectory)),
        (
            clearance,
            trace is not None,
            lambda: _write_clearance(cast(Run, run), cast(ClearanceTrace, trace), clearance),
        ),
        (report_txt, text is not None, lambda: write_atomic(report_txt, cast(str, text) + "\n")),
    )
    for path, ready, write in jobs:
        if ready and path not in progress.tried:
            progress.tried.add(path)
            progress.batch.save(path, write)


def _write_clearance(run: Run, trace: ClearanceTrace, path: Path) -> None:
    header = [
        "time",
        "dv_point_clearance",
        "dv_link_clearance",
        "clearance_3d",
        "inlet_clearance_3d",
        "closest_link",
        "closest_object",
        *(f"clearance_3d_{name}" for name in trace.obstacles),
    ]
    rows = (
        [
            time_s,
            run.point_clearance[t],
            run.link_clearance[t],
            trace.distance[t],
            trace.inlet_distance[t],
            trace.link[t],
            trace.obstacle[t],
            *trace.per_obstacle[t],
        ]
        for t, time_s in enumerate(run.times)
    )
    write_rows(path, header, rows)


def _parser(prog: str) -> ProgramParser:
    parser = ProgramParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenario",
        required=True,
        help=f"shipped JOG scenario ({', '.join(jog_scenarios())}) or TOML file (weld "
        "scenarios, with [[welds]]: scripts/inspect_weld.py)",
    )
    parser.add_argument(
        "--out", type=Path, help="folder for trajectory.csv, clearance.csv, report.txt"
    )
    parser.add_argument("--force", action="store_true", help="overwrite earlier results in --out")
    parser.add_argument(
        "--null-space",
        choices=("on", "off"),
        default="on",
        help="run with the null-space objective (default on)",
    )
    parser.add_argument(
        "--inlet-height",
        type=number_flag(INLET_HEIGHT, what="a length in metres"),
        default=DEFAULT_INLET_HEIGHT,
        help=f"height of the branch pipes above the surface [m], in {INLET_HEIGHT} "
        f"(default {DEFAULT_INLET_HEIGHT})",
    )
    parser.add_argument(
        "--pipe-length",
        type=number_flag(PIPE_LENGTH, what="a length in metres"),
        default=DEFAULT_PIPE_LENGTH,
        help=f"length of the main pipe [m], centred on z = 0, in {PIPE_LENGTH} "
        f"(default {DEFAULT_PIPE_LENGTH}); it must cover every inlet's z +- its radius and "
        f"the robot's collision geometry over the run, {PIPE_MARGIN:g} m to spare at each "
        "end (checked with the start pose before the run, with the whole run after it)",
    )
    return parser


def main(argv: list[str] | None = None, *, prog: str = PROG) -> int:
    """The program (``prog``: its name in messages); a user error is one line on stderr and
    exit status 2 (a bug keeps its traceback); an interrupt keeps what was computed, exit
    status 130."""
    args = _parser(prog).parse_args(argv)
    progress = Progress()
    with ending_signals():  # Ctrl-C, SIGTERM, SIGHUP: a KeyboardInterrupt
        try:
            with user_errors(prog):
                try:
                    _main(args, progress)
                except (RobinError, OSError) as error:  # after the run: keep it first
                    kept = _keep(args, progress) if args.out is not None else ""
                    if kept:
                        fail(prog, f"{error_line(error)}; {kept}")
                    raise
        except KeyboardInterrupt:
            interrupt_taken()
            try:
                kept = _keep(args, progress)
            except KeyboardInterrupt:
                kept = "interrupted again while saving"
            return interrupted(prog, kept or "nothing computed yet to keep")
    return 0


def _main(args, progress: Progress) -> None:
    if args.out is not None:
        folder_exists(args.out, "--out")
    scenario = load_jog_scenario(args.scenario)
    if args.out is not None:  # every file of the run, checked before it starts
        check_targets([args.out / name for name in OUT_FILES], force=args.force)
    report = build_report(
        scenario,
        optimize=args.null_space == "on",
        inlet_height=args.inlet_height,
        pipe_length=args.pipe_length,
        progress=progress,
    )
    progress.text = format_report(report)
    print(progress.text)
    if args.out is not None:
        save_progress(progress, args.out)
        if progress.batch.written:
            print(f"\nwrote {', '.join(map(str, progress.batch.written))}")
        progress.batch.check()


def _keep(args, progress: Progress) -> str:
    """Save what ``progress`` holds and --out has not received yet; what was kept, in
    words ("" when nothing had been computed)."""
    run = progress.run
    if run is None:
        return ""
    if args.out is None:
        return "nothing written (no --out)"
    save_progress(progress, args.out)
    written = [str(path) for path in progress.batch.written]
    missing = [path.name for path in (args.out / name for name in OUT_FILES)]
    missing = [name for name in missing if args.out / name not in progress.batch.written]
    text = f"kept {', '.join(written)}" if written else "nothing written"
    if progress.trace is None:
        text += f" (the run to t = {run.times[-1]:.2f} s of {progress.duration:.2f} s)"
    if missing:
        text += f"; not written: {', '.join(missing)}"
    if progress.batch.failed:
        text += f"; {progress.batch.failed[0]}"
    return text
