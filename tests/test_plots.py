"""The plots of a run: files written as valid PNG and SVG, and the developed view's pixels
show the obstacles where they are, the probe's path and the arm."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import imread

import robin_pin
from robin_pin import plots
from robin_pin.keyboard import ScriptPlayer
from robin_pin.runs import run_scenario

SCENARIO = """
name = "plots"
[robot]
variant = "full"
pipe_radius = 0.203
[controller]
h_star = 0.08
height_weights = 20.0
obstacle_weights = 200.0
[[obstacles]]
l = -0.17
z = 0.30
radius = 0.05
[[obstacles]]
l = 0.10
z = 0.62
radius = 0.06
[[obstacles]]  # across the seam at +-pi R: drawn on both edges
l = 0.63
z = 0.20
radius = 0.04
[[script]]
duration = 1.5
xdot = [0.05, 0.0, 0.0, 0.0]
[[script]]
duration = 1.5
xdot = [0.0, 0.05, 0.0, 0.0]
"""
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plots")
    (folder / "plots.toml").write_text(SCENARIO)
    scenario = robin_pin.load_scenario(folder / "plots.toml")
    robot = scenario.load_robot()
    run = ScriptPlayer(scenario, robot).play()
    return scenario, robot, run, folder


def _colour_fraction(image: np.ndarray, centre, radius: float, colour: str) -> float:
    """Share of the pixels within ``radius`` px of ``centre`` (x, y from the bottom) that
    have ``colour`` (to 3 %)."""
    height, width = image.shape[:2]
    rows, cols = np.mgrid[0:height, 0:width]
    x, y = centre
    inside = (cols - x) ** 2 + ((height - 1 - rows) - y) ** 2 <= radius**2
    close = np.all(np.abs(image[..., :3] - np.array(to_rgb(colour))) < 0.03, axis=-1)
    return float(close[inside].mean())


def test_plot_files_are_valid_png_and_svg(case):
    scenario, robot, run, folder = case
    controller = scenario.controller(robot)
    compare = run_scenario(scenario, False, robot)
    paths = plots.save_run_plots(
        run, robot, controller, scenario.obstacles, folder / "out", compare=compare, name="t"
    )
    assert sorted(p.name for p in paths) == [
        "developed_view.png",
        "developed_view.svg",
        "terms.png",
        "terms.svg",
    ]
    for path in paths:
        data = path.read_bytes()
        if path.suffix == ".png":
            assert data[:8] == PNG_SIGNATURE
            image = imread(path)
            assert image.ndim == 3 and min(image.shape[:2]) > 300
            assert image[..., :3].std() > 0.05  # not a blank picture
        else:
            root = ET.fromstring(data)
            assert root.tag.endswith("svg")
            assert len(list(root.iter())) > 100


def test_developed_view_pixels_show_the_obstacles_path_and_arm(case, tmp_path):
    scenario, robot, run, _ = case
    radius = scenario.pipe_radius
    figure = plots.developed_view_figure(run, robot, radius, scenario.obstacles, margin=0.02)
    png, _ = plots.save_figure(figure, tmp_path / "view")
    image = imread(png)
    ax = figure.axes[0]
    to_pixels = ax.transData.transform
    scale = to_pixels((1.0, 0.0))[0] - to_pixels((0.0, 0.0))[0]  # px per metre (equal axes)
    for obstacle in scenario.obstacles[:2]:
        centre = to_pixels((obstacle.l, obstacle.z))
        fill = _colour_fraction(image, centre, 0.8 * obstacle.radius * scale, plots.OBSTACLE_FILL)
        assert fill > 0.5, (obstacle, fill)
    # the circle across the seam: a part on each edge of the sheet
    seam = scenario.obstacles[2]
    half = np.pi * radius
    for l in (half - 0.01, -half + 0.005):
        assert _colour_fraction(image, to_pixels((l, seam.z)), 2, plots.OBSTACLE_FILL) > 0.5
    # no obstacle colour where there is no obstacle
    empty = to_pixels((0.45, 0.30))
    assert _colour_fraction(image, empty, 0.03 * scale, plots.OBSTACLE_FILL) < 0.01
    # the probe path: from its start along +l, then up (between the heading arrows)
    probe = np.array([plots.arm_projection(robot.model, q, radius, ())[1] for q in run.q])
    assert probe[375, 0] > probe[0, 0] + 0.07 and probe[-1, 1] > probe[375, 1] + 0.07
    on_path = to_pixels(probe[np.searchsorted(run.times, 1.9)])
    assert _colour_fraction(image, on_path, 2.5, plots.PATH) > 0.2
    # the arm: orange, somewhere
    arm = np.all(np.abs(image[..., :3] - np.array([0.85, 0.4, 0.05])) < 0.2, axis=-1)
    assert arm.sum() > 500


def test_terms_figure_has_the_curves_of_both_runs(case):
    scenario, robot, run, _ = case
    controller = scenario.controller(robot)
    history = plots.objective_history(run, controller)
    assert set(history) == {"w", "w2", "w_obstacles", "w4"}
    np.testing.assert_allclose(history["w"], history["w2"] + history["w_obstacles"] + history["w4"])
    figure = plots.terms_figure(run, history, compare=run, compare_history=history)
    clearance, height, objective = figure.axes
    assert len(clearance.lines) == 4 + 1 and len(objective.lines) == 8  # w, w2, w1 + w3, w4
    np.testing.assert_array_equal(clearance.lines[0].get_ydata(), run.point_clearance)
    np.testing.assert_array_equal(height.lines[0].get_xdata(), run.times)
    assert len(plots.terms_figure(run).axes) == 2  # without the objective's history


def test_bad_input():
    robot = robin_pin.load("full")
    scenario = robin_pin.load_scenario("seed")
    run = ScriptPlayer(scenario, robot)
    run.step()
    partial = run.run()
    with pytest.raises(robin_pin.ParameterError, match="instants"):
        plots.developed_view_figure(partial, robot, 0.203, instants=0)
    conventional = robin_pin.load("conventional")
    with pytest.raises(robin_pin.ParameterError, match="nq = 7"):
        plots.developed_view_figure(partial, conventional, 0.203)
    # a run of one step is drawn
    assert plots.developed_view_figure(partial, robot, 0.203, scenario.obstacles).axes


def test_save_figure_is_atomic_and_writes_the_other_file_when_one_fails(tmp_path):
    figure = Figure()
    figure.add_subplot().plot([0, 1], [0, 1])
    victim = tmp_path / "victim"
    victim.write_text("precious")
    (tmp_path / "v1.5.png").symlink_to(victim)  # replaced, not followed
    (tmp_path / "v1.5.svg").mkdir()  # the SVG cannot be written
    with pytest.raises(robin_pin.OutputError, match=r"v1\.5\.svg"):
        plots.save_figure(figure, tmp_path / "v1.5")
    png = tmp_path / "v1.5.png"  # the suffix added to a stem with a dot, not substituted
    assert not png.is_symlink() and png.read_bytes()[:8] == PNG_SIGNATURE
    assert victim.read_text() == "precious"
    assert sorted(os.listdir(tmp_path)) == ["v1.5.png", "v1.5.svg", "victim"]  # no temporary
    png, svg = plots.save_figure(figure, tmp_path / "again", dpi=50)
    assert imread(png).shape[1] == round(figure.get_figwidth() * 50)
    assert b"<svg" in svg.read_bytes()[:1000]
