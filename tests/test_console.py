"""The console's logic without a browser (issue 14, item 1): the keyboard as the arbiter of
the JOG's inputs (one holder of control, the latched stop, the other inputs' heartbeat), the
console's messages with a fake link, the 0.1 s stale stop on the controller's own clock
(injected time, the session's), and the default camera.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

import robin_pin
from robin_pin.keyboard import (
    ACTIONS,
    MODES,
    REMOTE_TIMEOUT,
    TERMINAL,
    JogSession,
    Keyboard,
    help_text,
)
from robin_pin.viewer.console import HEARTBEAT, STATE_PERIOD, Console
from robin_pin.viewer.scene import MAX_AZIMUTH, fit_camera, view_azimuth

DEV = "developed_view"
SPEED_L = MODES[DEV].axes[0].speed


# --------------------------------------------------------------------------- the arbiter


def test_the_terminal_holds_control_until_another_input_takes_it():
    keys = Keyboard()
    assert keys.holder == TERMINAL
    assert keys.press("d", 0.0) == "jog"
    assert not keys.remote_jog("page 1", DEV, [0, 1, 0, 0], 0.0)  # not the holder
    np.testing.assert_allclose(keys.command(0.05), [SPEED_L, 0, 0, 0])
    assert keys.remote_key("page 1", "c") == "control"  # taking control is explicit
    assert keys.holder == "page 1"
    assert not keys.command(0.05).any()  # the terminal's held key is dropped
    assert keys.press("d", 0.06) is None  # and its motion keys no longer count
    assert not keys.command(0.07).any()
    assert keys.remote_jog("page 1", DEV, [0, 1, 0, 0], 0.1)
    assert keys.command(0.15)[1] > 0
    assert not keys.remote_jog("page 2", DEV, [1, 0, 0, 0], 0.15)  # one holder at a time
    assert keys.command(0.15)[0] == 0
    assert keys.press("c", 0.16) == "control" and keys.holder == TERMINAL
    assert not keys.command(0.17).any()  # the page's command is dropped with control
    assert keys.poll(0.2) == ["control"]  # what the page's key did, for the JOG loop


def test_a_remote_command_holds_for_the_remote_timeout_after_its_last_message():
    keys = Keyboard()
    keys.remote_key("gamepad 3", "c")
    t = 0.0
    while t < 1.0:  # a heartbeat every 30 ms: no gap
        assert keys.remote_jog("gamepad 3", DEV, [0.5, 0, 0, -1.0], t)
        assert keys.command(t + HEARTBEAT)[0] == pytest.approx(0.5 * SPEED_L)
        t += HEARTBEAT
    last = t - HEARTBEAT
    assert keys.next_deadline() == pytest.approx(last + REMOTE_TIMEOUT)
    assert keys.command(last + REMOTE_TIMEOUT - 1e-9).any()
    assert not keys.command(last + REMOTE_TIMEOUT + 1e-9).any()  # stale: stopped
    np.testing.assert_allclose(
        keys.command(last)[3], -MODES[DEV].axes[3].speed
    )  # a fraction of each axis's speed
    keys.remote_jog("gamepad 3", DEV, [0, 0, 0, 0], last)  # released: at once
    assert not keys.command(last).any()


def test_remote_commands_are_scaled_by_the_speed_factor_and_clipped():
    keys = Keyboard(speed=0.5)
    keys.remote_key("page 1", "c")
    keys.remote_jog("page 1", DEV, [3.0, -2.0, 0.0, 0.0], 0.0)
    np.testing.assert_allclose(keys.command(0.0)[:2], [0.5 * SPEED_L, -0.5 * SPEED_L])
    assert keys.jogging(0.0) == "+l-z@page1"


def test_every_input_can_stop_and_the_latched_stop_stays_until_the_holder_re_enables():
    keys = Keyboard()
    keys.remote_key("page 1", "c")
    keys.remote_jog("page 1", DEV, [1, 0, 0, 0], 0.0)
    assert keys.press(" ", 0.01) == "latch"  # a stop from an input without control latches
    assert keys.latched == TERMINAL and keys.jogging(0.01) == "STOP"
    assert not keys.command(0.02).any()
    assert not keys.remote_jog("page 1", DEV, [1, 0, 0, 0], 0.03)  # stays stopped
    assert not keys.command(0.04).any()
    assert keys.remote_key("page 2", "u") is None  # re-enabling is the holder's
    assert keys.press("u", 0.05) is None
    assert keys.latched == TERMINAL
    assert keys.remote_key("page 1", "u") == "unlatch"
    assert keys.latched is None
    assert keys.remote_jog("page 1", DEV, [1, 0, 0, 0], 0.06)
    assert keys.command(0.06).any()
    assert keys.remote_key("gamepad 2", "esc") == "latch"  # any input latches
    assert not keys.command(0.06).any()
    assert keys.remote_key("page 1", "u") == "unlatch"
    assert keys.remote_key("page 1", " ") == "stop"  # the holder's stop does not latch
    assert keys.latched is None
    keys.press("c", 0.1)
    keys.press("esc", 0.1)  # the terminal's latched stop, as the page's
    assert keys.press("d", 0.11) is None and not keys.command(0.12).any()
    assert keys.press("u", 0.13) == "unlatch"
    assert keys.press("d", 0.14) == "jog" and keys.command(0.15).any()
    assert keys.poll(0.2) == ["control", "unlatch", "latch", "unlatch", "stop"]


def test_only_the_holder_changes_the_settings_and_the_terminal_can_always_quit():
    keys = Keyboard()
    keys.remote_key("page 1", "c")
    assert [keys.press(k, 0.0) for k in "+n02"] == [None] * 4
    assert keys.speed == 1.0 and keys.mode == DEV
    assert keys.press("x", 0.0) == "quit" and keys.press("?", 0.0) == "help"
    assert [keys.remote_key("page 2", k) for k in "+n02x"] == [None] * 5
    assert [keys.remote_key("page 1", k) for k in "+n02x"] == [
        "speed",
        "null_space",
        "reset",
        "mode",
        "quit",
    ]
    assert keys.speed == 2.0 and keys.mode == "alternative"
    assert keys.poll(0.0) == ["control", "speed", "null_space", "reset", "mode", "quit"]
    assert keys.poll(0.0) == []
    assert keys.remote_key("page 1", "d") is None  # motion comes as remote_jog only
    assert keys.remote_key("page 1", "unknown") is None


def test_a_command_of_another_mode_or_a_bad_one_does_not_move():
    keys = Keyboard()
    keys.remote_key("page 1", "c")
    keys.remote_jog("page 1", DEV, [1, 0, 0, 0], 0.0)
    assert not keys.remote_jog("page 1", "alternative", [1, 0, 0, 0, 0], 0.01)
    assert not keys.command(0.02).any()  # the page's idea of the mode is stale: zero
    for bad in ([1, 0, 0], [1, 0, 0, math.nan], "abcd", None, [[1, 0, 0, 0]]):
        with pytest.raises(robin_pin.ParameterError, match="4 finite numbers"):
            keys.remote_jog("page 1", DEV, bad, 0.03)
    with pytest.raises(robin_pin.ParameterError, match="key time"):
        keys.remote_jog("page 1", DEV, [0, 0, 0, 0], math.inf)


def test_an_input_that_leaves_stops_at_once_and_gives_up_control():
    keys = Keyboard()
    keys.remote_key("page 4", "c")
    keys.remote_jog("page 4", DEV, [1, 0, 0, 0], 0.0)
    keys.leave("page 7")  # another page: nothing changes
    assert keys.command(0.01).any()
    keys.leave("page 4")
    assert not keys.command(0.01).any()
    assert keys.holder is None and keys.jogging(0.01) == "-@nobody"
    assert keys.press("d", 0.02) is None  # nobody jogs until an input takes control
    assert keys.press("c", 0.03) == "control" and keys.press("d", 0.03) == "jog"


def test_the_new_keys_are_in_the_key_map():
    assert {ACTIONS[k] for k in ("c", "esc", "u")} == {"take_control", "latch", "unlatch"}
    text = help_text(DEV)
    assert "esc latched stop (u: re-enable)" in text and "c take control" in text


# --------------------------------------------------------------------------- the console


class FakeLink:
    """The console's link without a server: events are injected, messages recorded."""

    def __init__(self) -> None:
        self.events: list[tuple[str, int, str]] = []
        self.sent: list[tuple[int | None, dict]] = []
        self.closed = False

    def send(self, page, message) -> None:
        self.sent.append((page, json.loads(json.dumps(message))))  # as JSON would carry it

    def receive(self):
        events, self.events = self.events, []
        return events

    def close(self) -> None:
        self.closed = True

    def page(self, number: int, **message) -> None:
        self.events.append(("page", number, json.dumps(message)))

    def states(self) -> list[dict]:
        return [m for _, m in self.sent if m["type"] == "state"]


@pytest.fixture(scope="module")
def seed():
    scenario = robin_pin.load_scenario("seed")
    return scenario, scenario.load_robot()


@pytest.fixture
def console(seed):
    scenario, robot = seed
    session = JogSession(scenario, robot)
    viewer = SimpleNamespace(
        server=SimpleNamespace(console_url="http://127.0.0.1:1/console?token=secret"),
        radius=scenario.pipe_radius,
        obstacles=scenario.obstacles,
        pipe_centre=0.4,
        pipe_length=1.5,
    )
    link = FakeLink()
    console = Console(viewer, session, link=link, verbose=False)
    keys = Keyboard(remote=console)
    return SimpleNamespace(session=session, link=link, console=console, keys=keys)


def _jog(number: int, axes, mode: str = DEV) -> dict:
    return {"type": "jog", "input": "page", "mode": mode, "axes": axes}


def test_a_page_gets_the_setup_when_it_opens_and_the_state_while_it_is_open(console):
    link, keys = console.link, console.keys
    assert link.sent[0][0] is None and link.sent[0][1]["type"] == "setup"
    keys.poll(0.0)
    assert link.states() == []  # no page: nothing to send
    link.events.append(("open", 1, ""))
    keys.poll(0.0)
    setup = link.sent[1]
    assert setup[0] == 1 and setup[1]["type"] == "setup"
    scene = setup[1]["scene"]
    assert [inlet["name"] for inlet in scene["inlets"]] == ["inlet_0", "inlet_1"]
    assert scene["h_star"] == pytest.approx(0.08) and scene["radius"] == pytest.approx(0.203)
    assert setup[1]["modes"][DEV]["axes"][0]["plus"] == ["d", "right"]
    assert setup[1]["heartbeat"] < setup[1]["timeout"] == REMOTE_TIMEOUT
    for t in np.arange(0.0, 1.0, 0.01):
        keys.poll(float(t))
    assert len(link.states()) == pytest.approx(1.0 / STATE_PERIOD, abs=1)
    state = link.states()[-1]
    status = console.session.status(keys, 1.0)
    assert state["line"] == status.line()
    np.testing.assert_allclose(state["coordinates"][:4], status.coordinates)
    assert state["holder"] == TERMINAL and state["latched"] is None
    assert state["frames"] == ["ee"] * 4 and state["null_space"] is True
    assert len(state["points"]) == 5 and state["inlets_hit"] == [False, False]
    words = set(status.fields().values())
    assert {w["word"] for w in state["warnings"]} <= words  # the terminal's words
    assert console.session.status(keys, 1.0).coordinates[0] == pytest.approx(state["probe"][0])
    console.console.close()
    assert link.closed


def test_a_page_jog_stops_within_the_timeout_on_the_controllers_clock(console):
    """The page's heartbeat stops (a hidden tab, a frozen page, a lost socket): the JOG
    stops REMOTE_TIMEOUT after its last message, on the session's clock, and until then
    the command has no gap."""
    session, link, keys = console.session, console.link, console.keys
    link.events.append(("open", 1, ""))
    link.page(1, type="key", input="page", key="c")
    keys.poll(session.time)
    assert keys.holder == "page 1"
    every = round(HEARTBEAT / session.dt)
    commands, last, l_at = [], None, {}
    for k in range(round(0.6 / session.dt)):
        t = session.time  # the controller's clock
        if t < 0.3 and k % every == 0:
            link.page(1, **_jog(1, [1, 0, 0, 0]))
            last = t
        keys.poll(t)
        xdot = keys.command(t)
        commands.append((t, xdot[0]))
        l_at[k] = session.monitor.task_coordinates(session.q)[0]
        session.step(xdot)
    moving = [t for t, v in commands if v > 0]
    assert moving[0] == 0.0
    assert last + REMOTE_TIMEOUT - session.dt <= moving[-1] <= last + REMOTE_TIMEOUT
    assert len(moving) == len([t for t, _ in commands if t <= moving[-1]])  # no gap
    end = len(commands) - 1
    assert l_at[end] > l_at[0] + 0.9 * SPEED_L * moving[-1]  # it jogged
    tenth = round(0.1 / session.dt)  # and then stood (but for the feedback settling)
    assert (l_at[end] - l_at[end - tenth]) / 0.1 < 0.1 * SPEED_L


def test_a_page_that_closes_or_releases_stops_at_the_next_step(console):
    session, link, keys = console.session, console.link, console.keys
    link.events += [("open", 2, ""), ("open", 3, "")]
    link.page(2, type="key", input="gamepad", key="c")
    link.page(2, type="jog", input="gamepad", mode=DEV, axes=[0, 1, 0, 0])
    keys.poll(0.0)
    assert keys.holder == "gamepad 2" and keys.command(0.0)[1] > 0
    link.page(2, type="jog", input="gamepad", mode=DEV, axes=[0, 0, 0, 0])  # the dead-man
    keys.poll(0.01)
    assert not keys.command(0.01).any()
    link.page(2, type="jog", input="gamepad", mode=DEV, axes=[0, 1, 0, 0])
    link.page(3, type="jog", input="page", mode=DEV, axes=[1, 0, 0, 0])  # not the holder
    keys.poll(0.02)
    np.testing.assert_allclose(keys.command(0.02), [0, MODES[DEV].axes[1].speed, 0, 0])
    link.events.append(("close", 2, ""))
    keys.poll(0.03)
    assert not keys.command(0.03).any() and keys.holder is None
    state = link.states()[-1]
    assert state["holder"] is None and state["jog"] == "-@nobody"
    assert session.time == 0.0  # nothing stepped here: the keyboard decides alone


def test_malformed_messages_are_dropped(console):
    link, keys = console.link, console.keys
    link.events.append(("open", 1, ""))
    link.page(9, type="key", input="page", key="c")  # a page that never opened
    for data in ("{", "[]", '"c"', json.dumps({"type": "key", "key": "c"})):
        link.events.append(("page", 1, data))
    link.page(1, type="key", input="terminal", key="c")  # a page is not the terminal
    link.page(1, type="key", input="page", key="c" * 100)
    link.page(1, type="key", input="page", key=3)
    link.page(1, type="jog", input="page", mode=DEV, axes=[1, 0, 0, 0])  # not the holder
    keys.poll(0.0)
    assert keys.holder == TERMINAL and keys.poll(0.0) == []
    link.page(1, type="key", input="page", key="c")
    link.page(1, type="jog", input="page", mode=DEV, axes=[1, 0, "x", 0])
    link.page(1, type="jog", input="page", mode=DEV, axes=[1, 0, 0])
    link.page(1, type="jog", input="page", mode=7, axes=[1, 0, 0, 0])
    keys.poll(0.0)
    assert keys.holder == "page 1" and not keys.command(0.0).any()


def test_the_warnings_carry_the_status_lines_words_and_their_levels(console):
    session, keys = console.session, console.keys
    session.step(np.zeros(4))
    status = session.status(keys, 0.0)
    warnings = console.console.warnings(status)
    names = ("lim", "3d", "clr", "smin")
    assert [w["word"] for w in warnings] == [status.fields()[k] for k in names]
    assert {w["level"] for w in warnings} == {"ok"}
    limited = status.__class__(**{**status.__dict__, "limits": ("v", "damp", "j3")})
    words = {w["word"]: w["level"] for w in console.console.warnings(limited)}
    assert words["lim=v"] == "warn" and words["lim=damp"] == "alert"
    assert words["lim=j3"] == "warn" and "lim=-" not in words
    assert words[status.fields()["smin"]] == "alert"  # damped
    inside = status.__class__(**{**status.__dict__, "clearance": -0.01})
    clr = [w for w in console.console.warnings(inside) if w["word"].startswith("clr=")]
    assert clr[0]["level"] == "stop" and "inside an inlet" in clr[0]["text"]
    session.last_error = (session.time, "the step failed")
    assert console.console.warnings(status)[-1] == {
        "word": "stopped",
        "level": "stop",
        "text": "the step failed",
    }


# --------------------------------------------------------------------------- the camera


def test_the_camera_looks_from_the_middle_of_the_inlets():
    R = 0.203
    seed = [-0.17 / R, 0.10 / R]  # the seed scenario's inlets
    assert view_azimuth(seed) == pytest.approx(0.5 * sum(seed))
    assert view_azimuth([0.3]) == pytest.approx(0.3)
    # round the back of the pipe: the short arc through pi, clipped to the sheet's side
    assert view_azimuth([2.8, -3.0]) == pytest.approx(MAX_AZIMUTH)
    assert view_azimuth([-2.5, 2.6]) == pytest.approx(-MAX_AZIMUTH)
    corners = np.array([[0.5, -0.5, 0.8], [0.0, 1.5, -0.8], [-0.5, 0.5, 0.0]])
    camera = fit_camera(np.array([0.0, -0.7, 0.0]), 0.2, corners)
    direction = camera[:2] - [0.0, -0.7]
    assert math.atan2(direction[1], direction[0]) == pytest.approx(0.2, abs=1e-9)
    assert camera[2] > 0  # a little from above
