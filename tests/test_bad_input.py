"""Bad input everywhere a user can give it (issue 6, part 3): each must be a clear
robin_pin.RobinError naming the value (or, on the command line, a non-zero exit).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robin_pin
from robin_pin.scenario import load_scenario

R = 0.203


# -- load() ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (("nope",), {}, "unknown variant"),
        ((["full"],), {}, "unknown variant"),
        ((), {"L9": 0.1}, "unknown parameter"),
        ((), {"L1": math.nan}, "L1"),
        ((), {"L1": -0.3}, "L1"),
        ((), {"L1": "0.3"}, "L1"),
        ((), {"L1": True}, "L1"),
        ((), {"L1": 0.1}, "must exceed pipe_radius"),
        ((), {"cells": 0}, "cells"),
        ((), {"cells": 2.0}, "cells"),
        ((), {"rail_limit": 1.0}, "rail_limit"),
        ((), {"base": pin.SE3.Identity()}, "alternative variant only"),
        (("conventional",), {"cells": 2}, "cells"),
        (("alternative",), {"base": [1, 2, 3]}, "base"),
        (("alternative",), {"base": np.full((4, 4), math.nan)}, "base"),
        (("alternative",), {"base": np.diag([2.0, 1.0, 1.0, 1.0])}, "rotation"),
    ],
)
def test_load_rejects(args, kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        robin_pin.load(*args, **kwargs)


@pytest.mark.parametrize("base", ["abc", object()])
def test_load_rejects_a_base_that_is_not_a_matrix(base):
    with pytest.raises(robin_pin.ParameterError, match="base"):
        robin_pin.load("alternative", base=base)


def test_load_rejects_absurd_cell_counts():
    with pytest.raises(robin_pin.ParameterError, match="cells"):
        robin_pin.load(cells=1000)


# -- JogController(...) ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"pipe_radius": -1.0}, robin_pin.ParameterError, "pipe radius"),
        ({"pipe_radius": math.nan}, robin_pin.ParameterError, "pipe radius"),
        ({"h_star": math.inf}, robin_pin.ParameterError, "h_star"),
        ({"margin": -0.01}, robin_pin.ParameterError, "margin"),
        ({"null_space_gain": -1.0}, robin_pin.ParameterError, "null_space_gain"),
        ({"feedback_gain": math.nan}, robin_pin.ParameterError, "feedback_gain"),
        ({"damping_threshold": 0.0}, robin_pin.ParameterError, "damping_threshold"),
        ({"frame": "nowhere"}, robin_pin.FrameError, "nowhere"),
        ({"points": ["dh_4", "nowhere"]}, robin_pin.FrameError, "nowhere"),
        ({"locked_joints": ["joint_99"]}, robin_pin.ParameterError, "joint_99"),
        ({"tasks": []}, robin_pin.ParameterError, "tasks"),
        ({"height_weights": -1.0}, robin_pin.ParameterError, "height_weights"),
        ({"obstacles": [object()]}, robin_pin.ParameterError, "CircularObstacle"),
    ],
)
def test_controller_rejects(full_robot, kwargs, error, match):
    options = {"pipe_radius": R, **kwargs}
    with pytest.raises(error, match=match):
        robin_pin.JogController(full_robot, **options)


def test_controller_rejects_a_robot_that_is_not_one():
    with pytest.raises(robin_pin.ParameterError, match="RobotWrapper"):
        robin_pin.JogController(None, R)


@pytest.mark.parametrize("obstacles", [None, robin_pin.CircularObstacle(0.0, 0.3, 0.05)])
def test_controller_rejects_obstacles_that_are_not_a_sequence(full_robot, obstacles):
    with pytest.raises(robin_pin.ParameterError, match="obstacles"):
        robin_pin.JogController(full_robot, R, obstacles)


@pytest.mark.parametrize("weights", ["abc", [1.0, 2.0], []])
def test_controller_rejects_weights_of_the_wrong_length(full_robot, weights):
    with pytest.raises(robin_pin.ParameterError, match="height_weights"):
        robin_pin.JogController(full_robot, R, height_weights=weights)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"points": "dh_4"}, "points"), ({"locked_joints": "joint_7"}, "locked_joints")],
)
def test_controller_rejects_a_string_for_a_list_of_names(full_robot, kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        robin_pin.JogController(full_robot, R, **kwargs)


def test_controller_rejects_a_non_bool_switch(full_robot):
    with pytest.raises(robin_pin.ParameterError, match="optimize"):
        robin_pin.JogController(full_robot, R, optimize="no")


def test_controller_rejects_a_pipe_radius_other_than_the_robots():
    robot = robin_pin.load(pipe_radius=0.25)
    with pytest.raises(robin_pin.ParameterError, match="pipe_radius"):
        robin_pin.JogController(robot, 0.203)


def test_controller_rejects_a_negative_target_height(full_robot):
    with pytest.raises(robin_pin.ParameterError, match="h_star"):
        robin_pin.JogController(full_robot, R, h_star=-0.05)


# -- step() ---------------------------------------------------------------------------------------


@pytest.fixture
def controller(full_robot):
    return robin_pin.JogController(full_robot, R)


@pytest.mark.parametrize(
    ("q", "xdot", "dt", "error", "match"),
    [
        (None, [0, 0, 0, 0], 0.004, robin_pin.ConfigurationError, "shape"),
        (np.zeros((1, 13)), [0, 0, 0, 0], 0.004, robin_pin.ConfigurationError, "shape"),
        ("nan_q", [0, 0, 0, 0], 0.004, robin_pin.ConfigurationError, r"q\[2\]"),
        ("outside", [0, 0, 0, 0], 0.004, robin_pin.ConfigurationError, "outside its limits"),
        ("home", [0, 0, 0], 0.004, robin_pin.ConfigurationError, "xdot"),
        ("home", [0, math.nan, 0, 0], 0.004, robin_pin.ConfigurationError, r"xdot\[1\]"),
        ("home", [0, 0, math.inf, 0], 0.004, robin_pin.ConfigurationError, r"xdot\[2\]"),
        ("home", [0, 0, 0, 0], 0.0, robin_pin.ParameterError, "dt"),
        ("home", [0, 0, 0, 0], -0.004, robin_pin.ParameterError, "dt"),
        ("home", [0, 0, 0, 0], math.nan, robin_pin.ParameterError, "dt"),
        ("home", [0, 0, 0, 0], "0.004", robin_pin.ParameterError, "dt"),
        ("home", [0, 0, 0, 0], True, robin_pin.ParameterError, "dt"),
    ],
)
def test_step_rejects(controller, full_robot, q, xdot, dt, error, match):
    if isinstance(q, str):
        value = full_robot.q0.copy()
        if q == "nan_q":
            value[2] = math.nan
        elif q == "outside":
            value[1] = full_robot.model.upperPositionLimit[1] + 1e-3
        q = value
    with pytest.raises(error, match=match):
        controller.step(q, xdot, dt)


def test_step_rejects_a_non_finite_target(controller, full_robot):
    with pytest.raises(robin_pin.ConfigurationError, match=r"target\[0\]"):
        controller.step(full_robot.q0, np.zeros(4), 0.004, target=[math.nan, 0, 0, 0])


def test_step_with_a_huge_command_does_not_return_nan(controller, full_robot):
    try:
        step = controller.step(full_robot.q0, [1e308] * 4, 0.004)
    except robin_pin.RobinError:
        return
    assert np.all(np.isfinite(step.qdot)) and np.all(np.isfinite(step.q))


@pytest.mark.parametrize("q", ["abc", "complex"])
def test_step_rejects_a_configuration_that_is_not_real(controller, full_robot, q):
    if q == "complex":
        q = full_robot.q0 + 1e-3j
    with pytest.raises(robin_pin.ConfigurationError, match="q"):
        controller.step(q, np.zeros(4), 0.004)


# -- developed_view() ------------------------------------------------------------------------------


@pytest.mark.parametrize("previous", [math.nan, math.inf])
def test_developed_view_rejects_a_non_finite_previous_l(full_robot, previous):
    placement = full_robot.framePlacement(full_robot.q0, full_robot.model.getFrameId("ee"))
    with pytest.raises(robin_pin.RobinError, match="previous_l"):
        robin_pin.developed_view(placement, R, previous_l=previous)


def test_developed_view_rejects_a_placement_that_is_not_one():
    with pytest.raises(robin_pin.ParameterError, match="placement"):
        robin_pin.developed_view("abc", R)


# -- CircularObstacle ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"l": math.nan, "z": 0.0, "radius": 0.05}, "obstacle l"),
        ({"l": np.float32("nan"), "z": 0.0, "radius": 0.05}, "obstacle l"),
        ({"l": 0.0, "z": math.inf, "radius": 0.05}, "obstacle z"),
        ({"l": 0.0, "z": 0.0, "radius": 0.0}, "obstacle radius"),
        ({"l": 0.0, "z": 0.0, "radius": -0.05}, "obstacle radius"),
        ({"l": 0.0, "z": 0.0, "radius": 0.05, "weight": -1.0}, "obstacle weight"),
        ({"l": 0.0, "z": 0.0, "radius": 0.05, "weight": math.inf}, "obstacle weight"),
        ({"l": "0", "z": 0.0, "radius": 0.05}, "obstacle l"),
        ({"l": np.array([0.0]), "z": 0.0, "radius": 0.05}, "obstacle l"),
        ({"l": None, "z": 0.0, "radius": 0.05}, "obstacle l"),
        ({"l": True, "z": 0.0, "radius": 0.05}, "obstacle l"),
    ],
)
def test_circular_obstacle_rejects(kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        robin_pin.CircularObstacle(**kwargs)


def test_objective_rejects_an_obstacle_wider_than_the_pipe(full_robot):
    with pytest.raises(robin_pin.ParameterError, match="radius"):
        robin_pin.JogController(full_robot, R, [robin_pin.CircularObstacle(0.0, 0.3, 10.0)])


# -- load_scenario() -------------------------------------------------------------------------------

TEMPLATE = """{top}
name = "bad"

[robot]
variant = {variant}
pipe_radius = 0.203
{robot}

[controller]
mode = {mode}
dt = 0.004
{controller}

{obstacles}

[start]
q = {start}

[[script]]
duration = {duration}
xdot = {xdot}
"""
OBSTACLE = "[[obstacles]]\nl = {l}\nz = {z}\nradius = {r}\n"
TWO_OBSTACLES = OBSTACLE.format(l=-0.17, z=0.30, r=0.05) + OBSTACLE.format(l=0.10, z=0.62, r=0.06)


def scenario_file(tmp_path: Path, **parts: str) -> Path:
    fields = {
        "top": "",
        "variant": '"full"',
        "mode": '"developed_view"',
        "robot": "",
        "controller": "",
        "obstacles": TWO_OBSTACLES,
        "start": '"home"',
        "duration": "1.0",
        "xdot": "[0.01, 0.0, 0.0, 0.0]",
    }
    fields.update(parts)
    path = tmp_path / "scenario.toml"
    path.write_text(TEMPLATE.format(**fields))
    return path


def check(path: Path) -> None:
    """What the scenario must survive: load, robot, controller, start pose."""
    scenario = load_scenario(path)
    robot = scenario.load_robot()
    scenario.controller(robot)
    scenario.start_configuration(robot)


def test_template_is_valid(tmp_path):
    check(scenario_file(tmp_path))


def test_empty_obstacle_list_is_valid(tmp_path):
    path = scenario_file(tmp_path, top="obstacles = []", obstacles="")
    check(path)
    assert load_scenario(path).obstacles == ()


@pytest.mark.parametrize(
    ("parts", "match"),
    [
        ({"top": "colour = 1"}, "unknown key 'colour'"),
        ({"robot": "L9 = 0.1"}, "unknown key 'L9'"),
        ({"robot": "cells = 2.5"}, "robot.cells must be int"),
        ({"robot": "cells = true"}, "robot.cells must be int"),
        ({"robot": "L1 = nan"}, "robot.L1 must be finite"),
        ({"robot": 'L1 = "0.3"'}, "robot.L1 must be float"),
        ({"variant": '"other"'}, "robot.variant"),
        ({"variant": "3"}, "robot.variant must be str"),
        ({"controller": "margin = inf"}, "controller.margin must be finite"),
        ({"mode": '"other"'}, "controller.mode"),
        ({"mode": '"conventional"'}, "needs robot.variant"),
        ({"controller": "gain = 1.0"}, "unknown key 'gain'"),
        ({"controller": "height_weights = [1.0, true]"}, r"height_weights\[1\]"),
        ({"obstacles": "[[obstacles]]\nl = 0.0\nz = 0.3\n"}, "missing key 'radius'"),
        ({"obstacles": OBSTACLE.format(l=0.0, z=0.3, r=-0.1)}, "obstacle radius"),
        ({"obstacles": OBSTACLE.format(l="nan", z=0.3, r=0.1)}, "must be finite"),
        ({"obstacles": "[[obstacles]]\nl = 0.0\nz = 0.3\nradius = 0.1\nh = 1"}, "unknown key"),
        ({"start": '"away"'}, "start.q must be list"),
        ({"start": "[true, 0.1]"}, r"start.q\[0\]"),
        ({"start": "[0.0, 0.1]"}, "start.q has 2 values"),
        ({"start": "[" + ", ".join(["9.0"] * 13) + "]"}, "outside the limits"),
        ({"duration": "0.0"}, "duration must be > 0"),
        ({"duration": "inf"}, "duration must be finite"),
        ({"xdot": "[0.01, 0.0, 0.0]"}, "xdot has 3 values"),
        ({"xdot": '["a", 0.0, 0.0, 0.0]'}, r"xdot\[0\]"),
        ({"xdot": "[[0.0], 0.0, 0.0, 0.0]"}, r"xdot\[0\]"),
    ],
)
def test_scenario_rejects(tmp_path, parts, match):
    with pytest.raises(robin_pin.ScenarioError, match=match):
        check(scenario_file(tmp_path, **parts))


def test_scenario_names_the_file(tmp_path):
    path = scenario_file(tmp_path, robot="L9 = 0.1")
    with pytest.raises(robin_pin.ScenarioError, match=r"scenario\.toml"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("text", "match"), [("", "missing key 'robot'"), ("[robot\n", "not valid TOML")]
)
def test_scenario_rejects_broken_files(tmp_path, text, match):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(robin_pin.ScenarioError, match=match):
        load_scenario(path)


def test_scenario_rejects_missing_files(tmp_path):
    with pytest.raises(robin_pin.ScenarioError, match="not a file"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(robin_pin.ScenarioError, match="not a file"):
        load_scenario(tmp_path)


@pytest.mark.parametrize("path", [None, 42, b"seed"])
def test_scenario_rejects_a_path_that_is_not_one(path):
    with pytest.raises(robin_pin.ScenarioError):
        load_scenario(path)


def test_scenario_rejects_a_file_that_is_not_utf8(tmp_path):
    path = scenario_file(tmp_path)
    path.write_bytes(b"# caf\xe9\n" + path.read_bytes())
    with pytest.raises(robin_pin.ScenarioError, match="UTF-8"):
        load_scenario(path)


@pytest.mark.parametrize(
    "robot", ["pipe_radius = -0.203", "L1 = 0.1", "cells = 0", "arm_limit = 0.0"]
)
def test_scenario_checks_robot_values_at_load(tmp_path, robot):
    text = scenario_file(tmp_path, robot=robot).read_text()
    if robot.startswith("pipe_radius"):  # replace, do not repeat, the key
        text = text.replace("pipe_radius = 0.203\n", "")
    path = tmp_path / "values.toml"
    path.write_text(text)
    with pytest.raises(robin_pin.ScenarioError, match=r"values\.toml"):
        load_scenario(path)


@pytest.mark.parametrize(
    "controller",
    [
        "height_weights = [1.0, 2.0]",
        "obstacle_weights = []",
        "null_space_gain = -1.0",
        'frame = "nowhere"',
        "h_star = -0.5",
    ],
)
def test_scenario_checks_controller_values_at_load(tmp_path, controller):
    with pytest.raises(robin_pin.ScenarioError, match=r"scenario\.toml"):
        load_scenario(scenario_file(tmp_path, controller=controller))


@pytest.mark.parametrize(("duration", "dt"), [("0.001", "0.004"), ("1.0", "0.3")])
def test_scenario_rejects_a_script_that_does_not_fit_the_time_step(tmp_path, duration, dt):
    text = scenario_file(tmp_path, duration=duration).read_text().replace("0.004", dt)
    path = tmp_path / "steps.toml"
    path.write_text(text)
    with pytest.raises(robin_pin.ScenarioError, match="duration"):
        load_scenario(path)


def test_scenario_rejects_an_endless_script(tmp_path):
    with pytest.raises(robin_pin.ScenarioError, match="duration"):
        load_scenario(scenario_file(tmp_path, duration="1e300"))


@pytest.mark.parametrize(
    "obstacles",
    [
        OBSTACLE.format(l=0.0, z=0.3, r=0.5),
        OBSTACLE.format(l=-0.17, z=0.30, r=0.05) + OBSTACLE.format(l=-0.16, z=0.31, r=0.05),
        OBSTACLE.format(l=1e300, z=0.3, r=0.05),
    ],
)
def test_scenario_rejects_obstacles_that_are_not_inlets(tmp_path, obstacles):
    with pytest.raises(robin_pin.ScenarioError, match="obstacles"):
        load_scenario(scenario_file(tmp_path, obstacles=obstacles))


def test_scenario_rejects_an_infeasible_start(tmp_path):
    # home puts the extremal point dh_13 at (l, z) = (-0.071, 0.45)
    path = scenario_file(tmp_path, obstacles=OBSTACLE.format(l=-0.071, z=0.45, r=0.03))
    with pytest.raises(robin_pin.ScenarioError, match="start"):
        check(path)


# -- the command line ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["urdf", "--L1", "nan"], "L1"),
        (["urdf", "--L1", "abc"], "invalid float value"),
        (["urdf", "--cells", "0"], "cells"),
        (["urdf", "--variant", "other"], "invalid choice"),
        (["nothing"], "invalid choice"),
    ],
)
def test_command_line_rejects(argv, message):
    result = subprocess.run(
        [sys.executable, "-m", "robin_pin", *argv], capture_output=True, text=True, timeout=60
    )
    assert result.returncode != 0
    assert message in result.stderr
