"""The JOG demo: release detection and key maps without a terminal, the session's three
controllers, and scripts/jog_demo.py itself through a pseudo-terminal (pexpect) and as a
headless command."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import pexpect
import pytest
from short_scenario import SHORT_SCENARIO

import robin_pin
from robin_pin.keyboard import (
    ACTIONS,
    MODES,
    SPEEDS,
    JogSession,
    Keyboard,
    KeyDecoder,
    ScriptPlayer,
    parse_status,
)
from robin_pin.programs import jog as demo
from robin_pin.runs import run_scenario

#: programs, pseudo-terminals, a browser or a long run: pytest -m integration
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "jog_demo.py"


@pytest.fixture(scope="module")
def seed():
    scenario = robin_pin.load_scenario("seed")
    return scenario, scenario.load_robot()


# --------------------------------------------------------------------------- no terminal


def test_fresh_press_is_held_for_the_repeat_delay_then_released():
    keys = Keyboard(key_delay=0.5, key_timeout=0.1)
    assert keys.press("d", 10.0) == "jog"
    speed = MODES["developed_view"].axes[0].speed
    np.testing.assert_allclose(keys.command(10.49), [speed, 0, 0, 0])
    assert keys.jogging(10.49) == "+l"
    assert not keys.command(10.51).any()  # a tap: no repeat came
    assert keys.jogging(10.51) == "-"


def test_held_key_stops_key_timeout_after_its_last_repeat():
    keys = Keyboard(key_delay=0.5, key_timeout=0.1)
    t = 0.0
    keys.press("w", t)
    t = 0.4  # the terminal's repeat delay, then a repeat every 33 ms
    while t < 2.0:
        keys.press("w", t)
        assert keys.command(t + 0.03)[1] > 0  # no stutter between repeats
        t += 0.033
    last = t - 0.033
    assert keys.command(last + 0.099)[1] > 0
    assert keys.command(last + 0.101)[1] == 0
    assert keys.next_deadline() is None


def test_a_repeat_arriving_late_restarts_as_a_fresh_press():
    keys = Keyboard(key_delay=0.3, key_timeout=0.1)
    keys.press("d", 0.0)
    assert not keys.command(0.35).any()  # a repeat delay longer than key_delay: one pause
    keys.press("d", 0.4)
    assert keys.command(0.65).any()  # held again, for key_delay


def test_several_keys_opposite_keys_cancel_and_space_stops():
    keys = Keyboard()
    keys.press("d", 0.0)
    keys.press("w", 0.0)
    assert keys.jogging(0.1) == "+l+z"
    keys.press("a", 0.0)
    assert keys.jogging(0.1) == "+z"
    keys.press("right", 0.0)  # an arrow and its letter: the same direction, not twice
    keys.press("left", 0.0)
    assert keys.press(" ", 0.1) == "stop"
    assert not keys.command(0.1).any()


def test_speed_mode_and_actions():
    keys = Keyboard()
    assert keys.speed == 1.0
    for _ in range(10):
        keys.press("+", 0.0)
    assert keys.speed == SPEEDS[-1]
    for _ in range(10):
        assert keys.press("-", 0.0) == "speed"
    assert keys.speed == SPEEDS[0]
    keys.press("d", 0.0)
    assert keys.command(0.1)[0] == pytest.approx(MODES["developed_view"].axes[0].speed * SPEEDS[0])
    assert keys.press("2", 0.0) == "mode"
    assert keys.mode == "alternative" and keys.command(0.1).shape == (5,)
    assert not keys.command(0.1).any()  # switching drops held keys
    assert keys.press("m", 0.0) == "mode" and keys.mode == "conventional"
    assert keys.command(0.1).shape == (6,)
    assert keys.press("m", 0.0) == "mode" and keys.mode == "developed_view"
    assert [keys.press(k, 0.0) for k in "xn0?"] == ["quit", "null_space", "reset", "help"]
    assert keys.press("ctrl-d", 0.0) == "quit"
    assert keys.press("Z", 0.0) is None


def test_key_maps_are_unambiguous():
    for mode in MODES.values():
        keys = [k for axis in mode.axes for k in (*axis.plus, *axis.minus)]
        assert len(keys) == len(set(keys)), mode.name
        assert not set(keys) & set(ACTIONS), mode.name
    assert [a.label for a in MODES["developed_view"].axes] == ["l", "z", "h", "alpha"]
    assert len(MODES["alternative"].axes) == 5 and len(MODES["conventional"].axes) == 6


def test_bad_keyboard_options():
    with pytest.raises(robin_pin.ParameterError, match="key_timeout"):
        Keyboard(key_delay=0.1, key_timeout=0.2)
    with pytest.raises(robin_pin.ParameterError, match="'spin'"):
        Keyboard("spin")
    with pytest.raises(robin_pin.ParameterError, match="key_delay"):
        Keyboard(key_delay=float("nan"))


def test_key_decoder():
    decoder = KeyDecoder()
    assert decoder.feed(b"d\x1b[A\x1bOB\x1b[1;5C\x04 ") == [
        "d",
        "up",
        "down",
        "right",
        "ctrl-d",
        " ",
    ]
    assert decoder.feed(b"a\x1b[") == ["a"]  # a sequence split across reads
    assert decoder.feed(b"D") == ["left"]
    assert decoder.feed(b"\x1b[15~") == ["unknown"]
    assert decoder.feed(b"\x1b") == []
    assert decoder.flush() == ["esc"]


def test_status_line_round_trip(seed):
    scenario, robot = seed
    session = JogSession(scenario, robot)
    status = session.status(Keyboard(), 0.0)
    fields = parse_status("junk " + status.line())
    assert fields["mode"] == "dev" and fields["jog"] == "-" and fields["ns"] == "on"
    assert fields["z"] == pytest.approx(status.coordinates[1], abs=1e-4)
    assert fields["clr"] > 0
    assert parse_status("nothing here") is None
    narrow = status.line(40)  # whole fields, the lowest priority left out
    assert len(narrow) <= 40 and set(narrow.split(" ")) <= set(status.line().split(" "))
    assert {"mode", "jog", "ns", "v"} <= set(parse_status(narrow))


def _coordinates(session: JogSession) -> np.ndarray:
    return session.controller.task_coordinates(session.q[session._slice(session.mode)])


def _displacement(session: JogSession, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The change of the commanded coordinates; for the alternative mode, whose state is
    (O, x_6) in frame b, the displacement and the turn of x_6 in F_f (x, y, z, rot_x, rot_y)."""
    if session.mode != "alternative":
        return after - before
    rt = session.controller.tasks[0].frame_rotation(before).T
    turn = np.cross(before[3:], after[3:])
    return np.concatenate([rt @ (after[:3] - before[:3]), (rt @ turn)[:2]])


@pytest.mark.parametrize("mode", list(MODES))
def test_every_axis_of_every_mode_moves_its_coordinate_the_right_way(seed, mode):
    scenario, robot = seed
    session = JogSession(scenario, robot)
    axes = MODES[mode].axes
    for i, axis in enumerate(axes):
        for sign in (1.0, -1.0):
            session.reset()
            session.set_mode(mode)
            before = _coordinates(session)
            xdot = np.zeros(len(axes))
            xdot[i] = sign * axis.speed
            for _ in range(25):  # 0.1 s
                session.step(xdot)
            delta = _displacement(session, before, _coordinates(session))[i]
            # the conventional part is nearly singular at home (sigma_min ~ 5e-4, damped), and
            # the height of O3 hardly depends on q2 there (dh3/dq2 ~ 1 mm/rad): only its sign
            least = 0.0 if (mode, axis.label) == ("conventional", "h3") else 0.1
            assert sign * delta > least * axis.speed * 0.1, (mode, axis.label, sign, delta)
            moving = session._slice(mode)
            still = np.ones(len(session.q), dtype=bool)
            still[moving] = False
            if mode == "conventional":
                still[6] = True  # q7 is locked
            np.testing.assert_array_equal(session.q[still], session.start[still])


def test_alternative_mode_jogs_the_tool_in_the_moving_frame(seed):
    scenario, robot = seed
    session = JogSession(scenario, robot)
    session.set_mode("alternative")
    task = session.controller.tasks[0]
    q0 = session.q[7:].copy()
    x0 = session.controller.task_coordinates(q0)
    rotation = task.frame_rotation(x0)
    for _ in range(25):  # back along z_f = x_6: up, away from the pipe the probe nearly
        session.step(np.array([0.0, 0.0, -0.03, 0.0, 0.0]))  # touches (forward is halted)
    x1 = session.controller.task_coordinates(session.q[7:])
    moved = rotation.T @ (x1[:3] - x0[:3])  # the tool's displacement in F_f
    assert moved[2] < -0.5 * 0.03 * 0.1 and abs(moved[2]) > 3 * np.abs(moved[:2]).max()
    np.testing.assert_array_equal(session.q[:7], session.start[:7])


def test_session_records_and_modes_share_one_pose(seed):
    scenario, robot = seed
    session = JogSession(scenario, robot)
    for mode, xdot in (
        ("conventional", [0.05, 0, 0, 0, 0, 0]),
        ("alternative", [0.03, 0, 0, 0, 0]),
    ):
        session.set_mode(mode)
        for _ in range(10):
            session.step(np.array(xdot, dtype=float))
    assert not np.array_equal(session.q[:7], session.start[:7])
    assert not np.array_equal(session.q[7:], session.start[7:])
    run = session.run()
    assert run.q.shape == (21, robot.model.nq) and np.all(np.diff(run.times) > 0)
    np.testing.assert_array_equal(run.q[-1], session.q)
    assert np.isnan(run.commanded).all() and np.isfinite(run.point_clearance).all()
    session.null_space = False
    session.set_mode("developed_view")
    assert not session.controller.optimize
    with pytest.raises(robin_pin.ScenarioError, match="variant"):
        JogSession(dataclasses.replace(scenario, variant="conventional"))


def test_script_player_gives_run_scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT_SCENARIO)
    scenario = robin_pin.load_scenario(path)
    robot = scenario.load_robot()
    player = ScriptPlayer(scenario, robot)
    for _ in range(10):
        player.step()
    partial = player.run()  # what an interrupted script leaves
    assert len(partial.times) == 11 and partial.times[-1] == pytest.approx(10 * scenario.dt)
    played, expected = player.play(), run_scenario(scenario, True, robot)
    for name in ("times", "q", "x", "commanded", "point_clearance", "link_clearance"):
        np.testing.assert_allclose(getattr(played, name), getattr(expected, name), err_msg=name)


# --------------------------------------------------------------------------- command line


def test_bad_flags_exit_non_zero_naming_the_value(capsys, tmp_path):
    for argv, text in (
        (["--key-timeout", "abc"], "'abc'"),
        (["--key-delay", "-1"], "'-1'"),
        (["--key-delay", "1e308"], "[0.001, 5] s, got '1e308'"),
        (["--guard", "1e308"], "(0.002, 1] m, got '1e308'"),
        (["--key-delay", "0.2", "--key-timeout", "0.3"], "0.3"),
        (["--bogus"], "--bogus"),
        (["--html", str(tmp_path / "nowhere" / "a.html")], "nowhere"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            demo.main(argv)
        assert exit_info.value.code == 2, argv
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1, argv  # one line
    file = tmp_path / "file"
    file.write_text("")
    with pytest.raises(SystemExit):
        demo.main(["--script", "--out", str(file)])
    assert str(file) in capsys.readouterr().err
    assert demo.main(["--script", "--no-viewer", "--scenario", "no_such_scenario"]) == 2
    assert "no_such_scenario" in capsys.readouterr().err


def test_keyboard_mode_without_a_terminal_says_what_to_run():
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--html", "run.html"],  # the browser view, no --script
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "terminal" in result.stderr and "--script --no-viewer" in result.stderr


def test_headless_without_a_terminal_plays_the_script(tmp_path):
    """`--no-viewer --scenario FILE --out DIR` from a pipe runs the scenario's script."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(
        (ROOT / "robin_pin" / "scenarios" / "seed.toml")
        .read_text()
        .replace("duration = 4.0", "duration = 0.2")
        .replace("duration = 3.0", "duration = 0.2")
        .replace("duration = 2.0", "duration = 0.2")
    )
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--no-viewer",
            "--scenario",
            str(scenario),
            "--out",
            str(out),
        ],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "playing the scenario's JOG script" in result.stderr
    assert (out / "trajectory.csv").is_file() and (out / "summary.txt").is_file()


def test_headless_script_writes_the_csv_and_the_plots(tmp_path):
    # the seed scenario with its script four times faster: the same command, a quarter
    # of the time (the full seed takes about 10 s here)
    seed = (ROOT / "robin_pin" / "scenarios" / "seed.toml").read_text()
    fast = re.sub(r"duration = ([\d.]+)", lambda m: f"duration = {float(m[1]) / 4}", seed)
    (tmp_path / "seed.toml").write_text(fast)
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--no-viewer",
            "--script",
            "--out",
            "out",
            "--scenario",
            "seed.toml",
        ],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert "null-space on" in result.stdout and "null-space off" in result.stdout
    with open(out / "trajectory.csv") as handle:
        rows = list(csv.reader(handle))
    scenario = robin_pin.load_scenario(tmp_path / "seed.toml")
    steps = sum(round(segment.duration / scenario.dt) for segment in scenario.script)
    assert rows[0][:2] == ["time", "joint_1"] and len(rows) == 1 + steps + 1
    assert float(rows[-1][0]) == pytest.approx(steps * scenario.dt)
    for name in ("developed_view", "terms"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert b"<svg" in (out / f"{name}.svg").read_bytes()[:1000]
    assert "min link clearance" in (out / "summary.txt").read_text()


# --------------------------------------------------------------------------- real time or not


class FakeViewer:
    """Stands for RobinViewer in the program: records that it was started, writes --html."""

    started: ClassVar[list[dict]] = []

    def __init__(self, robot, **options) -> None:
        FakeViewer.started.append(options)
        self.error = None
        self.url = "http://127.0.0.1:1/static/"

    def display(self, q) -> None:
        pass

    def save_html(self, path, frames, dt) -> None:
        Path(path).write_text(f"{len(frames)} frames")

    def animate(self, frames, dt) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.mark.parametrize(
    ("flags", "viewer", "real_time"),
    [
        (["--html", "run.html"], False, False),  # the only output a file: no waiting
        (["--out", "out"], False, False),
        (["--no-viewer", "--html", "run.html"], False, False),
        ([], True, True),  # nothing but the view: watched in real time
        (["--open", "--html", "run.html"], True, True),  # the page opened: watched
        (["--live", "--html", "run.html"], True, True),
        (["--live", "--no-viewer"], False, True),  # on the status line
    ],
)
def test_the_script_plays_in_real_time_only_to_be_watched(
    tmp_path, monkeypatch, capsys, flags, viewer, real_time
):
    import robin_pin.viewer

    (tmp_path / "short.toml").write_text(SHORT_SCENARIO)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(robin_pin.viewer, "RobinViewer", FakeViewer)
    monkeypatch.setattr(FakeViewer, "started", [])
    played = []
    real_play_live = robin_pin.keyboard.play_live
    monkeypatch.setattr(
        robin_pin.keyboard,
        "play_live",
        lambda player, view=None: played.append(view) or real_play_live(player, view),
    )
    start = time.monotonic()
    assert demo.main(["--script", "--scenario", "short.toml", *flags]) == 0
    elapsed = time.monotonic() - start
    out, err = capsys.readouterr()
    assert bool(FakeViewer.started) == viewer
    assert bool(played) == real_time
    scenario = robin_pin.load_scenario(tmp_path / "short.toml")
    if real_time:  # paced by the clock: at least the script's duration
        assert elapsed >= scenario.duration
        assert isinstance(played[0], FakeViewer) == viewer
        times = [float(t) for t in re.findall(r"t= *([\d.]+) s \[dev\]", out)]
        assert times and times == sorted(times) and times[-1] > 0.5 * scenario.duration
    else:
        assert "t=" not in out  # no live status line
    said = "the script runs as fast as it computes, without the browser view" in err
    assert said == ("--no-viewer" not in flags and not viewer)
    if "--html" in flags:
        assert (tmp_path / "run.html").is_file()


def test_script_with_html_takes_no_real_time():
    """The issue's command, the browser view not turned off: the run is computed as with
    --no-viewer, no server is started, and it ends well before the script's 15 s of JOG
    (a real-time replay cannot be faster than them)."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.monotonic()
        result = subprocess.run(
            [sys.executable, str(SCRIPT), "--script", "--html", "run.html"],
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=120,
            cwd=folder,
        )
        elapsed = time.monotonic() - start
        html = (Path(folder) / "run.html").stat().st_size
    duration = robin_pin.load_scenario("seed").duration
    assert result.returncode == 0, result.stderr
    assert "robin_pin viewer:" not in result.stdout + result.stderr  # no server
    assert "wrote run.html (301 frames)" in result.stdout and html > 100_000
    # not a terminal: the one note, no progress lines
    assert result.stderr.count("\n") == 1 and "--live" in result.stderr, result.stderr
    assert elapsed < duration, elapsed


# --------------------------------------------------------------------------- pseudo-terminal


class Terminal:
    """scripts/jog_demo.py in a pseudo-terminal, wide enough for the whole status line."""

    def __init__(self, *args: str) -> None:
        self.child = pexpect.spawn(
            sys.executable,
            [str(SCRIPT), "--no-viewer", *args],
            dimensions=(24, 200),
            encoding="utf-8",
            timeout=30,
            cwd=str(ROOT),
        )
        self.child.delaybeforesend = None  # key repeats at the pace the test sets
        self.text = ""
        self.child.expect(r"\[dev\] l=")
        self.text = self.child.before + self.child.after + self.child.buffer

    def read(self, seconds: float) -> str:
        end = time.monotonic() + seconds
        new = ""
        while time.monotonic() < end:
            with contextlib.suppress(pexpect.TIMEOUT):
                new += self.child.read_nonblocking(65536, timeout=0.005)
        self.text += new
        return new

    def status(self, settle: float = 0.15) -> dict:
        """The first status line shown after ``settle`` s."""
        self.read(settle)
        new, deadline = "", time.monotonic() + 5.0
        while (status := parse_status(new)) is None:
            assert time.monotonic() < deadline, f"no status line: {self.text[-300:]!r}"
            new += self.read(0.01)
        return status

    def hold(self, key: str, seconds: float, period: float = 0.03) -> float:
        """Send ``key`` every ``period`` s, as a terminal's auto-repeat, for ``seconds``;
        returns the time from the first to the last send."""
        first = time.monotonic()
        while True:
            self.child.send(key)
            last = time.monotonic()
            if last >= first + seconds:
                return last - first
            self.read(period)

    def wait_stopped(self, timeout: float = 1.0) -> float:
        """Seconds until the status line shows no jogged axis."""
        start = time.monotonic()
        self.text = ""
        while time.monotonic() - start < timeout:
            self.read(0.002)
            status = parse_status(self.text)
            if status and status["jog"] == "-":
                return time.monotonic() - start
        raise AssertionError(f"still jogging after {timeout} s: {self.text[-300:]}")


KEYS = (("d", "l", 1), ("a", "l", -1), ("w", "z", 1), ("s", "z", -1))
KEYS += (("r", "h", 1), ("f", "h", -1), ("q", "alpha", 1), ("e", "alpha", -1))


def test_keyboard_jog_moves_l_z_h_alpha_and_stops_on_release(seed):
    """Each axis key held moves its coordinate the right way and nothing else, and the
    motion stops on release: key_timeout after the last repeat, not before, and not as a
    repeat taken for a fresh press would (key_delay).

    Deterministic on a loaded machine: the program's key times are wide (a repeat may come
    up to --key-timeout 0.5 s late without releasing the key; a fresh press would jog for
    --key-delay 3 s, far beyond any bound below), every wait is for a state the status line
    shows, with a generous deadline, and the bounds come from when each key was sent and
    each status line read (the loop follows the wall clock), not from a schedule. A hold
    that the test itself sent with a gap near key_timeout (this process starved) is
    measured again."""
    from robin_pin.keyboard import STATUS_PATTERN

    # numba compiles the kernels of every mode here first and caches them on disk (the
    # suite drops stale ones at its start): the program's start-up, which Terminal waits
    # 30 s for, then only loads them
    session = JogSession(*seed)
    for mode in MODES:
        session.set_mode(mode)
        session.step(np.zeros(len(MODES[mode].axes)))
        session.status(Keyboard(mode), 0.0)
    key_delay, key_timeout, period, seconds = 3.0, 0.5, 0.03, 0.25
    coordinates = ("l", "z", "h", "alpha")
    terminal = Terminal("--key-delay", str(key_delay), "--key-timeout", str(key_timeout))

    def wait_for(accept, what: str, since: int, timeout: float = 60.0):
        """The first status line written whole (each ends with ESC [ K) after position
        ``since`` of the text that ``accept`` takes, when it was read [s, monotonic clock]
        and where it ends."""
        deadline = time.monotonic() + timeout
        while True:
            end = terminal.text.rfind("\x1b[K")
            for match in STATUS_PATTERN.finditer(terminal.text, since, max(end, since)):
                status = parse_status(match.group(0))
                if accept(status):
                    return status, time.monotonic(), match.end()
            assert time.monotonic() < deadline, (
                f"no {what} in {timeout} s: {terminal.text[-300:]!r}"
            )
            terminal.read(0.002)

    def wait_rest(since: int, timeout: float = 60.0):
        """The first status line after position ``since`` without a jogged axis that
        shows the same l, z, h, alpha as the one before it (at rest: the motion's tail,
        shaped by the joints' acceleration limit and the feedback, has died out; lines
        come every 0.1 s then), and when it was read."""
        deadline = time.monotonic() + timeout
        while True:
            end, previous = terminal.text.rfind("\x1b[K"), None
            for match in STATUS_PATTERN.finditer(terminal.text, since, max(end, since)):
                status = parse_status(match.group(0))
                if status.get("jog") != "-":
                    previous = None
                    continue
                if previous is not None and all(status[n] == previous[n] for n in coordinates):
                    return status, time.monotonic()
                previous = status
            assert time.monotonic() < deadline, f"not at rest in {timeout} s"
            terminal.read(0.002)

    def hold(key: str) -> list[float]:
        """Send ``key`` every ``period`` s for ``seconds``, as a terminal's auto-repeat;
        returns the times it was sent."""
        sent = []
        while not sent or sent[-1] < sent[0] + seconds:
            terminal.child.send(key)
            sent.append(time.monotonic())
            terminal.read(period)
        return sent

    latencies = []
    try:
        later, _, _ = wait_for(lambda s: s.get("jog") == "-", "status line", 0)
        for key, moved, sign in KEYS:
            jogging = f"{'+' if sign > 0 else '-'}{moved}"
            for _attempt in range(3):
                before = later
                mark = len(terminal.text)
                sent = hold(key)
                # the jogged axis shown, then none (the stop seen), then at rest
                _, _, mark = wait_for(lambda s, j=jogging: s.get("jog") == j, jogging, mark)
                stopped, seen, _ = wait_for(
                    lambda s: s.get("jog") == "-", "stop", mark, 60 + key_delay
                )
                rest, rested = wait_rest(mark)
                terminal.read(0.15)
                later, _, _ = wait_for(lambda s: True, "status line", len(terminal.text))
                if max(np.diff(sent)) < 0.5 * key_timeout:
                    break  # sent as a terminal repeats a held key: measured
            else:
                pytest.fail(f"{key!r}: the test process was held up in every hold: {sent}")
            latency = seen - sent[-1]
            latencies.append(latency)
            # released key_timeout after the last repeat (not before), not key_delay after it
            assert key_timeout - 0.005 < latency < key_delay, (key, latency)
            speed = next(a.speed for a in MODES["developed_view"].axes if a.label == moved)
            for name in coordinates:
                change = rest[name] - before[name]
                coast = rest[name] - stopped[name]
                drift = later[name] - rest[name]
                if name == moved:
                    # held at least key_timeout, and at most from the first key sent to the
                    # rest seen (+ one 10 ms control-loop period, + rounding)
                    assert sign * change > 0.5 * speed * key_timeout, (key, name, change)
                    assert sign * change < speed * (rested - sent[0] + 0.01) + 2e-4, (key, change)
                    # after the stop, the motion's tail only (about 8 ms of it at speed)
                    assert abs(coast) < speed * 0.05 + 2e-4, (key, name, coast)
                else:
                    assert abs(change) < 0.002, (key, name, change)
                assert abs(drift) < 0.001, (key, name, drift)  # stays at rest
        for key, mode, title in (("2", "alt", "5-DoF JOG"), ("3", "conv", "7-DoF conventional")):
            mark = len(terminal.text)
            terminal.child.send(key)
            wait_for(lambda s, m=mode: s["mode"] == m, f"[{mode}] status line", mark)
            assert title in terminal.text[mark:]
        terminal.child.send("x")
        terminal.child.expect(pexpect.EOF, timeout=60)
        terminal.child.close()
        assert terminal.child.exitstatus == 0
    finally:
        terminal.child.close(force=True)
    print(f"stop seen {min(latencies):.3f} .. {max(latencies):.3f} s after the last repeat")


def test_80_column_terminal_says_what_it_loads_then_a_status_line_that_fits():
    """On an 80-column terminal: a line on stderr before the robot is loaded, then status
    lines of at most 79 characters with the mode, jog=, ns=, v= and l, z, h, alpha, whole
    fields and no nan, the first one too."""
    child = pexpect.spawn(
        sys.executable,
        [str(SCRIPT), "--no-viewer"],
        dimensions=(24, 80),
        encoding="utf-8",
        timeout=60,
        cwd=str(ROOT),
    )
    try:
        child.expect(r"jog_demo: loading the robot and the controllers of scenario seed \.\.\.")
        child.expect(r"\r(\[dev\][^\r]*)\x1b\[K")
        lines = [child.match.group(1)]
        child.send("d")
        for _ in range(5):
            child.expect(r"\r(\[dev\][^\r]*)\x1b\[K")
            lines.append(child.match.group(1))
        child.send("x")
        child.expect(pexpect.EOF)
        child.close()
    finally:
        child.close(force=True)
    assert child.exitstatus == 0
    for line in lines:
        fields = parse_status(line)
        assert len(line) <= 79 and "nan" not in line, line
        assert {"mode", "jog", "ns", "v", "l", "z", "h", "alpha"} <= set(fields), line
        assert line == parse_status_line_text(line)
    assert any(parse_status(line)["jog"] == "+l" for line in lines), lines


def parse_status_line_text(line: str) -> str:
    """The part of ``line`` that the status pattern reads (all of it for a status line)."""
    from robin_pin.keyboard import STATUS_PATTERN

    match = STATUS_PATTERN.search(line)
    return "" if match is None else match.group(0)


def test_ctrl_c_saves_the_run_and_restores_the_terminal(tmp_path):
    out = tmp_path / "out"
    terminal = Terminal("--out", str(out))
    try:
        terminal.hold("d", 0.2)
        terminal.wait_stopped()
        terminal.child.sendintr()
        terminal.child.expect(pexpect.EOF)
        tail = terminal.child.before
        terminal.child.close()
    finally:
        terminal.child.close(force=True)
    assert terminal.child.exitstatus == 130
    assert "\x1b[?25h" in tail and "interrupted" in tail  # cursor shown again
    with open(out / "trajectory.csv") as handle:
        rows = list(csv.reader(handle))
    assert len(rows) > 10
    l_column = rows[0].index("l")
    assert float(rows[-1][l_column]) > float(rows[1][l_column]) + 0.005
    assert (out / "developed_view.png").is_file() and (out / "terms.svg").is_file()
