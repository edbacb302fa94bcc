"""Bad input and faults of the browser view and the keyboard JOG (issue 12, items 5 and 10):
foreign messages to the viewer's ZMQ port, foreign Host headers, a dead or jammed server,
Ctrl-\\ in the keyboard JOG, and out-of-range settings.

The bounds on time are generous (the machine may be loaded): what they separate is "does
not wait" (milliseconds) from "waits for the server" (the 30 s a foreign message cost
before).
"""

from __future__ import annotations

import base64
import contextlib
import http.client
import io
import math
import os
import re
import signal
import socket
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pexpect
import pytest
import umsgpack
import zmq

import robin_pin
from robin_pin import keyboard as kb
from robin_pin.viewer import MeshcatServer, RobinViewer, ViewerError

R = robin_pin.default_parameters()["pipe_radius"]
ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "jog_demo.py"
#: A display that waited for the server would take the server's timeout (2 s, 30 s before).
NO_WAIT = 1.0

SHORT_SCENARIO = """
name = "short"
[robot]
variant = "full"
pipe_radius = 0.203
[controller]
h_star = 0.08
[[script]]
duration = 0.4
xdot = [0.025, 0.0, 0.0, 0.0]
"""


def _children(pid: int) -> set[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return {int(x) for x in path.read_text().split()} if path.exists() else set()


def _web_port(viewer_or_server) -> int:
    url = viewer_or_server.url if hasattr(viewer_or_server, "url") else viewer_or_server.web_url
    return int(url.rsplit(":", 1)[1].split("/")[0])


def _moved(robot, k: int) -> np.ndarray:
    q = robot.q0.copy()
    q[0] += 0.01 * k
    return q


def _wait(predicate, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def _display_times(viewer: RobinViewer, robot, count: int = 25) -> list[float]:
    """The time each of ``count`` displays took, 25 Hz apart [s]."""
    times = []
    for k in range(count):
        start = time.perf_counter()
        viewer.display(_moved(robot, k))
        times.append(time.perf_counter() - start)
        time.sleep(0.04)
    return times


# --------------------------------------------------------------------------- ZMQ port

FOREIGN_SET_OBJECT = {
    "type": "set_object",
    "path": "/meshcat/foreign",
    "object": {"metadata": {"version": 4.5, "type": "Object"}, "object": {"uuid": "x"}},
}
FOREIGN = {
    "garbage": [b"garbage"],
    "random 1 MB": [np.random.default_rng(12).bytes(1 << 20)],
    "capture_image": [b"capture_image", b"", umsgpack.packb({"type": "capture_image"})],
    "wait": [b"wait"],
    "scene command": [
        b"set_object",
        b"/meshcat/foreign",
        umsgpack.packb(FOREIGN_SET_OBJECT),
    ],
    "wrong token": [b"0" * 64, b"set_object", b"/meshcat/foreign", b"data"],
}


@pytest.fixture(scope="module")
def shared_viewer(full_robot):
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        yield full_robot, viewer


@pytest.mark.parametrize("name", list(FOREIGN))
def test_a_foreign_zmq_request_is_dropped_and_display_never_waits(shared_viewer, name):
    robot, viewer = shared_viewer
    context = zmq.Context.instance()
    foreign = context.socket(zmq.REQ)
    foreign.setsockopt(zmq.LINGER, 0)
    foreign.connect(viewer.server.zmq_url)
    try:
        foreign.send_multipart(FOREIGN[name])
        sent_before = viewer.frames_sent
        times = _display_times(viewer, robot)
        # the JOG side did not wait, and its frames still reach the server
        assert max(times) < NO_WAIT, times
        assert _wait(lambda: viewer.frames_sent >= sent_before + 1)
        assert viewer.error is None
        assert viewer.server.alive
        # the foreign request got no answer (nobody can make the server wait for it)...
        assert foreign.poll(200) == 0
    finally:
        foreign.close(linger=0)
    # ...and changed nothing: the scene holds no foreign object
    html = viewer.static_html()
    foreign_data = base64.b64encode(umsgpack.packb(FOREIGN_SET_OBJECT)).decode()
    assert foreign_data not in html
    assert "var viewer = new MeshCat.Viewer" in html


def test_a_foreign_dealer_flood_and_raw_bytes_do_not_block_display(shared_viewer):
    robot, viewer = shared_viewer
    context = zmq.Context.instance()
    dealer = context.socket(zmq.DEALER)
    dealer.setsockopt(zmq.LINGER, 0)
    dealer.connect(viewer.server.zmq_url)
    raw = socket.create_connection(("127.0.0.1", int(viewer.server.zmq_url.rsplit(":", 1)[1])))
    try:
        rng = np.random.default_rng(7)
        for _ in range(20):  # no REQ envelope, frames of every kind
            dealer.send_multipart([rng.bytes(int(rng.integers(0, 50_000)))])
            dealer.send_multipart([b"", viewer.server.token, b"get_scene", b"extra"])
        with contextlib.suppress(OSError):  # not ZMTP: the server drops the connection
            raw.sendall(rng.bytes(1 << 20))
        sent_before = viewer.frames_sent
        times = _display_times(viewer, robot)
        assert max(times) < NO_WAIT, times
        assert _wait(lambda: viewer.frames_sent > sent_before)
        assert viewer.error is None and viewer.server.alive
    finally:
        dealer.close(linger=0)
        raw.close()


def test_meshcats_own_client_is_refused_and_does_not_jam_the_server(shared_viewer):
    """meshcat.Visualizer speaks the protocol without the key: its request is dropped (it
    would wait forever: here it times out), the server keeps answering the viewer."""
    robot, viewer = shared_viewer
    context = zmq.Context.instance()
    foreign = context.socket(zmq.REQ)
    foreign.setsockopt(zmq.LINGER, 0)
    foreign.setsockopt(zmq.RCVTIMEO, 300)
    foreign.connect(viewer.server.zmq_url)
    try:
        foreign.send(b"url")
        with pytest.raises(zmq.Again):
            foreign.recv()
    finally:
        foreign.close(linger=0)
    viewer.display(robot.q0)
    assert viewer.static_html().startswith("<!DOCTYPE html>")


# --------------------------------------------------------------------------- HTTP Host


def _get(port: int, host: str | None, path: str = "/static/", **headers: str) -> int:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        if host is None:
            connection.putrequest("GET", path, skip_host=True)
            for key, value in headers.items():
                connection.putheader(key, value)
            connection.endheaders()
        else:
            connection.request("GET", path, headers={"Host": host, **headers})
        return connection.getresponse().status
    finally:
        connection.close()


WEBSOCKET = {
    "Upgrade": "websocket",
    "Connection": "Upgrade",
    "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
    "Sec-WebSocket-Version": "13",
}


def test_the_web_server_refuses_foreign_host_headers():
    with MeshcatServer() as server:
        port = _web_port(server)
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}"):
            assert _get(port, host) == 200, host
        assert _get(port, f"LocalHost:{port}") == 200  # host names ignore case
        for host in (
            "evil.example",
            f"evil.example:{port}",
            "127.0.0.1",  # the port is part of it
            f"127.0.0.1:{port + 1}",
            f"localhost.evil.example:{port}",
            "",
        ):
            assert _get(port, host) == 403, host
        assert _get(port, None) in (400, 403)  # no Host header at all
        # the websocket: the scene's channel to the page
        own = f"http://127.0.0.1:{port}"
        assert _get(port, f"127.0.0.1:{port}", "/", Origin=own, **WEBSOCKET) == 101
        assert _get(port, "evil.example", "/", Origin="http://evil.example", **WEBSOCKET) == 403
        assert (
            _get(port, f"127.0.0.1:{port}", "/", Origin="http://evil.example", **WEBSOCKET) == 403
        )


# --------------------------------------------------------------------------- dead, jammed


def test_a_jammed_server_never_blocks_display_and_ends_the_view_once(full_robot):
    """A stopped (SIGSTOP) server: every display returns at once; after the viewer's
    timeout the view is gone, said once in viewer.error, and display raises from then on
    (until then frames are dropped, only the newest kept)."""
    with RobinViewer(full_robot, R, verbose=False, timeout=0.5) as viewer:
        pid = viewer.server.pid
        os.kill(pid, signal.SIGSTOP)
        try:
            start = time.monotonic()
            times, k = [], 0
            while viewer.error is None and time.monotonic() - start < 30.0:
                t = time.perf_counter()
                viewer.display(_moved(full_robot, k))
                times.append(time.perf_counter() - t)
                k += 1
                time.sleep(0.04)
            gone_after = time.monotonic() - start
            assert viewer.error is not None, "a stopped server was not noticed"
            assert "did not answer within 0.5 s" in str(viewer.error)
            assert gone_after >= 0.5 - 0.05, gone_after
            assert max(times) < NO_WAIT, max(times)
            assert viewer.frames_dropped >= 1  # newer frames replaced the pending one
            for _ in range(3):
                t = time.perf_counter()
                with pytest.raises(ViewerError, match="did not answer"):
                    viewer.display(full_robot.q0)
                assert time.perf_counter() - t < NO_WAIT
            with pytest.raises(ViewerError, match="did not answer"):
                viewer.static_html()
        finally:
            os.kill(pid, signal.SIGCONT)
        t = time.perf_counter()
    assert time.perf_counter() - t < 10.0  # close did not hang either
    print(
        f"jammed server: display {1e3 * np.median(times):.1f} ms (median) .. "
        f"{1e3 * max(times):.1f} ms, view gone after {gone_after:.2f} s"
    )


def test_a_killed_server_is_noticed_at_the_next_display(full_robot):
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        viewer.display(full_robot.q0)
        os.kill(viewer.server.pid, signal.SIGKILL)
        assert _wait(lambda: not viewer.server.alive, 10.0)
        t = time.perf_counter()
        with pytest.raises(ViewerError, match="ended with exit code -9"):
            viewer.display(full_robot.q0)
        assert time.perf_counter() - t < NO_WAIT
        assert "exit code -9" in str(viewer.error)


@pytest.fixture
def short(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT_SCENARIO)
    scenario = robin_pin.load_scenario(path)
    return scenario, scenario.load_robot()


@pytest.fixture
def killed_viewer(full_robot):
    viewer = RobinViewer(full_robot, R, verbose=False)
    os.kill(viewer.server.pid, signal.SIGKILL)
    assert _wait(lambda: not viewer.server.alive, 10.0)
    yield viewer
    viewer.close()


def test_a_keyboard_jog_whose_view_is_gone_stops_and_says_why(short, killed_viewer):
    scenario, robot = short
    session = kb.JogSession(scenario, robot)
    master, slave = os.openpty()
    out = io.StringIO()
    try:
        os.write(master, b"d")  # jogging when the view goes
        start = time.monotonic()
        with pytest.raises(kb.ViewLostError, match="browser view is gone") as raised:
            kb.run_keyboard(session, kb.Keyboard(), fd=slave, out=out, viewer=killed_viewer)
        assert time.monotonic() - start < 10.0
        assert "exit code -9" in str(raised.value) and "stopped" in str(raised.value)
        assert "\n" not in str(raised.value)  # one line
        attributes = termios.tcgetattr(slave)
        assert attributes[3] & termios.ECHO and attributes[3] & termios.ICANON  # restored
        assert out.getvalue().endswith("\x1b[?25h\n")  # the cursor shown again
    finally:
        os.close(master)
        os.close(slave)
    time_then = session.time
    assert time_then < 1.0  # it stopped at once, not after jogging on


def test_a_keyboard_jog_keeps_its_pace_while_its_view_is_jammed_then_stops(short, full_robot):
    """The server stopped (SIGSTOP) under a running keyboard JOG: the control loop keeps
    the wall clock's pace (it never waits for the view), and stops once the view's
    timeout has passed, saying why."""
    scenario, robot = short
    session = kb.JogSession(scenario, robot)
    session.step(np.zeros(4))  # numba compiles the step here, not in the timed loop
    jogged_before = session.time
    viewer = RobinViewer(full_robot, R, verbose=False, timeout=0.5)
    master, slave = os.openpty()
    pid = viewer.server.pid
    try:
        os.kill(pid, signal.SIGSTOP)
        start = time.monotonic()
        with pytest.raises(kb.ViewLostError, match=r"did not answer within 0\.5 s"):
            kb.run_keyboard(session, kb.Keyboard(), fd=slave, out=io.StringIO(), viewer=viewer)
        elapsed = time.monotonic() - start
    finally:
        os.kill(pid, signal.SIGCONT)
        viewer.close()
        os.close(master)
        os.close(slave)
    assert 0.45 < elapsed < 30.0, elapsed
    # a loop that waited for the view would have stood still (it catches up 0.1 s at most)
    jogged = session.time - jogged_before
    assert jogged > 0.3 * elapsed, (jogged, elapsed)


def test_a_headless_script_goes_on_when_the_view_is_gone_said_once(short, killed_viewer):
    scenario, robot = short
    player = kb.ScriptPlayer(scenario, robot)
    out = io.StringIO()
    run = kb.play_live(player, killed_viewer, out=out)
    assert player.done
    assert run.times[-1] == pytest.approx(len(player.commands) * scenario.dt)
    assert out.getvalue().count("browser view is gone") == 1
    assert "the script goes on without it" in out.getvalue()


def _find_server(pid: int) -> int:
    """The MeshCat server child of process ``pid`` (a python -c child)."""
    for child in _children(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes()
        except FileNotFoundError:
            continue
        if b"LoopbackBridge" in command:
            return child
    raise AssertionError(f"no server child of {pid}")


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc")
def test_jog_demo_stops_with_one_line_when_its_server_is_killed():
    child = pexpect.spawn(
        sys.executable,
        [str(SCRIPT)],
        dimensions=(24, 200),
        encoding="utf-8",
        timeout=120,
        cwd=str(ROOT),
    )
    try:
        child.expect(r"robin_pin viewer: http://127\.0\.0\.1:\d+/static/")
        child.expect(r"\[dev\] l=")
        server = _find_server(child.pid)
        os.kill(server, signal.SIGKILL)
        child.expect(pexpect.EOF)
        text = child.before
        child.close()
    finally:
        child.close(force=True)
    assert child.exitstatus == 1, text[-500:]
    lines = [line for line in text.splitlines() if "browser view is gone" in line]
    assert len(lines) == 1, text[-1000:]
    assert "keyboard JOG stopped" in lines[0] and "exit code -9" in lines[0]
    assert "\x1b[?25h" in text  # the terminal restored
    assert "Traceback" not in text


# --------------------------------------------------------------------------- Ctrl-\


def test_sigquit_in_cbreak_restores_the_terminal_and_interrupts():
    master, slave = os.openpty()
    try:
        before = termios.tcgetattr(slave)
        with pytest.raises(KeyboardInterrupt, match="SIGQUIT"), kb.cbreak(slave, io.StringIO()):
            assert not termios.tcgetattr(slave)[3] & termios.ECHO
            # (checked first: the default action would end this test run on the spot)
            assert signal.getsignal(signal.SIGQUIT) not in (signal.SIG_DFL, signal.SIG_IGN)
            os.kill(os.getpid(), signal.SIGQUIT)
            time.sleep(5.0)  # interrupted long before
        assert termios.tcgetattr(slave) == before
    finally:
        os.close(master)
        os.close(slave)
    assert signal.getsignal(signal.SIGQUIT) == signal.SIG_DFL  # handed back


def test_ctrl_backslash_ends_the_keyboard_jog_with_the_terminal_restored(tmp_path):
    """Ctrl-\\ (SIGQUIT) in jog_demo: one line, exit status 130, the run kept, and the
    shell's terminal echoes again (stty run after it in the same terminal)."""
    out = tmp_path / "out"
    command = f"{sys.executable} {SCRIPT} --no-viewer --out {out}; echo exit=$?; stty -a"
    child = pexpect.spawn(
        "/bin/bash", ["-c", command], dimensions=(24, 200), encoding="utf-8", timeout=120
    )
    try:
        child.expect(r"\[dev\] l=")
        child.sendcontrol("\\")
        child.expect(r"exit=(\d+)")
        status = int(child.match.group(1))
        before = child.before
        child.expect(pexpect.EOF)
        settings = child.before
        child.close()
    finally:
        child.close(force=True)
    assert status == 130, before[-500:]
    assert "interrupted" in before and "Traceback" not in before
    assert "\x1b[?25h" in before  # the cursor shown again
    assert re.search(r"(?<![-\w])echo\b", settings), settings
    assert re.search(r"(?<![-\w])icanon\b", settings), settings
    assert (out / "trajectory.csv").is_file()


# --------------------------------------------------------------------------- settings


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"pipe_length": 1e308}, "pipe_length"),
        ({"pipe_length": 1e-4}, "pipe_length"),
        ({"pipe_length": -1.0}, "pipe_length"),
        ({"pipe_length": "1.5"}, "pipe_length"),
        ({"branch_length": 100.0}, "branch_length"),
        ({"branch_length": 0.0}, "branch_length"),
        ({"view_gap": -0.1}, "view_gap"),
        ({"view_gap": 1e6}, "view_gap"),
        ({"view_gap": math.inf}, "view_gap"),
        ({"h_star": 1e308}, "h_star"),
        ({"pipe_centre": 1e308}, "pipe_centre"),
        ({"pipe_centre": math.nan}, "pipe_centre"),
        ({"pipe_radius": 1e308}, "radius"),
        ({"trail_length": 10**9}, "trail_length"),
        ({"trail_length": 1}, "trail_length"),
        ({"trail_length": True}, "trail_length"),
        ({"trail_length": 2.5}, "trail_length"),
        ({"timeout": 0.0}, "timeout"),
        ({"timeout": 1e9}, "timeout"),
        ({"timeout": math.nan}, "timeout"),
        ({"open_browser": "yes"}, "open_browser"),
        ({"verbose": 1}, "verbose"),
        ({"server": object()}, "server"),
    ],
)
def test_viewer_settings_out_of_range_raise_before_starting_a_server(full_robot, options, match):
    before = _children(os.getpid())
    with pytest.raises(robin_pin.ParameterError, match=match):
        RobinViewer(full_robot, **{"verbose": False, **options})
    assert _children(os.getpid()) <= before


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": 1e-9}, "dt"),
        ({"dt": 10.0}, "dt"),
        ({"dt": math.nan}, "dt"),
        ({"dt": True}, "dt"),
        ({"dt": 0.05, "repetitions": 0}, "repetitions"),
        ({"dt": 0.05, "repetitions": 10**12}, "repetitions"),
        ({"dt": 0.05, "repetitions": 1.5}, "repetitions"),
        ({"dt": 0.05, "play": "yes"}, "play"),
    ],
)
def test_animation_settings_out_of_range_raise(shared_viewer, kwargs, match):
    robot, viewer = shared_viewer
    with pytest.raises(robin_pin.ParameterError, match=match):
        viewer.animate([robot.q0, robot.q0], **kwargs)
    viewer.display(robot.q0)  # still usable


@pytest.mark.parametrize("timeout", [0.0, -1.0, 1e9, math.nan, "30"])
def test_server_timeout_out_of_range_raises(timeout):
    with pytest.raises(robin_pin.ParameterError, match="timeout"):
        MeshcatServer(timeout=timeout)


def test_a_stopped_server_given_to_a_viewer_is_refused(full_robot):
    server = MeshcatServer()
    server.close()
    with pytest.raises(ViewerError, match="not running"):
        RobinViewer(full_robot, R, server=server, verbose=False)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"key_delay": 1e308}, "key_delay"),
        ({"key_delay": 0.0}, "key_delay"),
        ({"key_delay": -1.0}, "key_delay"),
        ({"key_delay": math.nan}, "key_delay"),
        ({"key_delay": "0.6"}, "key_delay"),
        ({"key_delay": True}, "key_delay"),
        ({"key_timeout": 1e-9}, "key_timeout"),
        ({"key_timeout": math.inf}, "key_timeout"),
        ({"speed": True}, "speed"),
        ({"speed": 3.0}, "speed"),
        ({"mode": ["developed_view"]}, "mode"),
    ],
)
def test_keyboard_settings_out_of_range_raise(kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        kb.Keyboard(**kwargs)


@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf, "1.0", None, True, 1j])
def test_key_times_must_be_finite_numbers(t):
    keys = kb.Keyboard()
    for call in (lambda: keys.press("d", t), lambda: keys.command(t), lambda: keys.held(t)):
        with pytest.raises(robin_pin.ParameterError, match="key time"):
            call()
    assert keys.press("d", 1.0) == "jog"  # still usable


def test_keys_must_be_key_names():
    keys = kb.Keyboard()
    for key in (5, b"d", None):
        with pytest.raises(robin_pin.ParameterError, match="key"):
            keys.press(key, 0.0)


def test_status_width_must_be_an_integer(short):
    scenario, robot = short
    status = kb.JogSession(scenario, robot).status(kb.Keyboard(), 0.0)
    for width in ("40", 40.5, True):
        with pytest.raises(robin_pin.ParameterError, match="width"):
            status.line(width)
    assert len(status.line(40)) == 40
