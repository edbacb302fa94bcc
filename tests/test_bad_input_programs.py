"""The three programs against bad input and hostile output paths, run as commands: weld
names made safe file names inside --out, every output path checked before the run, symlinks
replaced and not followed, earlier results kept without --force, user errors one line on
stderr with exit status 2 and never a traceback; and robin_pin.output itself (atomic writes,
safe names)."""

from __future__ import annotations

import argparse
import errno
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from short_scenario import SHORT_SCENARIO

from robin_pin import __main__ as robin_pin_command
from robin_pin import output
from robin_pin.checks import LENGTH
from robin_pin.exceptions import OutputError, RobinError
from robin_pin.jog import JogController
from robin_pin.output import files as output_files
from robin_pin.programs import clearance as clearance_program
from robin_pin.programs import jog as jog_program
from robin_pin.programs import weld as weld_program
from robin_pin.runs import RunInterrupted, run_scenario
from robin_pin.scenario import load_scenario, read_scenario_file, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
JOG = ROOT / "scripts" / "jog_demo.py"
WELD = ROOT / "scripts" / "inspect_weld.py"
CLEARANCE = ROOT / "scripts" / "clearance_report.py"
#: The program each script runs (the tests that need no process of their own call it).
PROGRAMS = {JOG: jog_program, WELD: weld_program, CLEARANCE: clearance_program}
ROOT_USER = hasattr(os, "geteuid") and os.geteuid() == 0

SCENARIO = SHORT_SCENARIO

#: A weld scenario without welds: the probe at home is at l = 0, z = 0.45, heading
#: -16.8 deg, so a 5 mm seam from there is inspected in about a second.
WELD_SCENARIO = """
name = "names"
[robot]
variant = "full"
pipe_radius = 0.203
[controller]
h_star = 0.08
height_weights = 100.0
obstacle_weights = 200.0
margin = 0.05
dt = 0.004
[start]
q = "home"
[inspection]
clearance_3d_period = 5.0
spacing = 0.002
"""


def seam(name: str, **keys: object) -> str:
    """A ``[[welds]]`` table of a 5 mm seam from the probe's home position."""
    values = {"kind": "longitudinal", "l": 0.0, "z_start": 0.45, "z_end": 0.455}
    values["heading_deg"] = -106.8
    values.update(keys)
    lines = [f"name = {json.dumps(name)}"]  # a TOML basic string (\\u0000 escapes included)
    lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
    return "[[welds]]\n" + "\n".join(lines) + "\n"


def run(script: Path, *args: object, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(script), *map(str, args)],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


def demo(*args: object, cwd: Path) -> subprocess.CompletedProcess:
    """jog_demo.py, headless, playing the scenario's script."""
    return run(JOG, "--no-viewer", "--script", *args, cwd=cwd)


def assert_user_error(result: subprocess.CompletedProcess, script: Path, *words: str) -> str:
    """Exit status 2, one line ``<program>: error: ...`` on stderr naming ``words``."""
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{script.name}: error: "), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SCENARIO)
    return path


# -- weld names ------------------------------------------------------------------------------


def test_weld_names_become_safe_unique_files_inside_out(tmp_path):
    names = [".", "a/b", "/abs", "x\x00y", "w" * 300, "a_b"]
    (tmp_path / "welds.toml").write_text(WELD_SCENARIO + "".join(map(seam, names)))
    out = tmp_path / "runs" / "out"
    result = run(WELD, "--scenario", "welds.toml", "--out", out, cwd=tmp_path)
    assert result.returncode in (0, 1), result.stderr  # 1: a target not met, files written
    assert "Traceback" not in result.stderr
    stems = ["weld", "a_b", "_abs", "x_y", "w" * output.MAX_STEM, "a_b-2"]
    suffixes = ("_trajectory.csv", "_report.json", "_developed_view.png", "_developed_view.svg")
    assert sorted(os.listdir(out)) == sorted(f"{s}{x}" for s in stems for x in suffixes)
    assert os.listdir(out.parent) == ["out"]  # "." wrote nothing beside --out
    assert sorted(os.listdir(tmp_path)) == ["runs", "welds.toml"]
    for stem, name in zip(stems, names, strict=True):
        report = json.loads((out / f"{stem}_report.json").read_text())
        assert report["weld"]["name"] == name  # the report keeps the weld's own name
        assert (out / f"{stem}_trajectory.csv").stat().st_size > 1000
    assert "weld 'a/b': its files are a_b_*" in result.stdout


# -- output paths checked before the run -----------------------------------------------------


def _targets(tmp_path: Path) -> list:
    """(script, arguments, words of the error) of output paths a run cannot write."""
    file = tmp_path / "file"
    file.write_text("not a folder")
    folder = tmp_path / "folder"
    folder.mkdir()
    cases = [  # (--out a file: tests/test_jog_demo.py)
        (JOG, ["--out", file / "sub"], ["file/sub", "Not a directory"]),
        (JOG, ["--html", folder], ["is a directory"]),
        (JOG, ["--out", "out", "--html", "out/summary.txt"], ["written twice"]),
    ]
    if os.path.exists("/dev/full"):
        cases += [
            (JOG, ["--out", "/dev/full"], ["/dev/full"]),
            (JOG, ["--html", "/dev/full", "--force"], ["/dev/full", "not a regular file"]),
            (CLEARANCE, ["--out", "/dev/full/sub"], ["/dev/full"]),
            (WELD, ["--out", "/dev/full"], ["/dev/full"]),
        ]
    if not ROOT_USER:  # chmod does not stop root
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        cases.append((JOG, ["--out", locked], ["locked", "ermission"]))
    return cases


def test_unwritable_outputs_are_refused_before_the_run(tmp_path, scenario):
    (tmp_path / "welds.toml").write_text(WELD_SCENARIO + seam("w"))
    before = set(os.listdir(tmp_path))
    for script, args, words in _targets(tmp_path):
        if script is WELD:
            result = run(WELD, "--scenario", "welds.toml", *args, cwd=tmp_path)
        elif script is JOG:
            result = demo("--scenario", scenario, *args, cwd=tmp_path)
        else:
            result = run(script, "--scenario", scenario, *args, cwd=tmp_path)
        assert_user_error(result, script, *words)
        assert result.stdout == "", (args, result.stdout)  # nothing was run
    created = set(os.listdir(tmp_path)) - before - {"file", "folder", "locked"}
    assert created <= {"out"} and not list((tmp_path / "out").glob("*")), created


# -- earlier results and symlinks ------------------------------------------------------------


@pytest.mark.parametrize("script", [JOG, CLEARANCE, WELD], ids=lambda p: p.stem)
def test_results_are_kept_without_force_and_a_planted_symlink_is_replaced(
    tmp_path, scenario, script
):
    if script is WELD:
        (tmp_path / "welds.toml").write_text(WELD_SCENARIO + seam("w"))
        command = [WELD, "--scenario", "welds.toml", "--out", "out"]
        planted = "w_report.json"
    else:
        command = [script, "--scenario", scenario, "--out", "out"]
        planted = "summary.txt" if script is JOG else "report.txt"
        if script is JOG:
            command[1:1] = ["--no-viewer", "--script"]
    first = run(*command, cwd=tmp_path)
    assert first.returncode in (0, 1) and "Traceback" not in first.stderr, first.stderr
    out = tmp_path / "out"
    results = {p.name: p.read_bytes() for p in out.iterdir()}
    assert planted in results and len(results) >= 3
    # a symlink planted where a result goes, to a file outside --out
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (out / planted).unlink()
    (out / planted).symlink_to(victim)

    again = run(*command, cwd=tmp_path)
    line = assert_user_error(again, script, "exists", "--force")
    assert "out/" in line and again.stdout == ""  # refused before the run
    assert (out / planted).is_symlink() and victim.read_text() == "precious"
    for name, data in results.items():
        if name != planted:
            assert (out / name).read_bytes() == data, name

    forced = run(*command, "--force", cwd=tmp_path)
    assert forced.returncode in (0, 1) and "Traceback" not in forced.stderr, forced.stderr
    assert not (out / planted).is_symlink() and (out / planted).is_file()
    assert (out / planted).stat().st_size > 0 and victim.read_text() == "precious"
    assert sorted(p.name for p in out.iterdir()) == sorted(results)  # no temporary left


# -- a result that cannot be written: the others first, then one line --------------------


def _failing_write(real, name: str):
    """``write_atomic`` failing for the file called ``name`` as a full disk does."""

    def write(path, content):
        if Path(path).name == name:
            raise OutputError(f"cannot write {path}: No space left on device")
        return real(path, content)

    return write


def test_a_failed_write_keeps_the_other_results_then_one_line(
    tmp_path, scenario, monkeypatch, capsys
):
    (tmp_path / "welds.toml").write_text(WELD_SCENARIO + seam("first") + seam("second"))
    weld = PROGRAMS[WELD]
    monkeypatch.setattr(
        weld, "write_atomic", _failing_write(weld.write_atomic, "first_report.json")
    )
    out = tmp_path / "welds"
    with pytest.raises(SystemExit) as info:
        weld.main(["--scenario", str(tmp_path / "welds.toml"), "--out", str(out)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    full = "No space left on device"
    assert err == f"inspect_weld.py: error: cannot write {out}/first_report.json: {full}\n"
    written = {"first_trajectory.csv", "first_developed_view.png", "first_developed_view.svg"}
    written |= {
        f"second{suffix}"
        for suffix in (
            "_trajectory.csv",
            "_report.json",
            "_developed_view.png",
            "_developed_view.svg",
        )
    }
    assert set(os.listdir(out)) == written

    demo = PROGRAMS[JOG]
    monkeypatch.setattr(demo, "write_atomic", _failing_write(demo.write_atomic, "summary.txt"))
    out = tmp_path / "demo"
    argv = ["--no-viewer", "--script", "--scenario", str(scenario), "--out", str(out)]
    assert demo.main(argv) == 2
    captured = capsys.readouterr()
    assert (
        captured.err
        == f"jog_demo.py: error: cannot write {out}/summary.txt: No space left on device\n"
    )
    assert set(os.listdir(out)) == {"trajectory.csv", *demo.PLOT_FILES}
    assert f"wrote {out}/trajectory.csv, {out}/developed_view.png" in captured.out


# -- never a traceback for a user error ------------------------------------------------------

HUGE = "9" * 400


def _bad_inputs(tmp_path: Path, rng: random.Random) -> tuple[list, list]:
    """(script, arguments) of bad inputs: missing files, directories given as files, invalid
    TOML, binary garbage, huge numbers in files and flags; all of them, and those of the
    flags and the weld values."""
    (tmp_path / "a_folder.toml").mkdir()
    files = {"missing": tmp_path / "missing.toml", "folder": tmp_path / "a_folder.toml"}
    texts = {
        "unclosed": "a = [\n",
        "duplicate": 'name = "x"\nname = "y"\n',
        "table": "[robot\nvariant = 1\n",
        "deep": "a = " + "[" * 3000 + "]" * 3000 + "\n",
        "radius_1e308": SCENARIO.replace("pipe_radius = 0.203", "pipe_radius = 1e308"),
        "radius_400_digits": SCENARIO.replace("pipe_radius = 0.203", f"pipe_radius = {HUGE}"),
        "h_star_1e308": SCENARIO.replace("h_star = 0.08", "h_star = 1e308"),
        "obstacle_1e308": SCENARIO.replace("radius = 0.05", "radius = 1e308"),
        "duration_1e308": SCENARIO.replace("duration = 0.2", "duration = 1e308", 1),
        "weights_-1e308": SCENARIO.replace("height_weights = 20.0", "height_weights = -1e308"),
        "weld_radius_1e308": (WELD_SCENARIO + seam("w")).replace("0.203", "1e308"),
        "weld_z_end_1e308": WELD_SCENARIO + seam("w", z_end=1e308),
        "weld_l_400_digits": WELD_SCENARIO + seam("w").replace("l = 0.0", f"l = {HUGE}"),
    }
    for name, text in texts.items():
        files[name] = tmp_path / f"{name}.toml"
        files[name].write_text(text)
    for k in range(3):  # binary garbage, sometimes valid UTF-8
        files[f"garbage_{k}"] = tmp_path / f"garbage_{k}.toml"
        files[f"garbage_{k}"].write_bytes(bytes(rng.randrange(256) for _ in range(400)))
    if not ROOT_USER:
        files["unreadable"] = tmp_path / "unreadable.toml"
        files["unreadable"].write_text(SCENARIO)
        files["unreadable"].chmod(0)
    scenario = tmp_path / "short.toml"
    scenario.write_text(SCENARIO)
    cases = [
        (script, ["--scenario", path])
        for path in files.values()
        for script in (JOG, CLEARANCE, WELD)
    ]
    always = [
        (WELD, ["--scenario", files["weld_z_end_1e308"]]),
        (WELD, ["--scenario", files["weld_l_400_digits"]]),
        (CLEARANCE, ["--scenario", scenario, "--inlet-height", "1e308"]),
        (CLEARANCE, ["--scenario", scenario, "--pipe-length", "1e400"]),
        (CLEARANCE, ["--scenario", scenario, "--inlet-height", HUGE]),
        (CLEARANCE, ["--scenario", scenario, "--pipe-length", "-0"]),
        (JOG, ["--scenario", scenario, "--key-delay", "1e308"]),
        (JOG, ["--scenario", scenario, "--key-timeout", "1e-300"]),
        (JOG, ["--scenario", scenario, "--guard", "1e308"]),
        (JOG, ["--scenario", scenario, "--guard", "nan"]),
        (WELD, ["--scenario", files["weld_radius_1e308"], "--weld", "w" * 300]),
    ]
    return cases + always, always


def test_bad_input_is_one_line_and_exit_2_never_a_traceback(tmp_path):
    rng = random.Random(20261213)
    cases, always = _bad_inputs(tmp_path, rng)
    chosen = rng.sample(cases, 6)
    chosen += rng.sample([case for case in always if case not in chosen], 4)
    for script, args in chosen:
        if script is WELD:
            args = [*args, "--out", tmp_path / "out"]
        elif script is JOG:
            args = ["--no-viewer", "--script", *args]
        result = run(script, *args, cwd=tmp_path, timeout=30)
        assert_user_error(result, script)
        assert result.stdout == "", (args, result.stdout)


# -- every path flag: names too long, NUL bytes, a file on the way ----------------------------


def _status(module, argv: list, capsys) -> tuple[int, str, str]:
    """``module.main(argv)`` in this process (a NUL byte cannot be passed to a command):
    its exit status, stdout and stderr."""
    try:
        status = module.main([str(a) for a in argv])
    except SystemExit as error:
        status = error.code
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_every_path_flag_too_long_nul_or_through_a_file_is_one_line(tmp_path, scenario, capsys):
    file = tmp_path / "file"
    file.write_text("")
    (tmp_path / "welds.toml").write_text(WELD_SCENARIO + seam("w"))
    long = "h" * 300  # more than the 255 bytes a file name may have
    bad = {
        "long": tmp_path / long,
        "long_inside": tmp_path / long / "x",
        "nul": f"{tmp_path}/a\x00b",
        "nul_inside": f"{tmp_path}/a\x00b/x",
        "through_a_file": file / "sub",
        "a_file": file,
    }
    html = {name: f"{path}.html" for name, path in bad.items() if name != "a_file"}
    html |= {"in_a_file": file / "x.html", "through_a_file_deep": file / "sub" / "x.html"}
    welds = ["--scenario", tmp_path / "welds.toml"]
    cases = [
        *((JOG, ["--no-viewer", "--script", "--out", p], n) for n, p in bad.items()),
        *((JOG, ["--no-viewer", "--script", "--html", p], n) for n, p in html.items()),
        *((JOG, ["--no-viewer", "--script", "--scenario", p], n) for n, p in bad.items()),
        *((CLEARANCE, ["--scenario", scenario, "--out", p], n) for n, p in bad.items()),
        *((CLEARANCE, ["--scenario", p], n) for n, p in bad.items()),
        *((WELD, [*welds, "--out", p], n) for n, p in bad.items()),
        *((WELD, ["--scenario", p, "--out", tmp_path / "out"], n) for n, p in bad.items()),
        (WELD, [*welds, "--out", tmp_path / "out", "--weld", long], "long weld"),
        (WELD, [*welds, "--out", tmp_path / "out", "--weld", "w\x00"], "nul weld"),
    ]
    for script, argv, name in cases:
        if script is JOG and "--scenario" not in argv:
            argv = ["--scenario", scenario, *argv]
        status, out, err = _status(PROGRAMS[script], argv, capsys)
        shown = (script.name, name, argv[-1])
        assert status == 2 and "Traceback" not in err, (*shown, status, err)
        assert len(err.splitlines()) == 1 and err.startswith(f"{script.name}: error: "), err
        assert out == "", (*shown, out)  # nothing was run
    assert sorted(os.listdir(tmp_path)) == ["file", "short.toml", "welds.toml"]


# -- Ctrl-C, SIGTERM: one line, exit 130, what was computed kept -------------------------------


def _wait_for(condition, what: str, process: subprocess.Popen, timeout: float = 90) -> None:
    end = time.monotonic() + timeout
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"the program ended ({process.returncode}) before {what}")
        if time.monotonic() > end:
            process.kill()
            pytest.fail(f"no {what} after {timeout} s")
        time.sleep(0.05)


def _interrupt(process: subprocess.Popen, number: int) -> tuple[str, str]:
    process.send_signal(number)
    try:
        return process.communicate(timeout=60)
    finally:
        process.kill()


def _popen(script: Path, *args: object, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(script), *map(str, args)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
    )


def _one_interrupted_line(process: subprocess.Popen, err: str, script: Path) -> str:
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert process.returncode == output.INTERRUPTED, (process.returncode, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{script.name}: interrupted: "), err
    return lines[0]


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_weld_inspection_keeps_the_welds_finished(tmp_path, number):
    # a 5 mm seam, then a slow one of about 13,000 control steps
    text = WELD_SCENARIO + seam("first") + seam("slow", z_end=0.55, speed=0.001)
    (tmp_path / "welds.toml").write_text(text)
    out = tmp_path / "out"
    process = _popen(WELD, "--scenario", "welds.toml", "--out", out, cwd=tmp_path)
    # the plot's PNG is the first weld's last file: then the slow one is being inspected
    _wait_for(lambda: (out / "first_developed_view.png").exists(), "first weld", process)
    time.sleep(0.3)
    _, err = _interrupt(process, number)
    line = _one_interrupted_line(process, err, WELD)
    assert "'first'" in line and "'slow' interrupted" in line, line
    first = {f"first{suffix}" for suffix in _weld_suffixes()}
    assert set(os.listdir(out)) == first  # no temporary file, nothing of the slow weld
    assert json.loads((out / "first_report.json").read_text())["weld"]["name"] == "first"


def _weld_suffixes() -> tuple[str, ...]:
    return ("_trajectory.csv", "_report.json", "_developed_view.png", "_developed_view.svg")


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_clearance_report_keeps_the_run_so_far(tmp_path, number):
    # 40,000 control steps: several seconds of run before the 3D distances
    long = SCENARIO.replace("duration = 0.2", "duration = 80.0")
    (tmp_path / "long.toml").write_text(long)
    out = tmp_path / "out"
    process = _popen(CLEARANCE, "--scenario", "long.toml", "--out", out, cwd=tmp_path)
    _wait_for(out.is_dir, "--out checked", process)  # just before the run
    time.sleep(1.5)
    stdout, err = _interrupt(process, number)
    line = _one_interrupted_line(process, err, CLEARANCE)
    assert f"kept {out}/trajectory.csv (the run to t = " in line, line
    assert "not written: clearance.csv, report.txt" in line, line
    assert os.listdir(out) == ["trajectory.csv"] and stdout == ""
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert 10 < len(rows) < 40_000, len(rows)
    last = float(rows[-1].split(",")[0])
    assert f"t = {last:.2f} s of 160.00 s)" in line, (line, last)


def test_an_interrupted_run_keeps_every_instant_played(scenario, monkeypatch):
    loaded = load_scenario(scenario)
    robot = loaded.load_robot()
    step, calls = JogController.step, []

    def interrupted_step(self, *args, **kwargs):
        calls.append(1)
        if len(calls) > 30:
            raise KeyboardInterrupt
        return step(self, *args, **kwargs)

    monkeypatch.setattr(JogController, "step", interrupted_step)
    with pytest.raises(RunInterrupted) as info:
        run_scenario(loaded, robot=robot)
    run = info.value.run
    assert isinstance(info.value, KeyboardInterrupt)
    assert len(run.times) == len(run.q) == len(run.x) == len(run.commanded) == 30
    assert len(run.point_clearance) == len(run.limited) == len(run.safety_scale) == 30
    monkeypatch.setattr(JogController, "step", step)
    whole = run_scenario(loaded, robot=robot)
    assert (run.q == whole.q[:30]).all() and (run.x == whole.x[:30]).all()


# -- clearance_report: a pipe too short for the run ------------------------------------------


def test_a_pipe_too_short_for_the_inlets_or_the_robot_is_refused(tmp_path):
    result = run(CLEARANCE, "--scenario", "seed", "--pipe-length", "0.1", cwd=tmp_path)
    line = assert_user_error(result, CLEARANCE, "--pipe-length 0.1 m", "at least", "inlet")
    assert result.stdout == ""  # before the run
    needed = float(line.split("at least ")[1].split(" m")[0])
    assert needed > 2 * (0.62 + 0.06)  # the second inlet's far edge, on both sides of z = 0
    # long enough for the inlets and the start, not for the robot going up the pipe
    text = SCENARIO.replace("xdot = [0.025, 0.0, 0.0, 0.0]", "xdot = [0.0, 0.05, 0.0, 0.0]")
    (tmp_path / "up.toml").write_text(text.replace("duration = 0.2", "duration = 4.0", 1))
    result = run(CLEARANCE, "--scenario", "up.toml", "--pipe-length", "1.4", "--out", "out",
                 cwd=tmp_path)  # fmt: skip
    line = assert_user_error(result, CLEARANCE, "--pipe-length 1.4 m", "over the run")
    assert "kept out/trajectory.csv" in line  # the run, saved first
    assert os.listdir(tmp_path / "out") == ["trajectory.csv"]


# -- --help: the scenarios each program takes ------------------------------------------------


def test_help_lists_only_the_scenarios_each_program_takes(scenario, capsys):
    welds = [name for name in shipped_scenarios() if "welds" in read_scenario_file(name)[0]]
    jog = [name for name in shipped_scenarios() if name not in welds]
    assert welds and jog
    for script, names in ((JOG, jog), (CLEARANCE, jog), (WELD, welds)):
        module = PROGRAMS[script]
        status, out, _ = _status(module, ["--help"], capsys)
        text = " ".join(out.split())
        assert status == 0 and f"({', '.join(names)})" in text, (script.name, text)
        if script is not WELD:
            assert "inspect_weld.py" in text
            for name in welds:  # a weld scenario: refused, naming the program for it
                argv = ["--scenario", name] + (["--no-viewer", "--script"] if script is JOG else [])
                status, out, err = _status(module, argv, capsys)
                assert status == 2 and "inspect_weld.py" in err and out == "", err


# -- robin-pin jog | weld | clearance: the same programs -------------------------------------


def _options(text: str) -> set[str]:
    return set(re.findall(r"--[a-z][a-z-]*", text))


@pytest.mark.parametrize(
    ("command", "script"), [("jog", JOG), ("weld", WELD), ("clearance", CLEARANCE)]
)
def test_robin_pin_runs_each_program_with_its_options(command, script, tmp_path, capsys):
    program = PROGRAMS[script]
    status, out, _ = _status(program, ["--help"], capsys)
    assert status == 0 and out.startswith(f"usage: {script.name} ")
    status, via, _ = _status(robin_pin_command, [command, "--help"], capsys)
    assert status == 0 and via.startswith(f"usage: robin-pin {command} ")
    assert _options(via) == _options(out) and len(_options(out)) >= 4
    argv = [command, "--scenario", "no_such_scenario", "--out", tmp_path]
    argv += ["--script", "--no-viewer"] if script is JOG else []
    status, out, err = _status(robin_pin_command, argv, capsys)
    assert status == 2 and out == "", (status, out)
    (line,) = err.splitlines()
    assert line.startswith(f"robin-pin {command}: error: ") and "no_such_scenario" in line


def test_python_m_robin_pin_runs_a_program(tmp_path):
    argv = ["clearance", "--scenario", "seed", "--pipe-length", "0"]
    result = subprocess.run(
        [sys.executable, "-m", "robin_pin", *argv],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert result.returncode == 2 and result.stdout == "", result.stderr
    assert result.stderr.startswith("python -m robin_pin clearance: error: "), result.stderr
    assert "--pipe-length" in result.stderr
    assert len(result.stderr.splitlines()) == 1


# -- robin_pin.output ------------------------------------------------------------------------


def test_a_failing_writer_leaves_the_old_file_intact(tmp_path):
    path = tmp_path / "result.csv"
    path.write_text("old")
    with pytest.raises(RuntimeError), output.atomic_open(path) as stream:  # a bug: kept
        stream.write("new, half")
        raise RuntimeError("writer failed")
    with pytest.raises(OutputError, match=r"result\.csv"), output.atomic_open(path) as stream:
        stream.write("new, half")
        raise OSError(errno.EIO, "Input/output error")
    with pytest.raises(OutputError, match=r"result\.csv"), output.atomic_path(path) as temporary:
        temporary.write_text("new, half")
        raise OSError(errno.EIO, "Input/output error")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["result.csv"]  # no temporary left
    output.write_atomic(path, "new")
    assert path.read_text() == "new" and os.listdir(tmp_path) == ["result.csv"]


def test_an_interrupt_never_leaves_a_temporary_file(tmp_path, monkeypatch):
    path = tmp_path / "result.txt"
    path.write_text("old")
    with pytest.raises(KeyboardInterrupt), output.atomic_open(path) as stream:
        stream.write("new, half")
        raise KeyboardInterrupt  # Ctrl-C, or SIGTERM in a program (ending_signals)
    with pytest.raises(KeyboardInterrupt), output.atomic_path(path) as temporary:
        temporary.write_text("new, half")
        raise KeyboardInterrupt
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["result.txt"]
    # Ctrl-C just after the temporary file is made, before anything could remove it
    made = output_files.tempfile.mkstemp

    def mkstemp(*args, **kwargs):
        handle = made(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # delivered here unless held back
        return handle

    monkeypatch.setattr(output_files.tempfile, "mkstemp", mkstemp)
    for opened in (output.atomic_open, output.atomic_path):
        with pytest.raises(KeyboardInterrupt), opened(path):
            pytest.fail("the interrupt came after the file was opened")
        assert path.read_text() == "old" and os.listdir(tmp_path) == ["result.txt"]


def test_a_full_disk_is_an_output_error_and_the_old_file_stays(tmp_path, monkeypatch):
    path = tmp_path / "result.txt"
    path.write_text("old")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(output_files.os, "fsync", full)  # where a full disk shows (flush, fsync)
    with pytest.raises(OutputError, match="No space left on device") as info:
        output.write_atomic(path, "new")
    assert isinstance(info.value, RobinError) and "result.txt" in str(info.value)
    with (
        pytest.raises(OutputError, match="No space left on device"),
        output.atomic_path(path) as temporary,
    ):
        temporary.write_text("new")
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["result.txt"]


def test_a_symlink_at_the_target_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    (tmp_path / "out").mkdir()
    link = tmp_path / "out" / "summary.txt"
    link.symlink_to(victim)
    with pytest.raises(OutputError, match="--force"):
        output.check_target(link)
    output.check_target(link, force=True)
    output.write_atomic(link, "summary")
    assert not link.is_symlink() and link.read_text() == "summary"
    assert victim.read_text() == "precious"
    # a symlink to a folder is a file to replace as well
    link.unlink()
    link.symlink_to(tmp_path)
    assert output.check_target(link, force=True) == link


def test_check_target_refuses_what_cannot_be_written(tmp_path):
    file = tmp_path / "file"
    file.write_text("")
    for path, words in (
        (tmp_path, "is a directory"),
        (file / "sub.csv", "file is not a folder"),
        (tmp_path / ("n" * 300 + ".csv"), "longer than"),
    ):
        with pytest.raises(OutputError, match=words):
            output.check_target(path, force=True)
    if os.path.exists("/dev/full"):
        with pytest.raises(OutputError, match="not a regular file"):
            output.check_target("/dev/full", force=True)
    with pytest.raises(OutputError, match="file exists: pass --force"):
        output.check_target(file)
    with pytest.raises(OutputError, match="written twice"):
        output.check_targets([tmp_path / "a.csv", tmp_path / "." / "a.csv"])
    with pytest.raises(OutputError, match=r"file exists \(and 1 more"):
        (tmp_path / "b.csv").write_text("")
        output.check_targets([file, tmp_path / "b.csv", tmp_path / "new.csv"])
    assert output.check_targets([file, tmp_path / "deep" / "new.csv"], force=True)
    assert (tmp_path / "deep").is_dir() and not list((tmp_path / "deep").iterdir())


def test_safe_names_over_random_strings():
    rng = random.Random(12)
    alphabet = "ab./\\\x00\n _-~:*?\"'<>|$\u00e9\u4e2d\U0001f600" + "".join(map(chr, range(32)))
    names = ["", ".", "..", "...", "_", "/", "\x00", "a" * 1000]
    names += [
        "".join(rng.choice(alphabet) for _ in range(rng.randrange(0, 400))) for _ in range(500)
    ]
    for name in names:
        stem = output.safe_name(name)
        assert stem and len(stem) <= output.MAX_STEM, name
        assert "/" not in stem and "\x00" not in stem and not stem.startswith("."), name
        assert stem == output.safe_name(stem)  # already safe: unchanged
        assert stem.isascii() and stem not in (".", "..")
    assert output.safe_name("a/b") == "a_b" and output.safe_name(".") == "result"
    assert output.safe_name("..", fallback="../x") == "_x"
    stems = output.unique_names(
        rng.choice(["a/b", "a_b", "A_B", ".", "", "x" * 300]) for _ in range(60)
    )
    assert len({s.casefold() for s in stems}) == len(stems) == 60
    assert all(len(s) <= output.MAX_STEM and not s.startswith(".") for s in stems)


def test_batch_writes_what_it_can_then_names_the_failure(tmp_path):
    batch = output.Batch()
    batch.save(tmp_path / "a", lambda: output.write_atomic(tmp_path / "a", "a"))
    batch.save(tmp_path / "no" / "b", lambda: output.write_atomic(tmp_path / "no" / "b", "b"))
    batch.save(tmp_path / "c", lambda: output.write_atomic(tmp_path / "c", "c"))
    assert batch.written == [tmp_path / "a", tmp_path / "c"]
    assert (tmp_path / "c").read_text() == "c"
    with pytest.raises(OutputError, match="no/b"):
        batch.check()
    with pytest.raises(ValueError):  # a bug is not kept
        batch.save(tmp_path / "d", lambda: int("x"))


def test_number_flags_and_one_line_parser_errors(capsys):
    parse = output.number_flag(LENGTH, what="a length")
    assert parse("0.5") == 0.5
    for text in ("1e308", "nan", "-1", "inf", "1e-9", "abc", "9" * 400):
        with pytest.raises(argparse.ArgumentTypeError) as info:
            parse(text)
        assert repr(text) in str(info.value)
    parser = output.ProgramParser(prog="p.py")
    parser.add_argument("--height", type=parse)
    with pytest.raises(SystemExit) as info:
        parser.parse_args(["--height", "1e308"])
    assert info.value.code == 2
    assert capsys.readouterr().err == (
        "p.py: error: argument --height: must be in [0.001, 10] m, got '1e308'\n"
    )
    with pytest.raises(SystemExit), output.user_errors("p.py"):
        raise OutputError("cannot write x\x00y\nz")
    assert capsys.readouterr().err == "p.py: error: cannot write x\\x00y z\n"
    with pytest.raises(KeyError), output.user_errors("p.py"):  # a bug keeps its traceback
        raise KeyError("bug")
