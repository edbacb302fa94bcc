"""The viewer's scene rendered in a real headless browser (Debian's chromium-headless-shell,
software WebGL), checked from the screenshot's pixels.

Skipped when the browser is absent, unless CI is set: there a missing browser fails.
"""

from __future__ import annotations

import io
import os
import time
from pathlib import Path

import numpy as np
import pytest
import umsgpack
import zmq

import robin_pin
from robin_pin.developed_view import point_coordinates
from robin_pin.plant import Inlet
from robin_pin.viewer import RobinViewer, save_animation_html

#: programs, pseudo-terminals, a browser or a long run: pytest -m integration
pytestmark = pytest.mark.integration

BROWSER = Path(os.environ.get("ROBIN_CHROMIUM", "/usr/lib/chromium/chromium-headless-shell"))
# --no-sandbox: CI runs as root; SwiftShader gives WebGL without a GPU
BROWSER_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
VIEWPORT = {"width": 640, "height": 480}
R = robin_pin.default_parameters()["pipe_radius"]

# a node sent last by RobinViewer.__init__ (before its first display)
SCENE_READY = """() => typeof viewer !== 'undefined' && viewer.scene_tree.find(
    ['meshcat', 'robin', 'sheet', 'probe', 'head', '<object>']).object.type === 'Mesh'"""
TWO_FRAMES = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
PROBE_Y = "() => viewer.scene_tree.find(['meshcat', 'robin', 'sheet', 'probe']).object.position.y"


def _unavailable(reason: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set: the browser tests must run)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    if not BROWSER.is_file():
        _unavailable(f"no headless Chromium at {BROWSER} (apt-get install chromium-headless-shell)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as error:  # pragma: no cover - in the test extra
        _unavailable(f"playwright is not installed: {error}")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(BROWSER), args=BROWSER_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.errors = errors
    yield page
    context.close()
    assert not errors, f"errors in the page: {errors}"


def _screenshot(page) -> np.ndarray:
    from PIL import Image

    page.evaluate(TWO_FRAMES)
    image = Image.open(io.BytesIO(page.screenshot())).convert("RGB")
    return np.asarray(image).astype(int)


def _masks(image: np.ndarray) -> dict[str, np.ndarray]:
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return {
        # the robot's cells, URDF colour (0.95, 0.55, 0.1) under Phong lighting
        "robot": (r - b > 90) & (g - b > 25) & (r > g + 30),
        # the translucent pipe over the white background: pale blue
        "pipe": (b > r + 12) & (b > 170) & (np.abs(g - (r + b) / 2) < 20),
        # the developed view's sheet, drawn unlit in SHEET_COLOUR (221, 239, 214)
        "sheet": (np.abs(r - 221) < 8) & (np.abs(g - 239) < 8) & (np.abs(b - 214) < 8),
        # warning red (224, 27, 27)
        "red": (r > 180) & (g < 90) & (b < 90),
    }


def _box(mask: np.ndarray) -> tuple[slice, slice]:
    rows, cols = np.nonzero(mask)
    return slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1)


def _check_scene(image: np.ndarray) -> dict[str, np.ndarray]:
    """The robot, the pipe and the developed view are visible, in that order left to right."""
    masks = _masks(image)
    counts = {name: int(mask.sum()) for name, mask in masks.items()}
    assert counts["robot"] > 150, counts
    assert counts["pipe"] > 5000, counts
    assert counts["sheet"] > 20000, counts
    centre = {name: np.nonzero(masks[name])[1].mean() for name in ("robot", "pipe", "sheet")}
    assert centre["robot"] < centre["pipe"] < centre["sheet"], centre
    # the sheet is a quadrilateral that fills most of its bounding box
    rows, cols = _box(masks["sheet"])
    assert masks["sheet"][rows, cols].mean() > 0.7
    return masks


def _moved_configuration(robot) -> np.ndarray:
    q = robot.q0.copy()
    q[0] += 0.5  # round the pipe on the rail
    q[1] += 0.6
    q[8] -= 0.8
    return q


def _developed(robot, frame: str) -> np.ndarray:
    """(l, z, h) [m] of ``frame``'s origin at the home posture."""
    placement = robot.framePlacement(robot.q0, robot.model.getFrameId(frame))
    return point_coordinates(placement.translation[None, :], R)[0]


def _wait_probe_moved(page, before: float) -> None:
    page.wait_for_function(f"() => Math.abs(({PROBE_Y})() - {before}) > 1e-6")


def test_live_scene_renders_and_moves(full_robot, page):
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        page.goto(viewer.url)
        page.wait_for_function(SCENE_READY)
        first = _screenshot(page)
        masks = _check_scene(first)
        assert masks["red"].sum() == 0
        before = page.evaluate(PROBE_Y)
        viewer.display(_moved_configuration(full_robot))
        _wait_probe_moved(page, before)
        second = _screenshot(page)
    masks2 = _check_scene(second)
    # the robot moved: its pixels differ
    robot_region = _box(masks["robot"] | masks2["robot"])
    changed = np.abs(first - second).sum(axis=-1) > 60
    assert changed[robot_region].sum() > 200
    assert (masks["robot"] ^ masks2["robot"]).sum() > 100
    # and so did its developed view, on the sheet
    assert changed[_box(masks["sheet"])].sum() > 50


def test_warning_colour_when_inside_an_obstacle(full_robot, page):
    points = _developed(full_robot, "dh_8")
    far = Inlet(points[0] + 0.6, points[1], 0.06)
    with RobinViewer(full_robot, R, [far], verbose=False) as viewer:
        page.goto(viewer.url)
        page.wait_for_function(SCENE_READY)
        assert _masks(_screenshot(page))["red"].sum() == 0
        assert viewer.terms is not None and viewer.terms.min_clearance > 0
    on = Inlet(points[0], points[1], 0.06)
    with RobinViewer(full_robot, R, [on], verbose=False) as viewer:
        assert viewer.terms.min_clearance < 0
        page.goto(viewer.url)
        page.wait_for_function(SCENE_READY)
        masks = _masks(_screenshot(page))
    assert masks["red"].sum() > 30
    # the red is on the developed view (and on the pipe), right of the robot
    assert np.nonzero(masks["red"])[1].max() > np.nonzero(masks["robot"])[1].max()


def _open_offline(page, path: Path) -> list[str]:
    """Open ``path`` through file://, recording every request the page makes."""
    requests: list[str] = []
    page.on("request", lambda request: requests.append(request.url))
    page.goto(path.resolve().as_uri())
    page.wait_for_function(SCENE_READY)
    return requests


def test_static_html_renders_offline(full_robot, page, tmp_path):
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        viewer.display(_moved_configuration(full_robot))
        path = viewer.save_html(tmp_path / "scene.html")
    assert path.stat().st_size > 500_000  # meshcat's viewer is inside
    requests = _open_offline(page, path)
    assert all(url.startswith(("file:", "data:")) for url in requests), requests
    _check_scene(_screenshot(page))


def test_animation_html_plays_the_trajectory(full_robot, page, tmp_path):
    points = _developed(full_robot, "dh_8")
    # the arm sweeps round the pipe on the rail into an obstacle 0.6 m of arc away
    obstacle = Inlet(points[0] + 0.6, points[1], 0.07)
    trajectory = [full_robot.q0 + np.r_[s, np.zeros(12)] for s in np.linspace(0.0, 3.0, 31)]
    path = save_animation_html(
        full_robot, trajectory, tmp_path / "run.html", 0.1, pipe_radius=R, obstacles=[obstacle]
    )
    requests = _open_offline(page, path)
    assert all(url.startswith(("file:", "data:")) for url in requests), requests
    page.wait_for_function("() => viewer.animator.actions.length > 0")
    assert page.evaluate("() => viewer.animator.duration") == pytest.approx(3.0)
    images = []
    for moment in (0.0, 3.0):
        page.evaluate(f"() => {{ viewer.animator.pause(); viewer.animator.seek({moment}); }}")
        images.append(_screenshot(page))
    start, end = (_masks(image) for image in images)
    _check_scene(images[0])
    assert start["red"].sum() == 0  # clear of the obstacle at the start
    assert end["red"].sum() > 30  # inside it at the end
    changed = np.abs(images[0] - images[1]).sum(axis=-1) > 60
    assert changed[_box(start["robot"] | end["robot"])].sum() > 200


FOREIGN_OBJECT = {
    "type": "set_object",
    "path": "/meshcat/foreign",
    "object": {
        "metadata": {"version": 4.5, "type": "Object"},
        "geometries": [{"uuid": "g", "type": "BoxGeometry", "width": 1, "height": 1, "depth": 1}],
        "materials": [{"uuid": "m", "type": "MeshBasicMaterial", "color": 0xFF0000}],
        "object": {"uuid": "o", "type": "Mesh", "geometry": "g", "material": "m"},
    },
}
FOREIGN_MESSAGES = (
    [b"capture_image", b"", umsgpack.packb({"type": "capture_image"})],
    [b"garbage"],
    [np.random.default_rng(3).bytes(1 << 20)],
    [b"set_object", b"/meshcat/foreign", umsgpack.packb(FOREIGN_OBJECT)],
)


def test_foreign_messages_leave_the_live_view_working(full_robot, page):
    """Another local process's messages to the ZMQ port (a capture_image, garbage, 1 MB of
    random bytes, a scene command without the key) neither reach the page nor stop it."""
    with RobinViewer(full_robot, R, verbose=False) as viewer:
        page.goto(viewer.url)
        page.wait_for_function(SCENE_READY)
        context = zmq.Context.instance()
        for message in FOREIGN_MESSAGES:
            foreign = context.socket(zmq.REQ)
            foreign.setsockopt(zmq.LINGER, 0)
            foreign.connect(viewer.server.zmq_url)
            foreign.send_multipart(message)
            assert foreign.poll(100) == 0  # no answer
            foreign.close(linger=0)
        before = page.evaluate(PROBE_Y)
        start = time.perf_counter()
        viewer.display(_moved_configuration(full_robot))
        assert time.perf_counter() - start < 1.0  # did not wait
        _wait_probe_moved(page, before)
        assert viewer.error is None
        children = "() => Object.keys(viewer.scene_tree.find(['meshcat']).children)"
        assert "foreign" not in page.evaluate(children)
        _check_scene(_screenshot(page))
