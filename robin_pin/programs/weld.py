"""Inspect the welds of a weld scenario: joint trajectory, report and developed-view plot.

    python scripts/inspect_weld.py --scenario welds --out DIR [--weld NAME] [--viewer]
    robin-pin weld --scenario welds --out DIR [--weld NAME] [--viewer]

``--scenario`` is a shipped scenario name or a TOML file with ``[[welds]]`` (format in
docs/weld-format.md). For every weld (or the one named by ``--weld``) DIR receives

- ``<weld>_trajectory.csv``: the joint trajectory, one row per control period (time [s],
  phase, joint positions [rad] and velocities [rad/s], planned and achieved probe pose);
- ``<weld>_report.json``: tracking error (max, RMS), clearances, joint-limit margins,
  times and the coverage of the weld (also printed);
- ``<weld>_developed_view.png`` / ``.svg`` (:mod:`robin_pin.weld.plot`): planned against
  achieved path, the inlets and the coverage of the weld and of the band beside it, the
  band's coverage map, the arm in small multiples, and the tracking errors and clearances
  in time.

``<weld>`` is the weld's name made safe as a file name (characters other than letters,
digits, ``.``, ``_`` and ``-`` become ``_``, no leading dot, at most 100 characters), made
unique with ``-2``, ``-3``, ... when two welds give the same. Every file is checked
writable before the first inspection and written atomically; earlier results are not
overwritten without ``--force``.

Headless by default (``--no-viewer``); ``--viewer`` replays the trajectory in MeshCat.
Exit status: 0 every weld met its targets, 1 some did not, 2 bad input or a result that
could not be written (every other result is written first); a user error is one line on
stderr. Ctrl-C (or SIGTERM, SIGHUP) keeps the files of every weld finished, and no
temporary file: one line names the welds saved and the one interrupted (an inspection cut
short is not saved), exit status 130.
"""

from __future__ import annotations

import json
from pathlib import Path

import pinocchio as pin

from robin_pin.output import (
    Batch,
    ProgramParser,
    check_targets,
    ending_signals,
    folder_exists,
    interrupt_taken,
    interrupted,
    printable,
    unique_names,
    user_errors,
    write_atomic,
)
from robin_pin.runs import weld_scenarios
from robin_pin.weld import (
    Inspection,
    format_report,
    inspect_weld,
    inspection_report,
    load_weld_scenario,
    write_trajectory,
)
from robin_pin.weld.plot import plot_inspection

PROG = "inspect_weld.py"


def _replay(robot: pin.RobotWrapper, inspection: Inspection) -> None:
    """Replay the trajectory in MeshCat (needs a browser on the printed URL)."""
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)
    viz.initViewer(open=False)
    viz.loadViewerModel()
    print(f"MeshCat: {viz.viewer.url()}")
    tr = inspection.tracking
    viz.play(tr.q[::5], 5 * float(tr.times[1] - tr.times[0]))


#: The files of a weld, after its stem.
SUFFIXES = ("_trajectory.csv", "_report.json", "_developed_view.png", "_developed_view.svg")


def weld_files(out: Path, stem: str) -> list[Path]:
    """The files an inspection writes into ``out`` for the weld of file-name ``stem``."""
    return [out / f"{stem}{suffix}" for suffix in SUFFIXES]


def save_inspection(
    inspection: Inspection, report: dict, model, out: Path, stem: str, batch: Batch
) -> None:
    """Write the weld's trajectory, report and plot into ``out``, each whatever became of
    the others (``batch`` keeps the failures)."""
    trajectory, report_json, png, svg = weld_files(out, stem)
    # write_trajectory writes atomically (robin_pin.output.atomic_open)
    batch.save(trajectory, lambda: write_trajectory(inspection, trajectory))
    batch.save(report_json, lambda: write_atomic(report_json, json.dumps(report, indent=2)))
    batch.save(
        [png, svg], lambda: plot_inspection(inspection, model, out / f"{stem}_developed_view")
    )


class Progress:
    """The welds of a run: ``saved`` (names) those whose files are all written, ``current``
    the one being inspected or saved, ``batch`` the files written and the failures."""

    def __init__(self) -> None:
        self.saved: list[str] = []
        self.current: tuple[str, list[Path]] | None = None
        self.batch = Batch()

    def kept(self, out: Path) -> str:
        """What the run keeps, in words (after an interrupt)."""
        names = ", ".join(printable(repr(name)) for name in self.saved)
        text = f"kept the files of weld(s) {names} in {out}" if self.saved else "no weld saved"
        if self.current is not None:
            name, files = self.current
            written = sum(path in self.batch.written for path in files)
            text += f"; weld {printable(repr(name))} interrupted " + (
                f"while its files were written ({written} of {len(files)} written)"
                if written
                else "before its files were written (nothing of it saved)"
            )
        if self.batch.failed:
            text += f"; {self.batch.failed[0]}"
        return text


def main(argv: list[str] | None = None, *, prog: str = PROG) -> int:
    """The program (``prog``: its name in messages); a user error is one line on stderr and
    exit status 2 (a bug keeps its traceback); an interrupt keeps the welds finished, exit
    status 130."""
    parser = ProgramParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenario",
        required=True,
        help=f"shipped weld scenario ({', '.join(weld_scenarios())}) or TOML file with [[welds]]",
    )
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--weld", help="inspect only this weld (default: all)")
    parser.add_argument(
        "--force", action="store_true", help="overwrite earlier results of these welds in --out"
    )
    viewer = parser.add_mutually_exclusive_group()
    viewer.add_argument("--no-viewer", dest="viewer", action="store_false", default=False)
    viewer.add_argument("--viewer", dest="viewer", action="store_true", help="MeshCat replay")
    args = parser.parse_args(argv)
    progress = Progress()
    with ending_signals():  # Ctrl-C, SIGTERM, SIGHUP: a KeyboardInterrupt
        try:
            with user_errors(prog):
                return _inspect(args, progress)
        except KeyboardInterrupt:
            interrupt_taken()
            return interrupted(prog, progress.kept(args.out))


def _inspect(args, progress: Progress) -> int:
    folder_exists(args.out, "--out")
    welds = load_weld_scenario(args.scenario)
    chosen = [welds.weld(args.weld)] if args.weld else list(welds.welds)
    # file names from every weld of the file, so that a weld's do not depend on --weld
    stems = unique_names((w.name for w in welds.welds), "weld")
    selected = [
        (w, s) for w, s in zip(welds.welds, stems, strict=True) if any(w is c for c in chosen)
    ]
    # every file of the run, checked before the first inspection
    check_targets(
        [path for _, stem in selected for path in weld_files(args.out, stem)],
        force=args.force,
    )
    for weld, stem in selected:
        if stem != weld.name:
            print(f"weld {printable(repr(weld.name))}: its files are {stem}_*")
    scenario = welds.scenario
    robot = scenario.load_robot()
    ok = True
    batch = progress.batch  # a weld that fails or cannot be written: the next one is inspected
    for weld, stem in selected:
        files = weld_files(args.out, stem)
        progress.current = (weld.name, files)
        inspection = batch.save(
            [],
            lambda weld=weld: inspect_weld(scenario, weld, robot, welds.settings),
            what=f"weld {printable(repr(weld.name))}",
        )
        if inspection is None:
            progress.current = None
            ok = False
            continue
        report = inspection_report(inspection)
        report["scenario"] = scenario.name
        save_inspection(inspection, report, robot.model, args.out, stem, batch)
        if all(path in batch.written for path in files):
            progress.saved.append(weld.name)
        progress.current = None
        print(format_report(report))
        print()
        ok &= report["ok"]
        if args.viewer:
            _replay(robot, inspection)
    batch.check()  # after every weld: each result that could be written is
    return 0 if ok else 1
