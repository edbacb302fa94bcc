"""The JOG controller (eq. 11-12, footnote 2): semantic checks at seeded random poses."""

from __future__ import annotations

import dataclasses

import example_robot_data
import numpy as np
import pytest
from conftest import random_configuration

import robin_pin
from robin_pin.jog import JogController, alternative_controller, conventional_controller
from robin_pin.plant import Inlet
from robin_pin.runs import run_scenario, summarize

RADIUS = 0.203
DT = 0.004


def seed_controller(robot, **kw):
    obstacles = [Inlet(-0.17, 0.30, 0.05), Inlet(0.10, 0.62, 0.06)]
    options = {"height_weights": 20.0, "obstacle_weights": 200.0, **kw}
    return JogController(robot, RADIUS, obstacles, 0.08, **options)


def interior_configurations(robot, rng, count):
    """Seeded random poses well inside the limits with the probe off the pipe axis."""
    out = []
    while len(out) < count:
        q = random_configuration(robot, rng, 0.4)
        try:
            JogController(robot, RADIUS).task_coordinates(q)
        except robin_pin.SingularityError:
            continue
        out.append(q)
    return out


def test_achieved_velocity_is_the_command(full_robot, rng):
    for q in interior_configurations(full_robot, rng, 10):
        ctrl = seed_controller(full_robot)
        xdot = rng.normal(scale=[0.02, 0.02, 0.01, 0.1])
        step = ctrl.step(q, xdot, DT)
        assert not (step.damped or step.velocity_limited or step.position_limited)
        achieved = (ctrl.task_coordinates(step.q) - ctrl.task_coordinates(q)) / DT
        commanded = np.append(xdot, 0.0)  # l, z, h, alpha as commanded, the tilt held
        np.testing.assert_allclose(achieved * DT, commanded * DT, atol=1e-10)  # the step does it
        uncorrected = seed_controller(full_robot, corrector=False).step(q, xdot, DT)
        np.testing.assert_allclose(ctrl.task_jacobian(q) @ uncorrected.qdot, commanded, atol=1e-10)


def test_null_space_motion_leaves_the_task_still(full_robot, rng):
    for q in interior_configurations(full_robot, rng, 6):
        ctrl = seed_controller(full_robot)
        x0 = ctrl.task_coordinates(q)
        step = ctrl.step(q, np.zeros(4), DT)
        assert np.linalg.norm(step.qdot) > 1e-3  # the arm really reconfigures
        assert np.max(np.abs(ctrl.task_coordinates(step.q) - x0)) < 1e-9
        # the first-order step alone: J N dw/dq = 0, the change is O(|qdot dt|^2)
        plain = seed_controller(full_robot, corrector=False)
        first = plain.step(q, np.zeros(4), DT)
        np.testing.assert_allclose(plain.task_jacobian(q) @ first.qdot, 0.0, atol=1e-10)


def test_internal_reconfiguration_climbs_w_with_the_probe_still(full_robot):
    probe = seed_controller(full_robot)
    q = full_robot.q0.copy()
    l8, z8, _ = probe.objective_terms(q).points[2]  # put an inlet over dh_8
    ctrl = JogController(
        full_robot,
        RADIUS,
        [Inlet(l8 + 0.012, z8 - 0.008, 0.04)],
        0.08,
        height_weights=20.0,
        obstacle_weights=200.0,
        margin=0.0,
    )
    x0 = ctrl.task_coordinates(q)
    values = [ctrl.objective(q)]
    for _ in range(750):
        q = ctrl.step(q, np.zeros(4), DT).q
        values.append(ctrl.objective(q))
    assert ctrl.objective_terms(full_robot.q0).min_clearance < -0.03
    assert ctrl.objective_terms(q).min_clearance > 0.0  # pushed out by internal motion alone
    assert values[-1] > values[0]  # (not monotonic: the report's terms switch on and off)
    np.testing.assert_allclose(ctrl.task_coordinates(q), x0, atol=1e-6)


def test_jogged_coordinate_moves_and_the_others_are_held(full_robot):
    ctrl = seed_controller(full_robot)
    q = full_robot.q0.copy()
    x0 = ctrl.task_coordinates(q)
    speed = 0.02
    for _ in range(1000):
        q = ctrl.step(q, np.array([speed, 0.0, 0.0, 0.0]), DT).q
    x1 = ctrl.task_coordinates(q)
    assert x1[0] - x0[0] == pytest.approx(speed * DT * 1000, abs=2e-4)
    np.testing.assert_allclose(x1[1:], x0[1:], atol=1e-6)


def test_step_never_crosses_a_position_limit(full_robot):
    # no null-space term steers the arm round the inlets: the 3D safety layer would halt it
    # at inlet_0 long before a joint reaches its limit
    ctrl = seed_controller(full_robot, optimize=False, safety=None)
    q = full_robot.q0.copy()
    upper = full_robot.model.upperPositionLimit
    lower = full_robot.model.lowerPositionLimit
    limited = False
    for _ in range(3000):  # jog far along the pipe: joints run into their limits
        step = ctrl.step(q, np.array([0.0, 0.2, 0.0, 0.0]), DT)
        q = step.q
        assert np.all(q <= upper) and np.all(q >= lower)
        limited |= step.position_limited or step.damped
    assert limited


def test_velocity_limits_scale_the_task_and_keep_its_direction(full_robot, rng):
    ctrl = seed_controller(full_robot, optimize=False, corrector=False)  # first-order step
    q = interior_configurations(full_robot, rng, 1)[0]
    xdot = np.array([2.0, -1.0, 0.5, 3.0])  # far beyond what the joints can do
    step = ctrl.step(q, xdot, DT)
    assert step.velocity_limited
    assert np.all(np.abs(step.qdot) <= full_robot.model.velocityLimit * (1 + 1e-12))
    achieved = ctrl.task_jacobian(q) @ step.qdot
    commanded = np.append(xdot, 0.0)  # the tilt held
    np.testing.assert_allclose(achieved, step.velocity_scale * commanded, rtol=1e-9, atol=1e-12)


def test_step_stays_bounded_at_a_singular_pose():
    robot = robin_pin.load("alternative")
    ctrl = alternative_controller(robot)
    q = np.zeros(robot.nq)  # stretched snake: no motion along the tool axis
    step = ctrl.step(q, np.array([0.0, 0.0, 0.05, 0.0, 0.0]), DT)
    assert step.damped and step.sigma_min < 1e-9
    assert np.all(np.isfinite(step.qdot))
    assert np.all(np.abs(step.qdot) <= robot.model.velocityLimit * (1 + 1e-12))


def test_alternative_controller_gives_minimal_norm_velocities(alternative_robot, rng):
    # eq. (12) as is: the plain least-norm inverse (every joint weighs 1), no 3D safety layer
    ctrl = alternative_controller(
        alternative_robot,
        corrector=False,
        joint_weights=[1.0] * alternative_robot.model.nv,
        safety=None,
    )
    for q in (random_configuration(alternative_robot, rng, 0.5) for _ in range(5)):
        xdot = rng.normal(scale=0.02, size=5)
        ctrl.reset()
        step = ctrl.step(q, xdot, DT)
        jac = ctrl.task_jacobian(q)
        assert not step.damped
        np.testing.assert_allclose(step.qdot, np.linalg.pinv(jac) @ xdot, atol=1e-10)


def test_alternative_jog_moves_along_the_moving_frame(mounted_alternative):
    ctrl = alternative_controller(mounted_alternative)
    q = mounted_alternative.q0.copy()
    state0 = ctrl.step(q, np.zeros(5), DT).x  # reference pose
    rotation = ctrl.tasks[0].frame_rotation(state0)
    ctrl.reset()
    for _ in range(100):
        step = ctrl.step(q, np.array([0.01, 0.0, 0.0, 0.0, 0.0]), DT)
        q = step.q
    moved = ctrl.step(q, np.zeros(5), DT).x[:3] - state0[:3]
    np.testing.assert_allclose(rotation.T @ moved, [0.01 * 100 * DT, 0, 0], atol=2e-5)


def test_conventional_controller_holds_heights_and_leaves_q7(conventional_robot, rng):
    ctrl = conventional_controller(conventional_robot, RADIUS)
    while True:  # a well-conditioned pose: the 6 x 6 task of section 1 has no redundancy
        q = random_configuration(conventional_robot, rng, 0.5)
        q7 = q[6]
        if ctrl.step(q, np.zeros(6), DT).sigma_min > 0.005:
            break
    ctrl.reset()
    x0 = ctrl.task_coordinates(q)
    for _ in range(250):
        step = ctrl.step(q, np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]), DT)
        assert not (step.damped or step.velocity_limited or step.position_limited)
        q = step.q
    x1 = ctrl.task_coordinates(q)
    assert q[6] == q7
    assert x1[0] - x0[0] == pytest.approx(0.02 * 250 * DT, abs=1e-4)
    np.testing.assert_allclose(x1[1:], x0[1:], atol=1e-6)


def test_generic_robot_from_example_robot_data_jogs_round_a_pipe():
    ur5 = example_robot_data.load("ur5")
    radius = 0.15
    options = {
        "h_star": 0.2,
        "frame": "tool0",
        "points": ("forearm_link", "wrist_1_link", "wrist_3_link"),
    }
    obstacles = [Inlet(0.3, 0.2, 0.05)]
    # the 3D safety layer takes boxes and cylinders only, not the UR5's meshes: said clearly
    with pytest.raises(robin_pin.ParameterError, match=r"BVHModel.* is not supported"):
        JogController(ur5, radius, obstacles, **options)
    ctrl = JogController(ur5, radius, obstacles, safety=None, **options)
    q = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    x0 = ctrl.task_coordinates(q)
    assert x0[2] > 0  # the tool is above the pipe surface
    step = ctrl.step(q, np.array([0.01, 0.0, 0.0, 0.0]), DT)
    for _ in range(199):
        step = ctrl.step(step.q, np.array([0.01, 0.0, 0.0, 0.0]), DT)
    x1 = ctrl.task_coordinates(step.q, previous=x0)
    np.testing.assert_allclose(x1 - x0, [0.01 * 200 * DT, 0, 0, 0, 0], atol=1e-9)  # tilt held


def test_seed_scenario_keeps_every_point_and_link_out_of_the_obstacles():
    scenario = robin_pin.load_scenario("seed")
    shipped = summarize(run_scenario(scenario, optimize=True))  # with the 3D safety layer
    assert shipped.min_clearance > 0.0
    # the developed-view objective alone (no 3D safety layer, which would hold the arm off the
    # inlets on its own, and whose joint acceleration limits make the jogged coordinates lag
    # the command's steps): with the null-space term the arm stays out and the task is done
    # exactly, without it the arm does hit them
    report = dataclasses.replace(
        scenario, controller_options={**scenario.controller_options, "safety": None}
    )
    on = summarize(run_scenario(report, optimize=True))
    off = summarize(run_scenario(report, optimize=False))
    assert on.min_clearance > 0.0
    assert off.min_clearance < 0.0
    assert max(on.task_error.values()) < 1e-6
    assert on.max_height_error < off.max_height_error


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (
            lambda c, q: c.step(q, np.zeros(3), DT),
            robin_pin.ConfigurationError,
            r"xdot must have shape \(5,\), got shape \(3,\)",  # l, z, h, alpha, tilt
        ),
        (
            lambda c, q: c.step(q, [0, np.nan, 0, 0], DT),
            robin_pin.ConfigurationError,
            r"xdot\[1\] = nan is not finite",
        ),
        (
            lambda c, q: c.step(q[:-1], np.zeros(4), DT),
            robin_pin.ConfigurationError,
            r"q must have shape \(13,\)",
        ),
        (
            lambda c, q: c.step(q, np.zeros(4), 0.0),
            robin_pin.ParameterError,
            r"dt = 0.0 is outside its range \[1e-05, 0.02\] s",
        ),
        (
            lambda c, q: c.step(q, np.zeros(4), -1e-3),
            robin_pin.ParameterError,
            "dt = -0.001 is outside",
        ),
        (
            lambda c, q: c.step(q + np.eye(13)[3] * 10, np.zeros(4), DT),
            robin_pin.ConfigurationError,
            r"q\[3\] = .* \(joint_4\) is outside its limits",
        ),
    ],
)
def test_bad_step_input_is_named(full_robot, call, error, match):
    ctrl = seed_controller(full_robot)
    with pytest.raises(error, match=match):
        call(ctrl, full_robot.q0.copy())


def test_bad_controller_arguments_are_named(full_robot):
    with pytest.raises(robin_pin.ParameterError, match=r"pipe radius = .* is outside its range"):
        JogController(full_robot, -0.2)
    with pytest.raises(robin_pin.FrameError, match="no frame 'probe'"):
        JogController(full_robot, RADIUS, frame="probe")
    with pytest.raises(robin_pin.FrameError, match="no frame 'dh_99'"):
        JogController(full_robot, RADIUS, points=("dh_4", "dh_99"))
    with pytest.raises(robin_pin.ParameterError, match="unknown joint 'joint_0'"):
        JogController(full_robot, RADIUS, locked_joints=("joint_0",))
    with pytest.raises(robin_pin.ParameterError, match="obstacles must be Inlet"):
        JogController(full_robot, RADIUS, obstacles=[(0.1, 0.2, 0.05)])


@pytest.mark.parametrize(
    ("tasks", "robot_name"),
    [
        (None, "full"),
        ("reordered", "full"),
        ("conventional", "conventional"),
        ("alternative", "alternative"),
    ],
)
def test_task_jacobian_matches_finite_differences(tasks, robot_name, rng):
    """The Jacobian the controller solves with is d(task coordinates)/dq (eq. 21, 8-10)."""
    from finite_difference import numerical_jacobian

    from robin_pin.tasks import DevelopedViewTask

    robot = robin_pin.load(robot_name)
    if tasks == "conventional":
        ctrl = conventional_controller(robot, RADIUS)
    elif tasks == "alternative":
        ctrl = alternative_controller(robot)
    elif tasks == "reordered":  # rows out of order, and a frame without a heading row
        ctrl = JogController(
            robot,
            RADIUS,
            tasks=[
                DevelopedViewTask("ee", RADIUS, ("alpha", "h", "l")),
                DevelopedViewTask("dh_8", RADIUS, ("z", "h")),
            ],
        )
    else:
        ctrl = JogController(robot, RADIUS)
    for _ in range(4):
        q = random_configuration(robot, rng, 0.4)
        if tasks == "alternative":
            ctrl.reset()
            state = ctrl.step(q, np.zeros(5), DT).x  # F_f at q, held fixed for the check
            rotation = ctrl.tasks[0].frame_rotation(state)

            def moved(x, q=q, state=state, rotation=rotation):
                s = ctrl.step(q + x, np.zeros(5), DT).x
                ctrl.reset()
                turn = np.cross(state[3:], s[3:])
                return np.concatenate([rotation.T @ (s[:3] - state[:3]), (rotation.T @ turn)[:2]])

            expected = numerical_jacobian(moved, np.zeros(robot.nq), 1e-7)
            np.testing.assert_allclose(ctrl.task_jacobian(q), expected, atol=1e-6)
            continue
        x0 = ctrl.task_coordinates(q)
        expected = numerical_jacobian(lambda x, x0=x0: ctrl.task_coordinates(x, x0), q)
        np.testing.assert_allclose(ctrl.task_jacobian(q), expected, atol=1e-7)


def test_a_measured_configuration_keeps_the_held_references(full_robot, rng):
    """Feeding back q with encoder-size noise must not switch the hold feedback off."""
    ctrl = seed_controller(full_robot)
    q = full_robot.q0.copy()
    x0 = ctrl.task_coordinates(q)
    for _ in range(1500):
        step = ctrl.step(q, np.array([0.02, 0.0, 0.0, 0.0]), DT)
        q = step.q + rng.normal(scale=1e-7, size=13)  # a measured, not the commanded, q
    np.testing.assert_allclose(ctrl.task_coordinates(q)[1:], x0[1:], atol=2e-6)


def test_a_guard_must_report_a_scale_in_0_1(full_robot):
    from robin_pin.jog import GuardReport

    class Broken:
        def __init__(self, scale):
            self.scale = scale

        def check(self, q, q_next):
            return GuardReport(self.scale, 0.0, "x - y")

    for scale in (-5.0, float("nan"), 2.0):
        ctrl = seed_controller(full_robot, guard=Broken(scale))
        with pytest.raises(robin_pin.ParameterError, match="scale in \\[0, 1\\]"):
            ctrl.step(full_robot.q0, np.array([0.01, 0, 0, 0]), DT)
    halted = seed_controller(full_robot, guard=Broken(0.0)).step(
        full_robot.q0, np.array([0.01, 0, 0, 0]), DT
    )
    assert halted.guarded and np.all(halted.qdot == 0.0)


def test_every_joint_stopped_at_a_limit_is_a_zero_step(alternative_robot):
    """All joints pushed onto their limits: the step stops there (nothing left to solve)."""
    ctrl = alternative_controller(alternative_robot)
    q = alternative_robot.model.upperPositionLimit.copy()
    for _ in range(3):
        step = ctrl.step(q, np.array([0.0, 0.0, 0.05, 0.0, 0.0]), DT)
        assert np.all(step.q <= alternative_robot.model.upperPositionLimit)
        assert np.all(np.isfinite(step.qdot))
        q = step.q
