"""JOG demo of the ROBIN robot: jog it from the keyboard, or play a scenario's JOG script.

    python scripts/jog_demo.py                            keyboard JOG, browser view
    python scripts/jog_demo.py --no-viewer                keyboard JOG in the terminal only
    python scripts/jog_demo.py --no-viewer --script --out out/   headless script + files
    python scripts/jog_demo.py --script --html run.html   offline animation, no waiting

Keyboard mode: the three controllers of the report (1: 13-DoF developed-view JOG, 2: the
alternative part's 5-DoF JOG in F_f, 3: the conventional part), ? for the key map, x to
quit; a held key jogs, its release stops the motion within 0.1 s (a tap jogs for
--key-delay). See docs/demo.md. --script plays the scenario's script and prints its
summary with and without the null-space term. --out writes trajectory.csv, summary.txt and
the plots; --html a self-contained animation of the run.
Real time only to be watched: --script plays in real time in the browser view when no file
is asked for (no --out, no --html) or with --open; with --out or --html it runs as fast as
--no-viewer, without the browser view (the HTML file is the replay); --live plays it in real
time anyway (in the browser view, or on the status line with --no-viewer).
On a terminal, a line on stderr says what is being loaded, played or written. The status
line fits the terminal: whole fields are left out, the clearances and smin first, the mode,
halt=/slow=, jog=, lim=, v= and ns= last (the order: docs/demo.md); a number not known yet
shows as --.
Every file is checked writable before the run and written atomically; earlier results are
not overwritten without --force. Bad input: one line on stderr, exit status 2.
--guard M guards the 13-DoF JOG (and the script) with the exact 3D clearance to the pipe and
the inlets: slowed from M metres, halted 2 mm before contact; the status line shows the
clearance and the closest link and object, the summary the smallest clearance.
Ctrl-C at any moment keeps what was run (written to --out / --html), ends the browser
view's server and restores the terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from robin_pin import keyboard as kb
from robin_pin.checks import DISTANCE, Range
from robin_pin.clearance import DEFAULT_STOP, ClearanceGuard
from robin_pin.exceptions import RobinError
from robin_pin.output import (
    Batch,
    ProgramParser,
    atomic_path,
    check_targets,
    ending_signals,
    error_line,
    folder_exists,
    interrupt_taken,
    interrupted,
    number_flag,
    user_errors,
    write_atomic,
)
from robin_pin.runs import (
    Run,
    format_summaries,
    jog_scenarios,
    load_jog_scenario,
    run_scenario,
    summarize,
    write_csv,
)

PROG = "jog_demo.py"
HTML_FPS = 20.0  # frames per second of the --html animation
#: --key-delay and --key-timeout [s].
KEY_TIME = Range(1e-3, 5.0, "s")
#: The files --out receives: always, and for a developed-view scenario (the plots).
OUT_FILES = ("trajectory.csv", "summary.txt")
PLOT_FILES = ("developed_view.png", "developed_view.svg", "terms.png", "terms.svg")

_seconds = number_flag(KEY_TIME, what="a number of seconds")
# the guard slows from M m, above the halt distance
_slow_distance = number_flag(DISTANCE, above=DEFAULT_STOP, what="a distance in metres")


def parse_args(argv: list[str] | None, prog: str = PROG) -> argparse.Namespace:
    parser = ProgramParser(
        prog=prog, description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument(
        "--scenario",
        default="seed",
        help=f"shipped JOG scenario ({', '.join(jog_scenarios())}) or a TOML file\n"
        "(weld scenarios, with [[welds]]: scripts/inspect_weld.py)",
    )
    parser.add_argument(
        "--script", action="store_true", help="play the scenario's JOG script, no keyboard"
    )
    parser.add_argument("--no-viewer", action="store_true", help="headless: no browser view")
    parser.add_argument(
        "--open",
        action="store_true",
        help="open the browser view's page (the console page of the keyboard JOG)",
    )
    parser.add_argument(
        "--live",
        action="store_true",
        help="with --script: play in real time even with --out/--html (in the browser view,\n"
        "or on the terminal's status line with --no-viewer)",
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="write trajectory.csv, summary.txt, plots"
    )
    parser.add_argument(
        "--html", type=Path, metavar="FILE", help="write an offline HTML animation of the run"
    )
    parser.add_argument(
        "--key-delay",
        type=_seconds,
        default=kb.KEY_DELAY,
        metavar="S",
        help=f"hold a fresh key press this long [s] (> terminal repeat delay; {kb.KEY_DELAY})",
    )
    parser.add_argument(
        "--key-timeout",
        type=_seconds,
        default=kb.KEY_TIMEOUT,
        metavar="S",
        help=f"a key counts as released after this long without a repeat [s] ({kb.KEY_TIMEOUT})",
    )
    parser.add_argument(
        "--guard",
        type=_slow_distance,
        metavar="M",
        help=f"3D guard: slow down from M m of exact clearance, halt at {DEFAULT_STOP:g} m "
        "(e.g. 0.02; off by default)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite earlier results in --out and --html (refused without it)",
    )
    args = parser.parse_args(argv)
    if args.key_timeout > args.key_delay:
        parser.error(
            f"--key-timeout {args.key_timeout} must not exceed --key-delay {args.key_delay}"
        )
    # a name too long, a NUL byte, a file on the way: one line (OutputError), not a traceback
    if args.out is not None:
        folder_exists(args.out, "--out")
    if (
        args.html is not None
        and not folder_exists(args.html.parent, "--html folder")
        and _resolve(args.html.parent) != _resolve(args.out)
    ):
        parser.error(f"--html {str(args.html)!r}: folder {str(args.html.parent)!r} does not exist")
    return args


def plays_in_real_time(args: argparse.Namespace) -> bool:
    """Whether ``--script`` plays in real time, to be watched: with ``--live``; in the
    browser view (no ``--no-viewer``) with ``--open`` or when no file is asked for (no
    ``--out``, no ``--html``). Otherwise as fast as it computes."""
    if args.live:
        return True
    files = args.out is not None or args.html is not None
    return not args.no_viewer and (args.open or not files)


def uses_viewer(args: argparse.Namespace) -> bool:
    """Whether the run opens the browser view: the keyboard JOG unless ``--no-viewer``; a
    script only when it plays in real time (:func:`plays_in_real_time`) in it."""
    return not args.no_viewer and (not args.script or plays_in_real_time(args))


def phase(prog: str, text: str) -> None:
    """Say on stderr what the program does next, ``<prog>: <text> ...``, when stderr is a
    terminal (someone waits; a pipe or a log gets the results only)."""
    with contextlib.suppress(OSError, ValueError):  # stderr gone or closed
        if sys.stderr.isatty():
            print(f"{prog.removesuffix('.py')}: {text} ...", file=sys.stderr, flush=True)


def output_files(args: argparse.Namespace, scenario) -> list[Path]:
    """The files the run will write: in --out (the plots for a developed-view scenario
    only), and --html."""
    files = []
    if args.out is not None:
        names = OUT_FILES + (PLOT_FILES if scenario.mode == "developed_view" else ())
        files += [args.out / name for name in names]
    if args.html is not None:
        files.append(args.html)
    return files


def _say(*args, **kwargs) -> None:
    """print, unless the terminal is gone (after SIGHUP): the files are written anyway."""
    with contextlib.suppress(OSError):
        print(*args, **kwargs, flush=True)


def _resolve(path: Path | None) -> Path | None:
    return None if path is None else path.resolve()


def _resample(run: Run, fps: float) -> list:
    """Configurations of ``run`` every 1/fps s (its rows may be unevenly spaced)."""
    times = [run.times[0] + k / fps for k in range(int((run.times[-1] - run.times[0]) * fps) + 1)]
    rows = [min(int(i), len(run.q) - 1) for i in run.times.searchsorted(times)]
    return [run.q[i] for i in rows]


def _report(run: Run, compare: Run | None, scenario, player) -> str:
    if player is not None:
        text = f"scenario {scenario.name}: {scenario.duration:.1f} s, dt {scenario.dt} s"
        if not player.done:
            text += f" (interrupted at {run.times[-1]:.2f} s)"
        return text + "\n" + format_summaries([summarize(r) for r in (run, compare) if r])
    s = summarize(run)
    return (
        f"keyboard JOG on scenario {scenario.name}: {run.times[-1]:.1f} s, "
        f"{len(run.times)} recorded instants\n"
        f"min point clearance {s.min_point_clearance:+.4f} m, "
        f"min link clearance {s.min_link_clearance:+.4f} m, "
        f"max height error {s.max_height_error:.4f} m, "
        f"{s.limited_steps} recorded instants with a limit active"
    )


def _guard(args, scenario, robot) -> ClearanceGuard | None:
    if args.guard is None:
        return None
    return ClearanceGuard.for_scenario(scenario, robot, slow=args.guard)


def _guard_report(run: Run, guard, compare: Run | None, compare_guard) -> str:
    """The smallest 3D clearance along the run(s) and the steps the guard slowed."""
    if compare is None:
        return guard.summary(run.q)
    return "\n".join(
        f"{head}: {g.summary(r.q)}"
        for head, g, r in (
            ("null-space on", guard, run),
            ("null-space off", compare_guard, compare),
        )
    )


def _html(path: Path, frames: list, robot, scenario, viewer) -> None:
    """The animation of ``frames`` as an offline page at ``path`` (written atomically):
    from the live ``viewer``, else from a viewer started for it."""
    with atomic_path(path) as temporary:
        if viewer is not None:
            viewer.save_html(temporary, frames, 1.0 / HTML_FPS)
        else:
            from robin_pin.viewer import save_animation_html

            save_animation_html(
                robot, frames, temporary, 1.0 / HTML_FPS, **_viewer_options(scenario)
            )


def _save(
    args, run: Run, compare: Run | None, scenario, robot, viewer, text: str, label, prog: str
) -> None:
    """Write every result it can (the trajectory first), then an OutputError naming what
    could not be written."""
    batch = Batch()
    if args.out:
        batch.save(args.out / "trajectory.csv", lambda: write_csv(run, args.out / "trajectory.csv"))
        batch.save(
            args.out / "summary.txt", lambda: write_atomic(args.out / "summary.txt", text + "\n")
        )
        if scenario.mode == "developed_view":
            phase(prog, f"drawing the plots into {args.out}")
            from robin_pin.plots import save_run_plots

            batch.save(
                [args.out / name for name in PLOT_FILES],
                lambda: save_run_plots(
                    run,
                    robot,
                    scenario.controller(robot),
                    scenario.obstacles,
                    args.out,
                    compare=compare,
                    name=scenario.name,
                    label=label,
                ),
            )
        else:
            _say(f"no plots: they draw the developed view (mode {scenario.mode!r})")
    frames = []
    if args.html:
        frames = _resample(run, HTML_FPS)
        phase(prog, f"writing the animation {args.html} ({len(frames)} frames)")
        batch.save(args.html, lambda: _html(args.html, frames, robot, scenario, viewer))
    written = [str(path) for path in batch.written if path != args.html]
    if written:
        _say("wrote " + ", ".join(written))
    if args.html in batch.written:
        _say(f"wrote {args.html} ({len(frames)} frames)")
    batch.check()


def _viewer_options(scenario) -> dict:
    return {
        "pipe_radius": scenario.pipe_radius,
        "obstacles": scenario.obstacles,
        "h_star": scenario.controller_options.get("h_star", 0.08),
    }


def main(argv: list[str] | None = None, *, prog: str = PROG) -> int:
    """The program (``prog``: its name in messages); a user error is one line on stderr and
    exit status 2 (a bug keeps its traceback)."""
    with user_errors(prog), ending_signals():  # Ctrl-C, SIGTERM, SIGHUP: KeyboardInterrupt
        try:
            return _main(argv, prog)
        except KeyboardInterrupt:  # while loading, before the run: nothing to keep
            return interrupted(prog, "nothing was run yet")


def _main(argv: list[str] | None, prog: str) -> int:
    args = parse_args(argv, prog)
    if not args.script and not sys.stdin.isatty() and args.no_viewer:
        # headless with no terminal to read keys from: the scenario's script is the JOG
        print(
            f"{prog.removesuffix('.py')}: stdin is not a terminal: playing the scenario's JOG "
            "script",
            file=sys.stderr,
        )
        args.script = True
    if not args.script and not sys.stdin.isatty():
        _say(
            f"{prog}: error: the keyboard JOG needs a terminal on stdin, and stdin is not "
            "one; to play the scenario's JOG script headless instead, run: "
            "python scripts/jog_demo.py --script --no-viewer",
            file=sys.stderr,
        )
        return 2
    try:
        scenario = load_jog_scenario(args.scenario)
        # every file the run will write, checked before it starts
        check_targets(output_files(args, scenario), force=args.force)
        phase(prog, f"loading the robot and the controllers of scenario {scenario.name}")
        robot = scenario.load_robot()
        if scenario.variant != "full" and (args.html or uses_viewer(args)):
            raise RobinError(
                f"{scenario.source}: the browser view and --html draw the full robot; this "
                f"scenario is of variant {scenario.variant!r}: use --no-viewer, no --html"
            )
        guard = _guard(args, scenario, robot)
        session = None if args.script else kb.JogSession(scenario, robot, guard=guard)
        player = kb.ScriptPlayer(scenario, robot, guard=guard) if args.script else None
        compare_guard = _guard(args, scenario, robot) if args.script else None
    except (RobinError, OSError) as error:  # OSError: a scenario file that cannot be read
        _say(f"{prog}: error: {error_line(error)}", file=sys.stderr)
        return 2

    viewer, compare, status = None, None, 0
    if args.script and not args.no_viewer and not uses_viewer(args):
        _say(
            f"{prog.removesuffix('.py')}: --out/--html: the script runs as fast as it "
            "computes, without the browser view (--live: in real time)",
            file=sys.stderr,
        )
    try:
        try:
            if uses_viewer(args):
                phase(prog, "starting the browser view")
                from robin_pin.viewer import RobinViewer

                # the keyboard JOG opens its console page instead (below)
                viewer = RobinViewer(
                    robot, **_viewer_options(scenario), open_browser=args.open and args.script
                )
            if player is not None:
                if plays_in_real_time(args):
                    if viewer is not None and sys.stdin.isatty():
                        with contextlib.suppress(EOFError):
                            input("open the page, then press Enter to play the script ")
                    kb.play_live(player, viewer)
                    if viewer is not None and viewer.error is not None:  # the view died:
                        viewer.close()  # the run went on without it
                        viewer = None
                else:
                    phase(prog, f"playing the script ({scenario.duration:.1f} s of JOG)")
                    player.play()
                phase(prog, "playing it again without the null-space term")
                if compare_guard is None:
                    compare = run_scenario(scenario, False, robot)
                else:  # the same script, guarded too
                    compare = kb.ScriptPlayer(scenario, robot, False, compare_guard).play()
            else:
                keys = kb.Keyboard(key_delay=args.key_delay, key_timeout=args.key_timeout)
                assert session is not None  # no script: the keyboard session
                if viewer is not None:  # the console page: the JOG from the browser too
                    keys.remote = viewer.console(session, open_browser=args.open)
                kb.run_keyboard(session, keys, viewer=viewer)
        except KeyboardInterrupt:
            interrupt_taken()
            status = 130
            _say("\ninterrupted: keeping what was run")
            if viewer is not None:  # a terminal's Ctrl-C reached its server too
                viewer.close()
                viewer = None
        except RobinError as error:
            status = 1
            _say(f"\n{prog}: error: {error_line(error)}; keeping what was run", file=sys.stderr)
        if player is not None:
            run = player.run()
        else:
            assert session is not None  # no script: the keyboard session
            run = session.run()
        text = _report(run, compare, scenario, player)
        if guard is not None:
            text += "\n" + _guard_report(run, guard, compare, compare_guard)
        _say(text)
        label = None if player is not None else "keyboard JOG"
        try:  # the live viewer writes --html only if it worked to the end
            live_viewer = None if status else viewer
            _save(args, run, compare, scenario, robot, live_viewer, text, label, prog)
        except (RobinError, OSError) as error:
            status = status if status == 130 else 2
            _say(f"{prog}: error: {error_line(error)}", file=sys.stderr)
        if viewer is not None and player is not None and not status and sys.stdin.isatty():
            viewer.animate(_resample(run, HTML_FPS), 1.0 / HTML_FPS)
            with contextlib.suppress(EOFError):
                input(f"the run is loaded as an animation in {viewer.url}; press Enter to quit ")
    except KeyboardInterrupt:
        interrupt_taken()
        _say("\ninterrupted", file=sys.stderr)
        return 130
    finally:
        if viewer is not None:
            viewer.close()
    return status
