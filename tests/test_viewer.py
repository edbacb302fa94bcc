"""The viewer without a browser: its server listens on loopback only and leaves no process
behind; bad input raises robin_pin errors."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import robin_pin
from robin_pin.plant import Inlet
from robin_pin.viewer import MeshcatServer, RobinViewer, ViewerError

R = robin_pin.default_parameters()["pipe_radius"]
linux_only = pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:  # closed meanwhile
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    return inodes


def _listening(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket of process ``pid`` in the LISTEN state."""
    inodes = _socket_inodes(pid)
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state != "0A" or inode not in inodes:  # 0A: LISTEN
                continue
            address, port = local.split(":")
            raw = bytes.fromhex(address)
            if len(raw) == 4:
                host = ".".join(str(b) for b in reversed(raw))
            else:  # IPv6: four little-endian 32-bit words
                words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                host = b"".join(words).hex()
            out.append((host, int(port, 16)))
    return out


def _gone(pid: int, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
        except FileNotFoundError:
            return True
        if state == "Z":  # a zombie not reaped by its (dead) parent yet has ended too
            return True
        time.sleep(0.05)
    return False


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


@linux_only
def test_server_listens_on_loopback_only(full_robot):
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        pid = viewer.server.pid
        listening = _listening(pid)
        ports = {port for _, port in listening}
        assert len(listening) >= 2, listening  # the ZMQ socket and the web server
        assert all(host == "127.0.0.1" for host, _ in listening), listening
        web_port = int(viewer.url.rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(viewer.server.zmq_url.rsplit(":", 1)[1])
        assert {web_port, zmq_port} <= ports
        assert viewer.url.startswith("http://127.0.0.1:")
    assert _gone(pid)
    assert pid not in _children(os.getpid())


def test_close_ends_the_server_and_is_idempotent(full_robot):
    viewer = RobinViewer(full_robot, R, verbose=False)
    server = viewer.server
    assert server.alive
    viewer.close()
    assert not server.alive
    assert _gone(server.pid)
    viewer.close()
    with pytest.raises(ViewerError):
        viewer.display(full_robot.q0)
    with pytest.raises(ViewerError):
        viewer.static_html()


def test_a_shared_server_outlives_its_viewers(full_robot):
    with MeshcatServer() as server:
        with RobinViewer(full_robot, R, server=server, verbose=False) as viewer:
            viewer.display(full_robot.q0)
        assert server.alive
        with RobinViewer(full_robot, R, server=server, verbose=False) as viewer:
            assert viewer.url == server.web_url
    assert not server.alive


_CHILD = textwrap.dedent(
    """
    import os, sys, robin_pin
    from robin_pin.viewer import RobinViewer
    viewer = RobinViewer(robin_pin.load("full"), verbose=False)
    print(viewer.server.pid, flush=True)
    if sys.argv[1] == "kill":
        os.kill(os.getpid(), 9)
    """
)


@pytest.mark.parametrize("how", ["exit", "kill"])
def test_no_orphan_server_when_the_program_ends(how):
    """A program that ends without closing (normally, or by SIGKILL) leaves no server."""
    result = subprocess.run(
        [sys.executable, "-c", _CHILD, how], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == (0 if how == "exit" else -9), result.stderr
    pid = int(result.stdout.split()[0])
    assert _gone(pid), f"server {pid} still running after its parent ended ({how})"


def test_bad_configurations_raise(full_robot):
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        with pytest.raises(robin_pin.ConfigurationError, match="shape"):
            viewer.display(np.zeros(full_robot.model.nq + 1))
        q = full_robot.q0.copy()
        q[3] = np.nan
        with pytest.raises(robin_pin.ConfigurationError, match="not finite"):
            viewer.display(q)
        with pytest.raises(robin_pin.ConfigurationError, match=r"trajectory\[1\]"):
            viewer.animate([full_robot.q0, q], 0.1)
        with pytest.raises(robin_pin.ConfigurationError, match="empty"):
            viewer.animate([], 0.1)
        with pytest.raises(robin_pin.ParameterError):
            viewer.animate([full_robot.q0], 0.0)
        viewer.display(full_robot.q0)  # still usable


@pytest.mark.parametrize(
    ("options", "error"),
    [
        ({"pipe_radius": -1.0}, robin_pin.ParameterError),
        ({"pipe_radius": float("nan")}, robin_pin.ParameterError),
        ({"pipe_length": 0.0}, robin_pin.ParameterError),
        ({"h_star": -0.1}, robin_pin.ParameterError),
        ({"trail_length": 1}, robin_pin.ParameterError),
        ({"obstacles": [(0.0, 0.0, 0.1)]}, robin_pin.ParameterError),
        ({"points": ("dh_4", "nope")}, robin_pin.FrameError),
        ({"probe": "nope"}, robin_pin.FrameError),
    ],
)
def test_bad_parameters_raise_before_starting_a_server(full_robot, options, error):
    before = set(_children(os.getpid()))
    with pytest.raises(error):
        RobinViewer(full_robot, verbose=False, **options)
    assert set(_children(os.getpid())) <= before


def test_server_host_must_be_loopback():
    for host in ("0.0.0.0", "192.0.2.1", "localhost", "::1"):
        with pytest.raises(robin_pin.ParameterError):
            MeshcatServer(host)


def test_display_returns_the_objective_terms(full_robot):
    placement = full_robot.framePlacement(full_robot.q0, full_robot.model.getFrameId("dh_8"))
    l = R * float(np.arctan2(placement.translation[1], placement.translation[0]))
    on = Inlet(l, float(placement.translation[2]), 0.05)
    with RobinViewer(full_robot, R, [on], h_star=0.08, verbose=False, trail_length=3) as viewer:
        terms = viewer.terms
        assert terms.point_clearance.shape == (5, 1)
        assert terms.point_clearance[2, 0] < 0  # dh_8 is inside
        for k in range(5):
            q = full_robot.q0.copy()
            q[0] += 0.1 * k
            viewer.display(q)
        assert len(viewer._scene.trail) == 3  # bounded
        html = viewer.static_html()
    assert html.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in html
    assert "<script src" not in html and "<link" not in html  # self-contained


def test_no_heading_arrow_when_the_probe_axis_is_radial(full_robot, monkeypatch):
    import robin_pin.viewer.scene as scene_module

    def radial(placement, radius, previous_l=None):
        raise robin_pin.SingularityError("radial z axis")

    with RobinViewer(full_robot, R, verbose=False) as viewer:
        assert viewer._scene.heading_visible
        monkeypatch.setattr(scene_module, "developed_view", radial)
        viewer.display(full_robot.q0)  # draws the probe without its arrow, does not raise
        assert not viewer._scene.heading_visible
        monkeypatch.undo()
        viewer.display(full_robot.q0)
        assert viewer._scene.heading_visible


def _scene(html: str) -> list[dict]:
    """The commands of a static page, decoded."""
    import base64
    import re

    import umsgpack

    payload = html[html.index("var commands = [") :]
    payload = payload[: payload.index("];")]
    return [umsgpack.unpackb(base64.b64decode(c)) for c in re.findall(r'"([^"]+)"', payload)]


def test_a_busy_server_gets_the_newest_frame_and_display_does_not_wait(full_robot):
    """While the server cannot answer (stopped for a moment), displays return at once and
    their frames merge into one pending frame; once it answers, the scene is the last
    configuration's."""
    import signal

    with RobinViewer(full_robot, R, verbose=False, timeout=10.0) as viewer:
        os.kill(viewer.server.pid, signal.SIGSTOP)
        try:
            times = []
            for k in range(10):
                q = full_robot.q0.copy()
                q[0] += 0.05 * k
                start = time.perf_counter()
                viewer.display(q)
                times.append(time.perf_counter() - start)
        finally:
            os.kill(viewer.server.pid, signal.SIGCONT)
        assert max(times) < 1.0, times  # (a waiting display would take the 10 s timeout)
        assert viewer.frames_dropped >= 8
        html = viewer.static_html()  # sends what is pending first
        assert viewer.error is None
        expected = viewer._scene.state(q)["probe_pose"]
    probe = [
        c
        for c in _scene(html)
        if c["type"] == "set_transform" and c["path"] == "/meshcat/robin/sheet/probe"
    ]
    assert len(probe) == 1
    np.testing.assert_allclose(np.reshape(probe[0]["matrix"], (4, 4)).T, expected, atol=1e-6)
