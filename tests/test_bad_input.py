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
import robin_description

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
        ({"obstacles": [object()]}, robin_pin.ParameterError, "must be Inlet"),
    ],
)
def test_controller_rejects(full_robot, kwargs, error, match):
    options = {"pipe_radius": R, **kwargs}
    with pytest.raises(error, match=match):
        robin_pin.JogController(full_robot, **options)


def test_controller_rejects_a_robot_that_is_not_one():
    with pytest.raises(robin_pin.ParameterError, match="RobotWrapper"):
        robin_pin.JogController(None, R)


@pytest.mark.parametrize("obstacles", [None, robin_pin.Inlet(0.0, 0.3, 0.05)])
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
        (None, [0, 0, 0, 0], 0.004, robin_pin.ConfigurationError, "q must be real numbers"),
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


# -- Inlet ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"l": math.nan, "z": 0.0, "radius": 0.05}, "inlet l"),
        ({"l": np.float32("nan"), "z": 0.0, "radius": 0.05}, "inlet l"),
        ({"l": 0.0, "z": math.inf, "radius": 0.05}, "inlet z"),
        ({"l": 0.0, "z": 0.0, "radius": 0.0}, "inlet radius"),
        ({"l": 0.0, "z": 0.0, "radius": -0.05}, "inlet radius"),
        ({"l": 0.0, "z": 0.0, "radius": 0.05, "weight": -1.0}, "inlet weight"),
        ({"l": 0.0, "z": 0.0, "radius": 0.05, "weight": math.inf}, "inlet weight"),
        ({"l": "0", "z": 0.0, "radius": 0.05}, "inlet l"),
        ({"l": np.array([0.0]), "z": 0.0, "radius": 0.05}, "inlet l"),
        ({"l": None, "z": 0.0, "radius": 0.05}, "inlet l"),
        ({"l": True, "z": 0.0, "radius": 0.05}, "inlet l"),
    ],
)
def test_inlet_rejects(kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        robin_pin.Inlet(**kwargs)


def test_objective_rejects_an_obstacle_wider_than_the_pipe(full_robot):
    with pytest.raises(robin_pin.ParameterError, match="radius"):
        robin_pin.JogController(full_robot, R, [robin_pin.Inlet(0.0, 0.3, 10.0)])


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
        ({"obstacles": OBSTACLE.format(l=0.0, z=0.3, r=-0.1)}, "inlet radius"),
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


@pytest.mark.parametrize(("duration", "dt"), [("0.001", "0.004"), ("0.05", "0.015")])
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


# -- issue 12: settings in range, atomic steps, owned models, copies, threads, installs ----
def _steps(controller, q, count, seed, scale=0.05):
    """``count`` steps from ``q`` with seeded random commands; the last step's q."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        xdot = scale * rng.uniform(-1.0, 1.0, controller.dim)
        step = controller.step(q, xdot, 0.01)
        assert np.isfinite(step.q).all() and np.isfinite(step.qdot).all()
        assert np.all(step.q >= controller.lower) and np.all(step.q <= controller.upper)
        assert np.all(np.abs(step.qdot) <= controller.velocity_limit * (1.0 + 1e-9))
        q = step.q
    return q


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda r: robin_pin.JogController(r, R, h_star=1e308), r"h_star = 1e\+308 is outside"),
        (
            lambda r: robin_pin.JogController(
                r, R, [robin_pin.Inlet(0.3, 0.3, 0.05)], margin=1e154
            ),
            r"margin = 1e\+154 is outside",
        ),
        (lambda r: robin_pin.JogController(r, R, margin=1e-18), r"margin = 1e-18 is outside"),
        (lambda r: robin_pin.JogController(r, R, joint_limit_gain=1e308), "joint_limit_gain"),
        (lambda r: robin_pin.JogController(r, R, feedback_gain=1e300), "feedback_gain"),
        (lambda r: robin_pin.JogController(r, R, height_weights=1e300), "height_weights"),
        (lambda r: robin_pin.JogController(r, 1e154), "pipe radius"),
    ],
)
def test_settings_outside_their_range_are_refused(full_robot, build, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        build(full_robot)


def test_load_refuses_lengths_outside_their_range():
    with pytest.raises(
        robin_pin.ParameterError, match=r"L3 = 1e\+154 is outside .*\[0.001, 10\] m"
    ):
        robin_pin.load(L3=1e154)
    with pytest.raises(robin_pin.ParameterError, match="L3 = 1e-05 is outside"):
        robin_pin.load(L3=1e-5)


def test_other_controllers_refuse_a_huge_joint_limit_gain(mounted_alternative):
    conventional = robin_pin.load("conventional")
    with pytest.raises(robin_pin.ParameterError, match=r"joint_limit_gain = 1e\+308"):
        robin_pin.conventional_controller(conventional, R, joint_limit_gain=1e308)
    with pytest.raises(robin_pin.ParameterError, match=r"joint_limit_gain = 1e\+308"):
        robin_pin.alternative_controller(mounted_alternative, joint_limit_gain=1e308)
    ctrl = robin_pin.conventional_controller(conventional, R)
    with pytest.raises(robin_pin.ParameterError, match="joint_limit_gain"):
        ctrl.joint_limit_gain = 1e308  # a setting changed later is checked the same way


#: (setting, the controller keyword or SafetySettings field) swept by the magnitude fuzz
FUZZED = (
    "h_star", "margin", "height_weights", "obstacle_weights", "null_space_gain",
    "feedback_gain", "damping_threshold", "max_damping", "joint_limit_gain",
    "safety.influence", "safety.approach_speed", "safety.acceleration_time",
    "safety.self_clearance", "safety.pipe_tolerance", "safety.weld_cap",
)  # fmt: skip


def test_settings_of_any_magnitude_are_refused_or_step_finitely(full_robot):
    """Seeded magnitudes 10^k (k in -330 .. 330, both signs, 0, the float extremes) of every
    setting: a ParameterError naming the setting, or a controller whose steps stay finite,
    within the position and velocity limits."""
    rng = np.random.default_rng(1212)
    extremes = [0.0, 5e-324, 1.7976931348623157e308, -1.0]
    obstacles = [robin_pin.Inlet(0.35, 0.35, 0.05)]
    accepted = 0
    for case in range(90):
        name = FUZZED[case % len(FUZZED)]
        if case < len(extremes) * len(FUZZED) and case % 5 == 0:
            value = extremes[case // 5 % len(extremes)]
        else:
            value = float(rng.choice([-1.0, 1.0]) * 10.0 ** rng.integers(-330, 309))
        if name.startswith("safety."):
            field = name.removeprefix("safety.")
            try:
                settings = robin_pin.SafetySettings(**{field: value})
            except robin_pin.ParameterError as error:
                assert field in str(error)
                continue
            kwargs = {"safety": settings}
        else:
            kwargs = {name: value}
        try:
            ctrl = robin_pin.JogController(full_robot, R, obstacles, **kwargs)
        except robin_pin.ParameterError as error:
            assert name in str(error), (name, value, error)
            continue
        accepted += 1
        _steps(ctrl, full_robot.q0.copy(), 3, case)
    assert accepted >= 10  # the sweep reaches the accepted ranges as well


@pytest.mark.parametrize("dt", [1e-15, 1e-14, 2.0, 1e300])
def test_step_refuses_a_period_outside_its_range(controller, full_robot, dt):
    with pytest.raises(robin_pin.ParameterError, match=r"dt = .* outside its range"):
        controller.step(full_robot.q0, np.zeros(4), dt)


def test_the_shortest_period_keeps_the_velocity_limits(full_robot):
    ctrl = robin_pin.JogController(full_robot, R)
    q = full_robot.q0.copy()
    for _ in range(20):
        step = ctrl.step(q, np.array([0.3, -0.2, 0.1, 0.5, 0.0]), 1e-5)
        assert np.all(np.abs(step.qdot) <= ctrl.velocity_limit * (1.0 + 1e-9))
        q = step.q


@pytest.mark.parametrize(
    "value",
    [
        np.ones(13, dtype=bool),
        np.array(["0.1"] * 13),
        [b"0"] * 13,
        np.zeros(13, dtype=[("a", float)]),
        [True] * 13,
        ["0.0"] * 13,
        [None] * 13,
    ],
    ids=["bool", "str", "bytes", "record", "bool-list", "str-list", "none-list"],
)
def test_step_refuses_values_that_are_not_real_numbers(controller, full_robot, value):
    with pytest.raises(robin_pin.ConfigurationError, match="q must be real numbers"):
        controller.step(value, np.zeros(4), 0.01)
    xdot = value[:5]
    with pytest.raises(robin_pin.ConfigurationError, match="xdot must be real numbers"):
        controller.step(full_robot.q0, xdot, 0.01)
    with pytest.raises(robin_pin.ConfigurationError, match="target must be real numbers"):
        controller.step(full_robot.q0, np.zeros(5), 0.01, target=xdot)


@pytest.mark.parametrize("weights", [np.ones(5, dtype=bool), "abcde", [b"1"] * 5, [True] * 5])
def test_controller_refuses_weights_that_are_not_real_numbers(full_robot, weights):
    with pytest.raises(robin_pin.ParameterError, match="height_weights"):
        robin_pin.JogController(full_robot, R, height_weights=weights)


def test_developed_view_refuses_a_nan_placement():
    placement = pin.SE3(np.eye(3), np.array([0.3, math.nan, 0.1]))
    with pytest.raises(robin_pin.ConfigurationError, match="placement must be finite"):
        robin_pin.developed_view(placement, R)


def test_a_guard_that_is_not_one_is_refused_when_set(controller):
    with pytest.raises(robin_pin.ParameterError, match="guard must have a check"):
        controller.guard = object()
    assert controller.guard is None


class _Faulty:
    """A guard that raises on its ``fail``-th call, or returns ``report`` then."""

    def __init__(self, fail, report=None):
        self.calls, self.fail, self.report = 0, fail, report

    def check(self, q, q_next):
        from robin_pin.jog import GuardReport

        self.calls += 1
        if self.calls == self.fail:
            if self.report is None:
                raise RuntimeError("guard fault")
            return self.report
        return GuardReport(1.0, math.inf, "")


@pytest.mark.parametrize("report", [None, "bad", "nan"])
def test_a_step_that_raises_changes_no_state(full_robot, report):
    """A faulty guard (raising, or a bad report) at step 6: the controller then steps as
    its twin that never had that step (the held reference did not move)."""
    from robin_pin.jog import GuardReport

    bad = {None: None, "bad": object(), "nan": GuardReport(math.nan, 0.0, "")}[report]
    faulty = robin_pin.JogController(full_robot, R, guard=_Faulty(6, bad))
    twin = robin_pin.JogController(full_robot, R, guard=_Faulty(0))
    rng = np.random.default_rng(6)
    q = full_robot.q0.copy()
    commands = [0.05 * rng.uniform(-1, 1, 5) * (rng.random(5) < 0.5) for _ in range(30)]
    for k, xdot in enumerate(commands):
        if k == 5:
            with pytest.raises((RuntimeError, robin_pin.ParameterError)):
                faulty.step(q, xdot, 0.01)
            continue
        a, b = faulty.step(q, xdot, 0.01), twin.step(q, xdot, 0.01)
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.x, b.x)
        q = a.q


def test_a_raising_step_with_a_new_start_does_not_reset(full_robot):
    """q 0.5e-9 past a limit (clipped; far from the last step: a new start, which resets)
    with an overflowing target raises, and the controller is not reset: its next steps
    equal a twin's."""
    faulty, twin = (robin_pin.JogController(full_robot, R) for _ in range(2))
    q = full_robot.q0.copy()
    xdot = np.array([0.1, 0.05, 0.0, 0.3, 0.0])
    for _ in range(10):  # moving fast: the next steps are acceleration-limited
        a, b = faulty.step(q, xdot, 0.01), twin.step(q, xdot, 0.01)
        q = a.q
    far = q.copy()
    far[1] = faulty.upper[1] + 0.5e-9
    assert far[1] - q[1] > 0.1  # a jump: a new start
    with pytest.raises(robin_pin.ConfigurationError, match="overflows"):
        faulty.step(far, xdot, 0.01, target=np.full(5, 1e308))
    for _ in range(5):  # stopping: braked from the velocity the robot has, not from rest
        a, b = faulty.step(q, np.zeros(5), 0.01), twin.step(q, np.zeros(5), 0.01)
        np.testing.assert_array_equal(a.q, b.q)
        q = a.q


def test_a_non_finite_step_is_refused_and_changes_no_state(full_robot, monkeypatch):
    ctrl = robin_pin.JogController(full_robot, R)
    q = ctrl.step(full_robot.q0, np.array([0.02, 0, 0, 0, 0]), 0.01).q
    saved = ctrl._save()
    real_step = ctrl._step

    def poisoned(*args):
        step = real_step(*args)
        return step._replace(qdot=step.qdot * math.nan)

    monkeypatch.setattr(ctrl, "_step", poisoned)
    monkeypatch.setattr(ctrl, "_compiled", lambda *args: None)  # the general path
    with pytest.raises(robin_pin.ConfigurationError, match="non-finite joint command"):
        ctrl.step(q, np.array([0.02, 0, 0, 0, 0]), 0.01)
    np.testing.assert_array_equal(ctrl._last_q, saved.last_q)
    for kept, before in zip(ctrl._kept, saved.kept, strict=True):
        np.testing.assert_array_equal(kept, before)


def test_a_non_finite_compiled_step_is_refused_and_changes_no_state(full_robot, monkeypatch):
    """The one-call compiled step reports a non-finite result (status 7, after undoing
    what it wrote, its output arrays untouched): the step is run again by the general path,
    which raises, and the controller keeps its state."""
    ctrl = robin_pin.JogController(full_robot, R)
    q = ctrl.step(full_robot.q0, np.array([0.02, 0, 0, 0, 0]), 0.01).q
    saved = ctrl._save()
    real_step = ctrl._step
    calls = []

    class Poisoned:
        def step(self, *args):
            calls.append(args)
            return (7, *[0.0] * 14)

    def poisoned(*args):  # the general path finds the same non-finite result
        step = real_step(*args)
        return step._replace(qdot=step.qdot * math.nan)

    monkeypatch.setattr(ctrl, "_core", Poisoned())
    monkeypatch.setattr(ctrl, "_step", poisoned)
    with pytest.raises(robin_pin.ConfigurationError, match="non-finite joint command"):
        ctrl.step(q, np.array([0.02, 0, 0, 0, 0]), 0.01)
    assert len(calls) == 1
    np.testing.assert_array_equal(ctrl._last_q, saved.last_q)
    for kept, before in zip(ctrl._kept, saved.kept, strict=True):
        np.testing.assert_array_equal(kept, before)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_step_like_the_original(full_robot, mounted_alternative, how):
    import copy
    import pickle

    duplicate = copy.deepcopy if how == "deepcopy" else lambda c: pickle.loads(pickle.dumps(c))
    obstacles = [robin_pin.Inlet(0.2, 0.4, 0.05)]
    for original in (
        robin_pin.JogController(full_robot, R, obstacles, joint_limit_gain=0.1),
        robin_pin.alternative_controller(mounted_alternative),
    ):
        q = _steps(original, original._owned.model.referenceConfigurations["home"], 15, 1)
        original.feedback_gain = 4.0  # a setting changed after construction is copied too
        twin = duplicate(original)
        assert twin.feedback_gain == 4.0
        qa = qb = q
        rng = np.random.default_rng(2)
        for _ in range(60):
            xdot = 0.05 * rng.uniform(-1, 1, original.dim)
            a, b = original.step(qa, xdot, 0.01), twin.step(qb, xdot, 0.01)
            np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
            np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
            qa, qb = a.q, b.q
        assert np.ptp(np.array([qa, q]), axis=0).max() > 1e-3  # they moved


def test_later_changes_to_the_callers_model_do_not_reach_the_controller():
    robot, fresh = robin_pin.load(), robin_pin.load()
    ctrl, reference = robin_pin.JogController(robot, R), robin_pin.JogController(fresh, R)
    upper = ctrl.upper.copy()
    for k in range(20):  # frames added and limits narrowed after construction
        robot.model.addFrame(
            pin.Frame(f"extra_{k}", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
        )
    robot.model.upperPositionLimit[:] = robot.q0 + 1e-3
    robot.model.velocityLimit[:] = 1e-6
    np.testing.assert_array_equal(ctrl.upper, upper)  # limits taken at construction
    qa = qb = robot.q0.copy()
    for _ in range(40):
        xdot = np.array([0.05, 0.03, 0.0, 0.2, 0.0])
        a, b = ctrl.step(qa, xdot, 0.01), reference.step(qb, xdot, 0.01)
        np.testing.assert_array_equal(a.q, b.q)
        qa, qb = a.q, b.q


def test_load_and_urdf_string_are_safe_from_threads():
    """Concurrent expansions with different parameters give what serial ones give (the
    caches are cleared first so that xacro really runs in every thread)."""
    from concurrent.futures import ThreadPoolExecutor

    from robin_pin import model

    rng = np.random.default_rng(12)
    cases = [{"L3": float(v), "cells": int(c)} for v, c in zip(
        rng.uniform(0.1, 0.3, 24), rng.integers(1, 5, 24), strict=True
    )]  # fmt: skip
    model._expand.cache_clear()
    model._build.cache_clear()
    with ThreadPoolExecutor(12) as pool:
        urdfs = list(pool.map(lambda kw: robin_pin.urdf_string(**kw), cases))
        robots = list(pool.map(lambda kw: robin_pin.load(**kw), cases))
    model._expand.cache_clear()
    for kwargs, urdf, robot in zip(cases, urdfs, robots, strict=True):
        serial = robin_pin.urdf_string(**kwargs)
        assert urdf == serial
        assert robot.model.nq == 7 + 2 * kwargs["cells"]
        assert f'value="{kwargs["L3"]!r}"' in serial or repr(kwargs["L3"]) in serial


def _package_copy(root: Path) -> Path:
    """A copy of the installed package and its description at ``root`` (no caches)."""
    import shutil

    site = root / "site"
    source = Path(robin_pin.__file__).parent
    shutil.copytree(source, site / "robin_pin", ignore=shutil.ignore_patterns("__pycache__"))
    compiled = Path(robin_pin.core.core.__file__)  # site-packages/robin_pin in an editable install
    shutil.copy2(compiled, site / "robin_pin" / compiled.name)
    shutil.copytree(
        robin_description.PACKAGE_PATH,
        site / "robin_description",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    return site


CHECK = (
    "import numpy as np, robin_pin; r = robin_pin.load(); c = robin_pin.JogController(r, 0.203);"
    "print(np.isfinite(c.step(r.q0, np.zeros(5), 0.01).q).all())"
)


def test_import_deletes_nothing_and_writes_only_caches(tmp_path):
    site = _package_copy(tmp_path)
    cache = site / "robin_pin" / "__pycache__"
    cache.mkdir()
    planted = cache / "jog._step-1.py311.nbi"  # a stale cache file (numba's, before issue 13)
    planted.write_bytes(b"\0")
    files = lambda: {  # noqa: E731
        p: p.stat().st_mtime_ns
        for p in site.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }
    before = files()
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site), "HOME": str(tmp_path)}
    result = subprocess.run(
        [sys.executable, "-c", "import robin_pin"], env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert planted.exists()
    assert files() == before


def test_a_read_only_install_without_a_writable_home_works(tmp_path):
    """The package and HOME on read-only bind mounts (a user namespace: no real root
    needed): import, load and a step work (the core is compiled at install, nothing is
    written at run time)."""
    import shutil

    if shutil.which("unshare") is None:
        pytest.skip("needs util-linux unshare")
    site, home = _package_copy(tmp_path), tmp_path / "home"
    home.mkdir()
    mounts = " ".join(
        f"mount --bind {d} {d} && mount -o remount,bind,ro {d} &&" for d in (site, home)
    )
    probe = subprocess.run(
        ["unshare", "--user", "--map-root-user", "--mount", "true"], capture_output=True
    )
    if probe.returncode != 0:
        pytest.skip("user namespaces are not available here")
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site), "HOME": str(home)}
    command = (
        f"{mounts} touch {site}/x 2>/dev/null && echo writable || {sys.executable} -c '{CHECK}'"
    )
    result = subprocess.run(
        ["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", command],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["True"], result.stdout


@pytest.mark.parametrize("end", ["upper", "lower"])
def test_every_setting_at_an_end_of_its_range_steps_finitely(full_robot, end):
    """All the controller's and the safety layer's settings at once at the top (or the
    bottom) of their documented ranges, at the shortest and longest periods and commands
    from 1e-3 to 1e3: every step finite, within the limits."""
    from robin_pin import checks

    top = end == "upper"
    pick = (lambda r: r.upper) if top else (lambda r: r.lower)
    kwargs = {
        "h_star": pick(checks.HEIGHT),
        "margin": pick(checks.MARGIN),
        "height_weights": pick(checks.GAIN),
        "obstacle_weights": pick(checks.GAIN),
        "null_space_gain": pick(checks.GAIN),
        "feedback_gain": pick(checks.FEEDBACK),
        "damping_threshold": pick(checks.THRESHOLD),
        "max_damping": pick(checks.DAMPING),
        "joint_limit_gain": pick(checks.GAIN),
        "joint_weights": [pick(checks.WEIGHT)] * 13,
        "safety": robin_pin.SafetySettings(
            influence=pick(checks.MARGIN),
            approach_speed=pick(checks.SPEED),
            acceleration_time=pick(checks.DURATION),
            self_clearance=pick(checks.DISTANCE) if not top else 0.05,  # 1 m: always inside
            pipe_tolerance=pick(checks.RELATIVE),
            weld_cap=pick(checks.DISTANCE) if not top else 0.05,
        ),
    }
    obstacles = [robin_pin.Inlet(0.35, 0.35, 0.05, weight=pick(checks.GAIN))]
    ctrl = robin_pin.JogController(full_robot, R, obstacles, **kwargs)
    rng = np.random.default_rng(3 if top else 4)
    q = full_robot.q0.copy()
    for dt in (checks.PERIOD.lower, 0.01, checks.PERIOD.upper):
        for _ in range(15):
            xdot = rng.uniform(-1.0, 1.0, 5) * 10.0 ** rng.uniform(-3.0, 3.0)
            step = ctrl.step(q, xdot, dt)
            assert np.isfinite(step.q).all() and np.isfinite(step.qdot).all()
            assert np.all(step.q >= ctrl.lower) and np.all(step.q <= ctrl.upper)
            q = step.q


def test_the_documented_ranges_are_the_checked_ones():
    from robin_pin.checks import ranges_table

    docs = (Path(__file__).parents[1] / "docs" / "ranges.md").read_text()
    assert ranges_table() in docs
    result = subprocess.run(
        [sys.executable, "-m", "robin_pin", "ranges"], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == ranges_table()


# -- issue 12, second round: what an independent attack found ------------------------------
def test_the_longest_period_keeps_every_body_out_of_the_pipe(full_robot):
    """Seeded random jogs at the longest accepted period (a body must not cross the safety
    layer's influence zone in one step): the exact clearance of every group stays >= 0
    (the probe face: within the contact allowance); a longer period is refused."""
    from robin_pin import checks
    from robin_pin.safety_report import CONTACT_DEPTH

    dt = checks.PERIOD.upper
    with pytest.raises(robin_pin.ParameterError, match=r"dt = 0\.1 is outside"):
        robin_pin.JogController(full_robot, R).step(full_robot.q0, np.zeros(5), 0.1)
    for seed in (2, 3):
        ctrl = robin_pin.JogController(full_robot, R)
        rng = np.random.default_rng(seed)
        q, xdot = full_robot.q0.copy(), np.zeros(5)
        for k in range(600):
            if k % 25 == 0:
                scale = np.array([0.1, 0.1, 0.05, 0.5, 0.3])
                xdot = rng.uniform(-1, 1, 5) * scale * (rng.random(5) < 0.6)
            q = ctrl.step(q, xdot, dt).q
            if k % 10 == 0:
                c = ctrl.safety_layer.clearance_at(q)
                assert min(c.arm, c.holder, c.probe) >= 0.0, (seed, k, c)
                assert c.contact >= -CONTACT_DEPTH, (seed, k, c)


def test_task_limits_are_taken_and_checked(full_robot):
    ctrl = robin_pin.JogController(full_robot, R, task_limits={"ee.z": (0.1, 0.8)})
    q = full_robot.q0.copy()
    z0 = ctrl.task_coordinates(q)[1]
    limit = z0 + 0.01
    ctrl = robin_pin.JogController(full_robot, R, task_limits={"ee.z": (0.1, limit)})
    flagged = False
    for _ in range(100):  # 5 cm/s towards a bound 1 cm away
        step = ctrl.step(q, np.array([0.0, 0.05, 0.0, 0.0, 0.0]), 0.01)
        flagged |= "ee.z" in step.safety.task_limited
        q = step.q
    assert flagged and ctrl.task_coordinates(q)[1] <= limit + 1e-6
    for limits, match in (
        ({"nope": (0, 1)}, "unknown coordinate 'nope'"),
        ({"ee.z": (1, 0)}, "must be below upper"),
        ({"ee.z": (0, 1e300)}, "outside its range"),
        ([("ee.z", (0, 1))], "must be a dict"),
    ):
        with pytest.raises(robin_pin.ParameterError, match=match):
            robin_pin.JogController(full_robot, R, task_limits=limits)


def test_copies_do_not_see_later_changes_to_the_callers_arguments(full_robot):
    import copy

    obstacles = [robin_pin.Inlet(0.2, 0.4, 0.05)]
    locked, weights = ["joint_5"], np.full(5, 2.0)
    original = robin_pin.JogController(
        full_robot, R, obstacles, locked_joints=locked, height_weights=weights
    )
    obstacles.append(robin_pin.Inlet(-0.1, 0.45, 0.04))
    locked.append("joint_3")
    weights[:] = 1e300
    twin = copy.deepcopy(original)
    qa = qb = full_robot.q0.copy()
    for _ in range(30):
        xdot = np.array([0.03, 0.02, 0.0, 0.1, 0.0])
        a, b = original.step(qa, xdot, 0.01), twin.step(qb, xdot, 0.01)
        np.testing.assert_array_equal(a.q, b.q)
        qa, qb = a.q, b.q


def test_load_returns_geometry_of_its_own(full_robot):
    first = robin_pin.load()
    shape = first.collision_model.geometryObjects[25].geometry
    radius = shape.radius
    shape.radius = 0.5
    assert robin_pin.load().collision_model.geometryObjects[25].geometry.radius == radius
    ctrl = robin_pin.JogController(first, R, safety=None)  # built from the edited robot
    first.collision_model.geometryObjects[25].geometry.radius = 0.7
    assert ctrl._owned.collision.geometryObjects[25].geometry.radius == 0.5


def test_a_guard_cannot_move_the_step_past_a_limit(full_robot):
    from robin_pin.jog import GuardReport

    class Writing:
        def check(self, q, q_next):
            q_next[0] = 1e3
            q[:] = math.nan
            return GuardReport(1.0, 1.0, "")

    ctrl = robin_pin.JogController(full_robot, R, guard=Writing())
    step = ctrl.step(full_robot.q0, np.array([0.02, 0, 0, 0, 0]), 0.01)
    assert np.all(step.q <= ctrl.upper) and np.isfinite(step.q).all()


@pytest.mark.parametrize("scale", ["0.5", True, np.array([0.5]), None])
def test_a_guard_report_scale_that_is_not_a_number_is_refused(full_robot, scale):
    from robin_pin.jog import GuardReport

    class Bad:
        def check(self, q, q_next):
            return GuardReport(scale, 1.0, "")

    ctrl = robin_pin.JogController(full_robot, R, guard=Bad())
    with pytest.raises(robin_pin.ParameterError, match="must return a GuardReport"):
        ctrl.step(full_robot.q0, np.zeros(5), 0.01)


def test_arguments_of_the_wrong_kind_are_parameter_errors(full_robot, mounted_alternative):
    conventional = robin_pin.load("conventional")
    for call, match in (
        (lambda: robin_pin.JogController(full_robot, R, joint_weights=5.0), "joint_weights"),
        (lambda: robin_pin.JogController(full_robot, R, tasks=1), "tasks must be a sequence"),
        (
            lambda: robin_pin.conventional_controller(conventional, R, tasks=[]),
            "conventional_controller sets tasks itself",
        ),
        (
            lambda: robin_pin.alternative_controller(mounted_alternative, points=()),
            "alternative_controller sets points itself",
        ),
    ):
        with pytest.raises(robin_pin.ParameterError, match=match):
            call()


@pytest.mark.parametrize("x", [1e200, 1e4, -2e3])
def test_developed_view_refuses_a_placement_kilometres_away(x):
    placement = pin.SE3(np.eye(3), np.array([x, 0.0, 0.1]))
    with pytest.raises(robin_pin.ConfigurationError, match="outside its range"):
        robin_pin.developed_view(placement, R)


def test_load_refuses_a_base_kilometres_away_and_limits_without_home():
    with pytest.raises(robin_pin.ParameterError, match=r"base translation .* outside"):
        robin_pin.load("alternative", base=pin.SE3(np.eye(3), np.array([1e300, 0.0, 0.0])))
    with pytest.raises(robin_pin.ParameterError, match="home posture has joint_2"):
        robin_pin.load(arm_limit=0.01)
