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
import random
import re
import signal
import socket
import struct
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import numpy as np
import pexpect
import pytest
import umsgpack
import zmq

import robin_pin
from robin_pin import keyboard as kb
from robin_pin.viewer import MeshcatServer, RobinViewer, ViewerError, channel, process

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
    """The MeshCat server child of process ``pid`` (running the server's program)."""
    for child in _children(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes()
        except FileNotFoundError:
            continue
        if str(process.SERVER_PROGRAM).encode() in command.split(b"\0"):
            return child
    raise AssertionError(f"no server child of {pid}")


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc")
@pytest.mark.integration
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


# --------------------------------------------------------------------------- pages


def _open_page(port: int, receive_buffer: int | None = None) -> socket.socket:
    """A raw websocket to the server (a page that reads only what the test reads)."""
    page = socket.socket()
    if receive_buffer is not None:
        page.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
    page.connect(("127.0.0.1", port))
    lines = ["GET / HTTP/1.1", f"Host: 127.0.0.1:{port}"]
    lines += [f"{key}: {value}" for key, value in WEBSOCKET.items()]
    page.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
    return page


def _reset(page: socket.socket) -> None:
    """Close with a TCP reset and no websocket close frame (a crashed tab, a dropped ssh
    tunnel: the kernel resets a connection closed with unread data)."""
    page.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    page.close()


def _read_for(page: socket.socket, seconds: float) -> bytes:
    """What the page receives in ``seconds`` (b"" at the end if the server closed it)."""
    data = b""
    end = time.monotonic() + seconds
    page.settimeout(0.02)
    while time.monotonic() < end:
        try:
            chunk = page.recv(1 << 20)
        except TimeoutError:
            continue
        except OSError:
            break
        if not chunk:
            break
        data += chunk
    return data


def _until_closed(page: socket.socket, timeout: float) -> bytes | None:
    """What the server sent ``page`` (its first 64 kB) if it closes it within ``timeout``
    s, else None."""
    data = b""
    end = time.monotonic() + timeout
    page.settimeout(0.05)
    while time.monotonic() < end:
        try:
            chunk = page.recv(1 << 20)
        except TimeoutError:
            continue
        except OSError:
            return data
        if not chunk:
            return data
        data = (data + chunk)[: 1 << 16]
    return None


def _websocket_messages(stream: bytes) -> list[bytes]:
    """The binary messages of a server's websocket stream (after its HTTP answer)."""
    stream = stream[stream.index(b"\r\n\r\n") + 4 :]
    messages, i = [], 0
    while i + 2 <= len(stream):
        length, i0 = stream[i + 1] & 0x7F, i + 2
        if length == 126:
            length, i0 = struct.unpack(">H", stream[i + 2 : i + 4])[0], i + 4
        elif length == 127:
            length, i0 = struct.unpack(">Q", stream[i + 2 : i + 10])[0], i + 10
        if i0 + length > len(stream):
            break
        if stream[i] & 0x0F == 0x2:
            messages.append(stream[i0 : i0 + length])
        i = i0 + length
    return messages


def _rss_mb(pid: int) -> float:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(status.split("VmRSS:")[1].split()[0]) / 1024.0


class _Jog:
    """display() 25 times a second in a thread, as the keyboard JOG does."""

    def __init__(self, viewer: RobinViewer, robot) -> None:
        self.viewer, self.robot = viewer, robot
        self.times: list[float] = []
        self.raised: Exception | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            start = time.perf_counter()
            try:
                self.viewer.display(_moved(self.robot, k % 50))
            except Exception as error:
                self.raised = error
                return
            self.times.append(time.perf_counter() - start)
            k += 1
            time.sleep(0.04)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10.0)


def test_pages_that_vanish_without_a_close_frame_do_not_end_the_view(full_robot):
    """A page whose connection ends without a websocket close frame (a crashed tab, a
    dropped ssh tunnel) while frames are being sent: the server drops it and answers the
    frame; the view goes on (the server's write error was taken for the view being gone)."""
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        port = _web_port(viewer)
        jog = _Jog(viewer, full_robot)
        try:
            for _ in range(10):
                page = _open_page(port)
                assert _read_for(page, 0.5).startswith(b"HTTP/1.1 101")
                _reset(page)
            # and twice a real client process that dies (tornado's websocket client)
            source = (
                "import asyncio, os, sys, time\n"
                "from tornado.websocket import websocket_connect\n"
                "async def main():\n"
                "    ws = await websocket_connect(sys.argv[1])\n"
                "    end = time.monotonic() + 0.5\n"
                "    while time.monotonic() < end:\n"
                "        try:\n"
                "            await asyncio.wait_for(ws.read_message(), 0.05)\n"
                "        except asyncio.TimeoutError:\n"
                "            pass\n"
                "    os._exit(0)\n"
                "asyncio.run(main())\n"
            )
            for _ in range(2):
                subprocess.run(
                    [sys.executable, "-c", source, f"ws://127.0.0.1:{port}/"],
                    check=True,
                    timeout=60,
                )
            sent = viewer.frames_sent
            assert _wait(lambda: viewer.frames_sent >= sent + 5, 10.0)
        finally:
            jog.stop()
        assert jog.raised is None, jog.raised
        assert viewer.error is None
        assert max(jog.times) < NO_WAIT
        viewer.display(full_robot.q0)  # still there, and a page opened now gets the scene
        page = _open_page(port)
        try:
            assert len(_websocket_messages(_read_for(page, 1.0))) > 100
        finally:
            page.close()


def test_pages_that_never_read_are_closed_and_the_view_goes_on(full_robot, monkeypatch):
    """300 pages that never read: at most MAX_PAGES are served (the others get 503 and
    are closed at once), those fall behind and are closed after PAGE_STALE s; the server's
    memory stays bounded and it keeps answering the JOG (it wrote every frame to every page
    before, a few frames a second); resetting all of them then does not end the view."""
    monkeypatch.setattr(process, "PAGE_STALE", 2.0)
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        port, pid = _web_port(viewer), viewer.server.pid
        rss_before = _rss_mb(pid)
        jog = _Jog(viewer, full_robot)
        pages = []
        try:
            pages = [_open_page(port, receive_buffer=4096) for _ in range(300)]
            sent, start = viewer.frames_sent, time.monotonic()
            time.sleep(4.0)
            rate = (viewer.frames_sent - sent) / (time.monotonic() - start)
            rss = _rss_mb(pid)
            assert rate > 10.0, rate  # the JOG's 25 Hz frames are answered
            time.sleep(3.0)  # the pages served fell behind (they read nothing): closed
            deadline, answers = time.monotonic() + 30.0, []
            for i, page in enumerate(pages):
                answers.append(_until_closed(page, deadline - time.monotonic()))
                assert answers[-1] is not None, f"page {i} still open"
            served = sum(a.startswith(b"HTTP/1.1 101") for a in answers)
            refused = sum(a.startswith(b"HTTP/1.1 503") for a in answers)
            assert served <= process.MAX_PAGES and served + refused == 300
            for page in pages:
                _reset(page)
            pages = []
            sent = viewer.frames_sent
            assert _wait(lambda: viewer.frames_sent >= sent + 5, 10.0)
        finally:
            jog.stop()
            for page in pages:
                page.close()
        assert jog.raised is None, jog.raised
        assert viewer.error is None
        assert max(jog.times) < NO_WAIT
        assert rss - rss_before < 200.0, (rss_before, rss)
    print(f"300 stuck pages: {rate:.1f} frames/s, server RSS {rss_before:.0f} -> {rss:.0f} MB")


def test_a_page_that_falls_behind_gets_the_whole_scene_when_it_reads_again(full_robot, monkeypatch):
    """A page that stops reading misses frames (the server holds at most PAGE_LAG for it)
    and, once it has read all it was sent, gets the whole scene again: it ends up with the
    current state, and is not closed while it is behind for less than PAGE_STALE s."""
    monkeypatch.setattr(process, "PAGE_STALE", 30.0)
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        page = _open_page(_web_port(viewer), receive_buffer=4096)
        jog = _Jog(viewer, full_robot)
        try:
            time.sleep(3.0)  # reading nothing for ~75 frames: it falls behind
            stream = _read_for(page, 3.0)
        finally:
            jog.stop()
        stream += _read_for(page, 1.0)
        page.close()
        assert jog.raised is None and viewer.error is None
        commands = [umsgpack.unpackb(m) for m in _websocket_messages(stream)]
        keys = [(c["type"], c["path"]) for c in commands]
        scene = ("set_object", "/meshcat/robin/pipe/main")  # static: sent with the scene only
        assert keys.count(scene) >= 2, keys.count(scene)  # on opening, then again
        first, last = keys.index(scene), len(keys) - 1 - keys[::-1].index(scene)
        probe = ("set_transform", "/meshcat/robin/sheet/probe")
        assert probe in keys[:first] or probe in keys[first:last]  # frames before...
        assert probe in keys[last:]  # ...and after it caught up


# --------------------------------------------------------------------------- big messages


def test_peers_without_the_key_cannot_make_the_server_take_big_messages(full_robot):
    """Big messages from local processes without the key: one-part (4 x 300 MB), many
    parts under the size cap (2 x 20 x 15 MB), with a wrong password, and a raw ZMTP peer
    announcing a 900 MB handshake command. None of it reaches the server (peers log in
    while they connect, a part over MAX_MESSAGE disconnects its sender before it is read):
    the JOG's frames are answered all along (they waited seconds for the copying before)."""
    with RobinViewer(full_robot, R, verbose=False, timeout=0.5) as viewer:
        context = zmq.Context.instance()
        big = memoryview(bytes(300 << 20))
        senders = []
        for password in (None, b"0" * 64):
            dealer = context.socket(zmq.DEALER)
            dealer.setsockopt(zmq.LINGER, 0)
            if password is not None:
                dealer.setsockopt(zmq.PLAIN_USERNAME, b"robin_pin")
                dealer.setsockopt(zmq.PLAIN_PASSWORD, password)
            dealer.connect(viewer.server.zmq_url)
            senders.append(dealer)
        jog = _Jog(viewer, full_robot)
        answers = []
        try:
            parts = [big[i << 20 : (i + 15) << 20] for i in range(0, 300, 15)]
            messages = [(0, [big])] * 4 + [(0, parts)] * 2 + [(1, [big])]
            for sender, data in messages:  # queued, if the link lets them (it is refused)
                with contextlib.suppress(zmq.Again):
                    senders[sender].send_multipart(
                        [b"", b"0" * 64, b"batch", *data], flags=zmq.NOBLOCK, copy=False
                    )
            port = int(viewer.server.zmq_url.rsplit(":", 1)[1])
            raw = socket.create_connection(("127.0.0.1", port))
            raw.settimeout(5.0)
            greeting = b"\xff" + bytes(8) + b"\x7f\x03\x00" + b"PLAIN".ljust(20, b"\0")
            raw.sendall(greeting + bytes(32))
            raw.sendall(b"\x06" + struct.pack(">Q", 900_000_000))  # a long command frame
            taken, chunk = 0, bytes(1 << 20)
            with contextlib.suppress(OSError):
                while taken < 64 << 20:
                    taken += raw.send(chunk)
            raw.close()
            end = time.monotonic() + 4.0
            while time.monotonic() < end:
                start = time.perf_counter()
                viewer._channel.request(b"url")
                answers.append(time.perf_counter() - start)
                time.sleep(0.02)
        finally:
            jog.stop()
            for dealer in senders:
                dealer.close(linger=0)
        assert taken < 64 << 20  # disconnected, not read (what it took: socket buffers)
        assert jog.raised is None, jog.raised
        assert viewer.error is None
        assert max(answers) < 0.25, max(answers)
    print(f"big foreign messages: worst answer {1e3 * max(answers):.1f} ms")


def test_an_animation_longer_than_the_message_cap_is_sent_in_chunks(full_robot):
    """The largest message the viewer sends, a long run's animation, goes in chunks under
    the server's part cap (MAX_MESSAGE, which keeps out big foreign messages)."""
    assert channel.CHUNK < process.MAX_MESSAGE <= 16 << 20
    steps = 1000  # ~6 MB of keyframes: 3 x MAX_MESSAGE
    trajectory = [_moved(full_robot, k % 100) for k in range(steps)]
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        assert viewer.animate(trajectory, 0.05) == steps
        html = viewer.static_html()
        assert len(html) > 3 * process.MAX_MESSAGE
        viewer.display(full_robot.q0)
        assert viewer.error is None


# --------------------------------------------------------------------------- held-up sender


def test_a_server_stopped_at_random_moments_is_reported_within_its_timeout(full_robot):
    """SIGSTOP at random moments (seeded) of display() calls, the sender thread's waits
    also interrupted by signals at random moments (a terminal's SIGWINCH to a program that
    handles it, say: pyzmq starts its own timeouts again then): each time the view is gone
    within timeout + 1 s of the stop (it stayed up for good before, the frame in flight
    waited on with no deadline)."""
    rng = random.Random(20261216)
    timeout = 0.5
    previous = signal.signal(signal.SIGUSR1, lambda *_: None)
    reported = []
    try:
        with MeshcatServer() as server:
            for trial in range(8):
                viewer = RobinViewer(full_robot, R, server=server, verbose=False, timeout=timeout)
                thread = viewer._channel._thread
                stop_at = time.monotonic() + rng.uniform(0.0, 0.6)
                stopped, k = None, 0
                try:
                    while True:
                        now = time.monotonic()
                        if stopped is None and now >= stop_at:
                            os.kill(server.pid, signal.SIGSTOP)
                            stopped = time.monotonic()
                        if stopped is not None and now - stopped > timeout + 5.0:
                            break
                        try:
                            viewer.display(_moved(full_robot, k))
                        except ViewerError:
                            break
                        k += 1
                        for _ in range(rng.randint(0, 4)):
                            time.sleep(rng.uniform(0.0, 0.015))
                            if thread.is_alive():
                                signal.pthread_kill(thread.ident, signal.SIGUSR1)
                    reported.append(time.monotonic() - stopped)
                    assert viewer.error is not None, f"trial {trial}: not reported"
                    assert "did not answer within 0.5 s" in str(viewer.error)
                    assert reported[-1] < timeout + 1.0, (trial, reported)
                finally:
                    os.kill(server.pid, signal.SIGCONT)
                    viewer.close()
    finally:
        signal.signal(signal.SIGUSR1, previous)
    print(f"stopped server reported after {min(reported):.2f} .. {max(reported):.2f} s")


def test_a_sender_thread_that_fails_ends_the_view(full_robot, monkeypatch):
    """Whatever breaks in the sender thread (here: making the request) ends the view,
    said in viewer.error, instead of killing the thread with the frames waited on."""
    with RobinViewer(full_robot, R, verbose=False, timeout=0.5) as viewer:

        def broken(frame):
            raise MemoryError("no memory for the request")

        monkeypatch.setattr(channel, "_batch", broken)
        viewer.display(_moved(full_robot, 1))
        assert _wait(lambda: viewer.error is not None, 1.5)
        assert "MemoryError" in str(viewer.error)
        with pytest.raises(ViewerError, match="MemoryError"):
            viewer.display(full_robot.q0)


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


@pytest.mark.integration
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
    assert 0 < len(status.line(40)) <= 40
