"""The console page in a real headless browser (issue 14, item 1): its numbers are the
controller's, the JOG from the page's keys, its press-and-hold buttons and a (stubbed)
gamepad, the latched stop, one holder of control, the page and socket refused without the
token, the banner when the program ends, and the demo program used from the page alone.

The keyboard JOG runs as the demo runs it (:func:`robin_pin.ui.run_keyboard`, here on a
pseudo-terminal in a thread). Nothing here times the 0.1 s stale stop (tests/test_console.py
does, on the controller's clock): the waits below wait for a state, with generous timeouts.
Skipped when the browser is absent, unless CI is set.
"""

from __future__ import annotations

import http.client
import io
import os
import re
import signal
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pexpect
import pytest
from test_viewer_browser import browser  # noqa: F401 - the module's browser fixture

import robin_pin
from robin_pin.keyboard import JogSession, Keyboard, ViewLostError, parse_status, run_keyboard
from robin_pin.ui import terminal
from robin_pin.viewer import RobinViewer

#: programs, pseudo-terminals, a browser or a long run: pytest -m integration
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
VIEWPORT = {"width": 800, "height": 480}
#: The page has its setup and a state (and so its number).
READY = "() => window.robinConsole && robinConsole.setup !== null && robinConsole.state !== null"
STATE = "() => robinConsole.state"
#: The angle [deg] between each inlet's branch and the camera, round the pipe's axis.
INLET_ANGLES = """() => {
  const THREE = MeshCat.THREE, find = (path) => viewer.scene_tree.find(path).object;
  const flat = (v) => new THREE.Vector2(v.x, v.z);  // three.js: y is up, the pipe's axis
  const axis = flat(find(["meshcat", "robin", "pipe", "main", "<object>"])
    .getWorldPosition(new THREE.Vector3()));
  const camera = flat(viewer.camera.getWorldPosition(new THREE.Vector3())).sub(axis);
  return robinConsole.setup.scene.inlets.map((_, j) => {
    const branch = flat(find(["meshcat", "robin", "obstacles", String(j), "branch", "<object>"])
      .getWorldPosition(new THREE.Vector3())).sub(axis);
    const cosine = branch.dot(camera) / branch.length() / camera.length();
    return THREE.MathUtils.radToDeg(Math.acos(cosine));
  });
}"""
#: A stubbed gamepad (the Gamepad API's standard mapping), driven through window.pad.
GAMEPAD = """
window.pad = {id: "stub pad", index: 0, connected: true, mapping: "standard", timestamp: 0,
  axes: [0, 0, 0, 0],
  buttons: Array.from({length: 17}, () => ({pressed: false, touched: false, value: 0}))};
Object.defineProperty(navigator, "getGamepads", {value: () => [window.pad]});
"""


def _wait(predicate, timeout: float = 15.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what or predicate}"
        time.sleep(0.01)


class Live:
    """A keyboard JOG of the seed scenario with its viewer and console, run by
    :func:`run_keyboard` on a pseudo-terminal in a thread (as the demo runs it)."""

    def __init__(self, scenario, robot) -> None:
        self.session = JogSession(scenario, robot)
        self.monitor = scenario.controller(robot)  # the test's own: no data shared
        # a loaded machine may hold the server up for a while: the view is not gone yet
        self.viewer = RobinViewer(
            robot, scenario.pipe_radius, scenario.obstacles, 0.08, verbose=False, timeout=10.0
        )
        self.console = self.viewer.console(self.session, verbose=False)
        self.keys = Keyboard(remote=self.console)
        self.out = io.StringIO()
        self.master, self.slave = os.openpty()
        self.error: BaseException | None = None
        self.closed = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            run_keyboard(self.session, self.keys, fd=self.slave, out=self.out, viewer=self.viewer)
        except BaseException as error:  # raised again by close()
            self.error = error

    def coordinates(self) -> np.ndarray:
        """l, z, h [m], alpha, tilt [rad] of the probe now."""
        return self.monitor.task_coordinates(self.session.q)

    def close(self) -> None:
        """Quit (the terminal's ``x``) and close the viewer; the loop's error raised again.
        Idempotent."""
        if self.closed:
            return
        self.closed = True
        if self.thread.is_alive():
            os.write(self.master, b"x")  # the terminal's quit
            self.thread.join(10.0)
        self.viewer.close()
        os.close(self.master)
        os.close(self.slave)
        assert not self.thread.is_alive()
        if self.error is not None:
            raise self.error


@pytest.fixture(scope="module")
def seed():
    scenario = robin_pin.load_scenario("seed")
    return scenario, scenario.load_robot()


@pytest.fixture(scope="module")
def live(seed):
    """The live JOG of the tests; its scene is redrawn 4 times a second, not 25 (software
    WebGL draws every frame on every page: the machine's cores are the tests' too)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(terminal, "DISPLAY_PERIOD", 0.25)
        jog = Live(*seed)
        yield jog
        jog.close()


def _open(chromium, url: str, errors: list[str]):
    """A page of the console at ``url`` in a browser context of its own, with a stubbed
    gamepad, its errors (page errors, console errors: a refused resource, a CSP violation)
    recorded into ``errors``; returned once it has its setup and a state."""
    context = chromium.new_context(viewport=VIEWPORT)
    page = context.new_page()
    page.on("pageerror", lambda error: errors.append(f"page error: {error}"))
    page.on("console", lambda m: errors.append(f"console: {m.text}") if m.type == "error" else None)
    page.add_init_script(GAMEPAD)
    page.goto(url)
    page.wait_for_function(READY)
    return page


@pytest.fixture(scope="module")
def operator(browser, live):  # noqa: F811 - the fixture imported above
    """The operator's page of the live JOG, shared by the tests (a page load is costly in
    software WebGL); no error is allowed in it."""
    errors: list[str] = []
    page = _open(browser, live.console.url, errors)
    page.errors = errors
    yield page
    page.context.close()


@pytest.fixture
def pages(browser, operator):  # noqa: F811 - the fixture imported above
    """More pages, each in its own browser context, closed after the test; no page error
    and no console error is allowed in them nor in the operator's page."""
    contexts, errors = [], []

    def open_page(url: str):
        page = _open(browser, url, errors)
        contexts.append(page.context)
        return page

    open_page.errors = errors  # a test takes out the errors it provokes
    yield open_page
    for context in contexts:
        context.close()
    assert not errors + operator.errors, errors + operator.errors


def _take_control(page) -> str:
    """Take control with the page's button (unless it has it); its input ("page N")."""
    if not page.is_disabled("#take-page"):
        page.click("#take-page")
    holder = f"page {page.evaluate('() => robinConsole.page')}"
    page.wait_for_function(f"() => robinConsole.state.holder === {holder!r}")
    return holder


def _number(page, name: str) -> float:
    return float(page.text_content(f"#v-{name}"))


def _stopped(page, live: Live) -> None:
    """The keyboard's command is zero, and then the page says so."""
    _wait(lambda: not live.keys.command(time.monotonic()).any(), what="the JOG stopping")
    since = live.session.time
    page.wait_for_function(
        f"() => robinConsole.state.time >= {since} && "
        "robinConsole.state.command.every(v => v === 0)"
    )


# --------------------------------------------------------------------------- reading


def test_the_page_shows_the_controllers_numbers_and_the_terminals_words(live, operator, pages):
    page = operator
    page.wait_for_function("() => robinConsole.state.holder === 'terminal'")
    # nobody jogs: the page's numbers (mm, deg) are the controller's to their precision
    x = live.coordinates()
    shown = {name: _number(page, name) for name in ("l", "z", "h", "alpha", "tilt")}
    for name, value in zip(("l", "z", "h"), x[:3], strict=True):
        assert shown[name] == pytest.approx(1000 * value, abs=0.051), name
    for name, value in zip(("alpha", "tilt"), x[3:5], strict=True):
        assert shown[name] == pytest.approx(np.degrees(value), abs=0.0051), name
    # and the terminal's status line says the same (to both precisions), in the same words
    terminal = parse_status(live.out.getvalue())
    assert terminal is not None
    for name in ("l", "z", "h"):  # 0.05 mm on the page, 0.05 mm (1e-4 m) on the terminal
        assert shown[name] == pytest.approx(1000 * terminal[name], abs=0.101)
    assert np.radians(shown["alpha"]) == pytest.approx(
        terminal["alpha"], abs=np.radians(0.005) + 5e-5
    )
    line, words = page.evaluate(  # of one state message
        """() => [document.getElementById("line").textContent,
                  [...document.querySelectorAll("#warnings .chip code")].map(c => c.textContent)]"""
    )
    assert parse_status(line)["clr"] == pytest.approx(terminal["clr"], abs=0.0011)
    assert [w.split("=")[0] for w in words] == ["lim", "3d", "clr", "smin"]
    assert all(f" {word}" in line for word in words)  # the status line's own words
    assert page.text_content("#mode") == "dev" and page.text_content("#null-space") == "on"
    assert page.text_content("#holder") == "terminal"
    # the developed view: the inlets labelled on the sheet and in the 3D scene
    assert page.locator("#sheet .inlet-name").all_text_contents() == ["inlet_0", "inlet_1"]
    page.wait_for_function(
        "() => [...document.querySelectorAll('#labels div')].filter(d => !d.hidden).length === 3"
    )
    # the default camera sees every inlet's branch from its side of the pipe, not edge-on
    assert all(angle < 60.0 for angle in page.evaluate(INLET_ANGLES)), page.evaluate(INLET_ANGLES)


# --------------------------------------------------------------------------- jogging


def test_holding_a_key_in_the_page_jogs_and_releasing_it_stops(live, operator, pages):
    page = operator
    _take_control(page)
    l0 = live.coordinates()[0]
    page.keyboard.down("d")
    _wait(lambda: live.coordinates()[0] > l0 + 0.005, what="the probe moving in +l")
    page.wait_for_function("() => robinConsole.state.jog.startsWith('+l')")
    page.keyboard.up("d")
    _stopped(page, live)
    l1 = live.coordinates()[0]
    page.wait_for_timeout(300)  # a JOG still on would go 15 mm further
    assert abs(live.coordinates()[0] - l1) < 0.002
    # the page's numbers follow
    page.wait_for_function(
        f"() => Math.abs(robinConsole.state.coordinates[0] - {live.coordinates()[0]}) < 1e-4"
    )


def test_holding_an_on_screen_button_jogs_and_releasing_it_stops(live, operator, pages):
    page = operator
    _take_control(page)
    z0 = live.coordinates()[1]
    button = page.locator("#axes button[data-jog='w']")
    button.hover()
    page.mouse.down()
    _wait(lambda: live.coordinates()[1] > z0 + 0.005, what="the probe moving in +z")
    page.wait_for_function("() => robinConsole.state.jog.startsWith('+z')")
    page.mouse.up()
    _stopped(page, live)


def test_a_gamepad_jogs_while_its_dead_man_button_is_held(live, operator, pages):
    page = operator
    number = page.evaluate("() => robinConsole.page")
    page.evaluate("() => { pad.buttons[9].pressed = true; }")  # Start: take control
    page.wait_for_function(f"() => robinConsole.state.holder === 'gamepad {number}'")
    page.evaluate("() => { pad.buttons[9].pressed = false; pad.axes[0] = 1.0; }")
    page.wait_for_timeout(150)  # the stick alone (no dead-man) moves nothing
    assert not any(page.evaluate(STATE)["command"])
    assert not live.keys.command(time.monotonic()).any()
    l0 = live.coordinates()[0]
    page.evaluate("() => { pad.buttons[4].pressed = true; }")  # the dead-man button
    _wait(lambda: live.coordinates()[0] > l0 + 0.005, what="the gamepad jogging +l")
    page.evaluate("() => { pad.buttons[4].pressed = false; }")  # released: stops
    _stopped(page, live)
    assert page.evaluate("() => pad.axes[0]") == 1.0  # though the stick is still pushed
    page.evaluate("() => { pad.buttons[1].pressed = true; }")  # B: the latched stop
    page.wait_for_function(f"() => robinConsole.state.latched === 'gamepad {number}'")
    page.click("#enable")
    page.wait_for_function("() => robinConsole.state.latched === null")


def test_one_holder_every_page_can_stop_and_the_stop_stays_latched(live, operator, pages):
    other = pages(live.console.url)
    holder = _take_control(operator)
    other.wait_for_function(f"() => robinConsole.state.holder === {holder!r}")
    assert "control: " + other.text_content("#holder") == f"control: {holder}"
    assert other.locator("#axes button").first.is_disabled()
    other.keyboard.down("d")  # not the holder: nothing moves
    other.wait_for_timeout(150)
    other.keyboard.up("d")
    assert not any(other.evaluate(STATE)["command"])
    assert not live.keys.command(time.monotonic()).any()
    other.click("#stop")  # but it can stop, and the stop stays
    number = other.evaluate("() => robinConsole.page")
    operator.wait_for_function(f"() => robinConsole.state.latched === 'page {number}'")
    assert operator.is_visible("#latch") and "STOPPED" in operator.text_content("#latch")
    operator.keyboard.down("d")
    operator.wait_for_timeout(150)
    assert not any(operator.evaluate(STATE)["command"])  # latched: no motion
    assert not live.keys.command(time.monotonic()).any()
    assert operator.evaluate(STATE)["jog"] == "STOP"
    operator.keyboard.up("d")
    assert other.is_disabled("#enable")  # re-enabling is the holder's
    operator.click("#enable")
    operator.wait_for_function("() => robinConsole.state.latched === null")
    l0 = live.coordinates()[0]
    operator.keyboard.down("d")
    _wait(lambda: live.coordinates()[0] > l0 + 0.003, what="jogging again")
    operator.keyboard.up("d")
    _stopped(operator, live)
    os.write(live.master, b"c")  # the terminal takes control back, explicitly
    operator.wait_for_function("() => robinConsole.state.holder === 'terminal'")


# --------------------------------------------------------------------------- guarded


def _upgrade(port: int, path: str, origin: str | None) -> int:
    """The HTTP status of a websocket upgrade request to ``path``."""
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: 127.0.0.1:{port}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
    ]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port), timeout=5.0) as connection:
        connection.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        answer = connection.recv(4096).decode(errors="replace")
    return int(answer.split()[1])


def test_the_page_and_its_socket_refuse_requests_without_the_token(live, operator, pages):
    url = live.console.url
    port = int(re.search(r":(\d+)/", url).group(1))
    token = url.rsplit("=", 1)[1]
    own = f"http://127.0.0.1:{port}"
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=5.0)
    wrong = token[:-1] + ("1" if token[-1] == "0" else "0")
    for path in ("/console", "/console?token=", f"/console?token={wrong}"):
        connection.request("GET", path)
        answer = connection.getresponse()
        answer.read()
        assert answer.status == 403, path
    connection.request("GET", f"/console?token={token}")
    answer = connection.getresponse()
    assert answer.status == 200 and b"ROBIN console" in answer.read()
    assert "frame-ancestors 'none'" in answer.getheader("Content-Security-Policy")
    assert answer.getheader("Referrer-Policy") == "no-referrer"
    connection.close()
    socket_path = "/console/socket?token="
    assert _upgrade(port, socket_path, own) == 403  # no token
    assert _upgrade(port, socket_path + "0" * len(token), own) == 403  # a wrong one
    assert _upgrade(port, socket_path + token, "http://evil.example") == 403  # a foreign page
    assert _upgrade(port, socket_path + token, None) == 403  # no Origin at all
    assert _upgrade(port, socket_path + token, own) == 101
    # in the browser too: a socket of the page's own origin without the token never opens
    opened = operator.evaluate(
        """() => new Promise(done => {
            const ws = new WebSocket(`ws://${location.host}/console/socket`);
            ws.onopen = () => done(true);
            ws.onclose = () => done(false);
        })"""
    )
    assert opened is False
    refused = [e for e in operator.errors if "/console/socket' failed" in e and "403" in e]
    assert len(refused) == 1  # the browser's own report of the refusal, and nothing else
    operator.errors.remove(refused[0])


# --------------------------------------------------------------------------- the end


def test_the_banner_appears_when_the_program_ends(live, operator, pages):
    """The last test of the live JOG: the terminal quits it, the viewer closes."""
    live.close()
    operator.wait_for_function("() => robinConsole.ended !== null")
    assert operator.is_visible("#banner")
    assert operator.text_content("#banner-title") == "Program ended"
    assert "the program ended" in operator.text_content("#banner-text").lower()
    assert operator.is_disabled("#take-page") and operator.is_disabled("#stop")


def test_the_banner_says_disconnected_when_the_server_is_gone(seed, pages):
    lost = Live(*seed)
    try:
        page = pages(lost.console.url)
        os.kill(lost.viewer.server.pid, signal.SIGKILL)
        page.wait_for_function("() => robinConsole.ended !== null")
        assert page.text_content("#banner-title") == "Disconnected"
        assert "connection to the program was lost" in page.text_content("#banner-text")
        lost.thread.join(10.0)  # and the JOG stopped with its view, by itself
        assert isinstance(lost.error, ViewLostError), lost.error
        lost.error = None
    finally:
        lost.close()


@pytest.mark.skipif(sys.platform != "linux", reason="a pseudo-terminal and /proc")
def test_the_demo_is_used_from_its_console_page_alone(pages):
    """scripts/jog_demo.py in a terminal, used from the page only: read, jog, quit."""
    child = pexpect.spawn(
        sys.executable,
        [str(ROOT / "scripts" / "jog_demo.py")],
        dimensions=(24, 200),
        encoding="utf-8",
        timeout=60,
        cwd=str(ROOT),
    )
    try:
        child.expect(r"robin_pin console: (http://127\.0\.0\.1:\d+/console\?token=\w+)")
        url = child.match.group(1)
        child.expect(r"\[dev\] l=")
        page = pages(url)
        _take_control(page)
        l0 = page.evaluate(STATE)["coordinates"][0]
        page.keyboard.down("d")
        page.wait_for_function(f"() => robinConsole.state.coordinates[0] > {l0} + 0.005")
        page.keyboard.up("d")
        page.wait_for_function("() => robinConsole.state.command.every(v => v === 0)")
        page.click("#pad button[data-key='x']")  # quit
        page.wait_for_function("() => robinConsole.ended === 'ended'")
        assert page.is_visible("#banner") and page.text_content("#banner-title") == (
            "Program ended"
        )
        child.expect(pexpect.EOF)
        text = child.before
        child.close()
    finally:
        child.close(force=True)
    assert child.exitstatus == 0, text[-800:]
    assert "keyboard JOG on scenario seed" in text
