"""The compiled JOG step (issue 5) computes what the plain Python path computes.

The controller compiles stacks of DevelopedViewTask into one kernel; any other task goes
through the Python path (task.evaluate, task.error, Objective.gradient). A task that only
delegates to a DevelopedViewTask is not compiled, so the two paths can be compared on the
same run. The kernels' own pieces are checked against Pinocchio and numpy.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration
from finite_difference import numerical_jacobian

import robin_pin
import robin_pin.jog
from robin_pin import Inlet, JogController
from robin_pin.kinematics import lwa_jacobians, placement_table, support_mask
from robin_pin.solver import symmetric_eigen
from robin_pin.tasks import DevelopedViewTask, developed_view_arrays, developed_view_stack

RADIUS = 0.203
OPTIONS = {"height_weights": 20.0, "obstacle_weights": 200.0}
FIELDS = ("q", "qdot", "x", "error", "sigma_min", "damping", "velocity_scale", "null_space_scale")


class Delegating:
    """A DevelopedViewTask seen through a plain object: the controller cannot compile it."""

    def __init__(self, task: DevelopedViewTask) -> None:
        self.task = task
        self.frames, self.labels = task.frames, task.labels

    def evaluate(self, placements, jacobians, previous):
        return self.task.evaluate(placements, jacobians, previous)

    def measure(self, placements, previous):
        return self.task.measure(placements, previous)

    def error(self, reference, state):
        return self.task.error(reference, state)

    def slide(self, reference, state, jogged):
        return self.task.slide(reference, state, jogged)


def obstacles_near(controller, q):
    """A circle on extremal point 2, an inlet on the middle of link 3-4, one far away."""
    points = controller.objective_terms(q).points
    link = 0.5 * (points[2] + points[3])
    return [
        Inlet(points[1, 0] + 0.01, points[1, 1] - 0.01, 0.03),
        Inlet(link[0] - 0.01, link[1] + 0.015, 0.03, envelope="exact"),
        Inlet(-0.4, 1.2, 0.05, weight=2.0),
    ]


class Free:
    """A guard that never slows: a controller with it takes the general path (Python
    orchestration of the compiled pieces) instead of the one-call compiled step."""

    def check(self, q, q_next):
        return robin_pin.jog.GuardReport(1.0, np.inf, "")


def run(controller, q, rng, steps=40, dt=0.01):
    """A seeded jog: bursts of random commands on one coordinate at a time, a measured q
    (perturbed) halfway, and a few tracking steps at the end."""
    out = []
    for k in range(steps):
        xdot = np.zeros(controller.dim)
        if k % 10 < 6:
            xdot[k % controller.dim] = rng.normal(0.0, 0.04)
        if k == steps // 2:
            q = q + rng.normal(0.0, 1e-6, q.size)
        step = controller.step(q, xdot, dt)
        out.append(step)
        q = step.q
    for k in range(5):
        step = controller.step(q, np.zeros(controller.dim), dt, target=out[-1].x + 1e-3 * k)
        out.append(step)
        q = step.q
    return out


def assert_same_runs(a, b, atol):
    assert len(a) == len(b)
    for sa, sb in zip(a, b, strict=True):
        for name in FIELDS:
            np.testing.assert_allclose(getattr(sa, name), getattr(sb, name), rtol=0, atol=atol)
        assert sa.limited_joints == sb.limited_joints


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"margin": 0.0},
        {"joint_limit_gain": 2.0, "locked_joints": ("joint_3",)},
        {"corrector": False, "null_space_gain": 0.5},
        {"optimize": False},
    ],
    ids=["default", "report-form", "centring-locked", "no-corrector", "no-null-space"],
)
def test_compiled_step_equals_the_python_path(full_robot, rng, options):
    q0 = random_configuration(full_robot, rng, 0.3)
    probe = JogController(full_robot, RADIUS)
    obstacles = obstacles_near(probe, q0)
    compiled = JogController(full_robot, RADIUS, obstacles, **OPTIONS, **options)
    task = Delegating(DevelopedViewTask("ee", RADIUS))
    plain = JogController(full_robot, RADIUS, obstacles, tasks=[task], **OPTIONS, **options)
    assert compiled._stack is not None and plain._stack is None
    seed = int(rng.integers(1 << 30))
    a = run(compiled, q0, np.random.default_rng(seed))
    b = run(plain, q0, np.random.default_rng(seed))
    assert_same_runs(a, b, 1e-12)
    if options.get("optimize", True):  # the null space did work on this run
        assert any(s.null_space_scale > 0 for s in a)


def test_compiled_conventional_controller_equals_the_python_path(conventional_robot, rng):
    # four tasks on four frames; sigma_min is ~3e-3 here, so the rounding of J (1e-17,
    # from Pinocchio's frame Jacobians in one path and data.J in the other) is amplified
    # by cond(J)^2 ~ 1e5 in the damping and the solve: compared to 1e-9
    compiled = robin_pin.conventional_controller(conventional_robot, RADIUS)
    tasks = [Delegating(t) for t in compiled.tasks]
    options = {"points": (), "locked_joints": ("joint_7",), "damping_threshold": 1e-3}
    plain = JogController(conventional_robot, RADIUS, tasks=tasks, **options)
    assert compiled._stack is not None and plain._stack is None
    q0 = random_configuration(conventional_robot, rng, 0.3)
    q0[6] = 0.0
    a = run(compiled, q0, np.random.default_rng(3))
    b = run(plain, q0, np.random.default_rng(3))
    assert_same_runs(a, b, 1e-9)


def test_placements_read_in_place_or_copied_give_the_same_steps(full_robot, rng, monkeypatch):
    q0 = random_configuration(full_robot, rng, 0.3)
    # the general path (a guard) reads the placements in place or copies them
    inlets = [robin_pin.Inlet(0.05, 0.5, 0.05)]
    live = JogController(full_robot, RADIUS, inlets, guard=Free(), **OPTIONS)
    monkeypatch.setattr(robin_pin.jog.controller, "placement_table", lambda data: None)
    copied = JogController(full_robot, RADIUS, inlets, guard=Free(), **OPTIONS)
    assert not live._copied and copied._copied
    assert_same_runs(
        run(live, q0, np.random.default_rng(1)), run(copied, q0, np.random.default_rng(1)), 0.0
    )


def test_placement_table_follows_every_kinematics_pass(full_robot, rng):
    model = full_robot.model
    data = model.createData()
    table = placement_table(data)
    assert table is not None and table.shape == (model.nframes, 12)
    assert not table.flags.writeable
    for _ in range(5):
        pin.framesForwardKinematics(model, data, random_configuration(full_robot, rng))
        for i, m in enumerate(data.oMf):
            np.testing.assert_array_equal(table[i, :9], m.rotation.ravel(order="F"))
            np.testing.assert_array_equal(table[i, 9:], m.translation)


@pytest.mark.parametrize("name", ["full", "conventional", "alternative"])
def test_lwa_jacobians_are_pinocchios_frame_jacobians(name, rng):
    robot = robin_pin.load(name)
    model, data = robot.model, robot.model.createData()
    ids = list(range(model.nframes))
    support = support_mask(model, ids)
    for _ in range(5):
        q = random_configuration(robot, rng)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        origins = np.array([data.oMf[i].translation for i in ids])
        ours = lwa_jacobians(data.J, support, origins)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        theirs = np.array([pin.getFrameJacobian(model, data, i, lwa) for i in ids])
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-14)


def test_compiled_developed_view_is_the_task_and_its_derivative(full_robot, rng):
    tasks = [
        DevelopedViewTask("ee", RADIUS),
        DevelopedViewTask("dh_8", RADIUS, ("h", "l")),
        DevelopedViewTask("ee", 0.25, ("alpha",)),
    ]
    controller = JogController(full_robot, RADIUS, tasks=tasks)
    frames = controller._frames
    slots, kinds, radii = developed_view_arrays(tasks, frames)
    model, data = full_robot.model, full_robot.model.createData()
    ids = [model.getFrameId(f) for f in frames]
    support = support_mask(model, ids)

    def stack(q, jacobian):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        origins = np.array([data.oMf[i].translation for i in ids])
        axes = np.array([data.oMf[i].rotation[:, 2] for i in ids])
        jacobians = lwa_jacobians(data.J, support, origins) if jacobian else np.zeros((0, 6, 0))
        status, state, jac = developed_view_stack(
            jacobians, origins, axes, slots, kinds, radii, np.zeros(len(slots)), False
        )
        assert status == 0
        return state, jac

    for _ in range(5):
        q = random_configuration(full_robot, rng, 0.5)
        state, jac = stack(q, True)
        np.testing.assert_allclose(state, controller.task_coordinates(q), rtol=0, atol=1e-14)
        np.testing.assert_allclose(jac, controller.task_jacobian(q), rtol=0, atol=1e-12)
        fd = numerical_jacobian(lambda x: stack(x, False)[0], q)
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-7)


def spectra(rng):
    """4 x 4 symmetric matrices: random SPD, nearly singular, singular, repeated
    eigenvalues, diagonal, indefinite."""
    a = rng.normal(size=(4, 13))
    yield a @ a.T
    b = a.copy()
    b[3] = b[2] + 1e-7 * rng.normal(size=13)
    yield b @ b.T
    b[3] = b[2]
    yield b @ b.T
    q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    yield q @ np.diag([1.0, 1.0, 2.0, 2.0]) @ q.T
    yield np.diag([3.0, 1e-9, 2.0, 0.0])
    c = rng.normal(size=(4, 4))
    yield c + c.T


def test_symmetric_eigen_is_an_orthonormal_eigendecomposition(rng):
    for _ in range(10):
        for matrix in spectra(rng):
            values, vectors = symmetric_eigen(matrix)
            scale = np.abs(matrix).max()
            np.testing.assert_allclose(values, np.linalg.eigvalsh(matrix), atol=1e-14 * scale)
            assert np.all(np.diff(values) >= 0)
            np.testing.assert_allclose(vectors.T @ vectors, np.eye(4), rtol=0, atol=1e-14)
            rebuilt = vectors @ np.diag(values) @ vectors.T
            np.testing.assert_allclose(rebuilt, matrix, rtol=0, atol=1e-14 * scale)


def test_a_configuration_just_outside_its_limits_is_the_clipped_one(full_robot, rng):
    a = JogController(full_robot, RADIUS)
    b = JogController(full_robot, RADIUS)
    q = random_configuration(full_robot, rng, 0.5)
    q[2] = full_robot.model.upperPositionLimit[2]
    outside = q.copy()
    outside[2] += 5e-10  # within the tolerance of the limit check
    xdot = np.array([0.01, 0.0, 0.0, 0.0])
    sa, sb = a.step(outside, xdot, 0.01), b.step(q, xdot, 0.01)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))


def test_the_controllers_limits_and_objective_are_read_only(full_robot):
    controller = JogController(full_robot, RADIUS)
    with pytest.raises(ValueError, match="read-only"):
        controller.lower[0] = 0.0
    for name in ("lower", "upper", "velocity_limit", "objective_function"):
        with pytest.raises(AttributeError):
            setattr(controller, name, getattr(controller, name))


def test_an_extremal_point_on_the_pipe_axis_is_a_singularity_error(full_robot):
    # dh_1 (the rail's frame) lies on the pipe axis at every configuration
    controller = JogController(full_robot, RADIUS, points=("dh_4", "dh_1", "ee"))
    with pytest.raises(robin_pin.SingularityError, match="pipe axis"):
        controller.step(full_robot.q0, np.zeros(4), 0.01)
    with pytest.raises(robin_pin.SingularityError, match="pipe axis"):
        controller.objective_gradient(full_robot.q0)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_read_only_and_strided_inputs_give_the_steps_of_plain_arrays(full_robot, rng, compiled):
    def make():
        tasks = None if compiled else [Delegating(DevelopedViewTask("ee", RADIUS))]
        return JogController(full_robot, RADIUS, tasks=tasks)

    q = random_configuration(full_robot, rng, 0.3)
    xdot = np.array([0.01, -0.02, 0.0, 0.1])
    plain, odd = make(), make()
    frozen_q = q.copy()
    frozen_q.flags.writeable = False
    column = np.zeros((4, 2))
    column[:, 0] = xdot  # a strided view
    a = plain.step(q, xdot, 0.01)
    b = odd.step(frozen_q, column[:, 0], 0.01)
    target = a.x + 0.001
    frozen_target = target.copy()
    frozen_target.flags.writeable = False
    a, b = plain.step(a.q, xdot, 0.01, target=target), odd.step(b.q, xdot, 0.01, frozen_target)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(column[:, 0], xdot)  # the caller's arrays are not touched


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_the_held_target_is_the_controllers_copy(full_robot, rng, compiled):
    tasks = None if compiled else [Delegating(DevelopedViewTask("ee", RADIUS))]
    controller = JogController(full_robot, RADIUS, tasks=tasks)
    q, still = random_configuration(full_robot, rng, 0.3), np.zeros(4)
    step = controller.step(q, still, 0.01)
    assert step.x.shape == (5,)  # l, z, h, alpha and the tilt (held like the others)
    target = step.x + np.array([0.0, 0.01, 0.0, 0.0, 0.0])
    step = controller.step(step.q, still, 0.01, target=target)
    held = step.x + step.error  # the target the controller holds
    target += 0.5  # the caller reuses its buffer
    step = controller.step(step.q, still, 0.01)
    np.testing.assert_allclose(step.x + step.error, held, rtol=0, atol=1e-12)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_a_target_that_overflows_the_command_is_named_and_changes_nothing(
    full_robot, rng, compiled
):
    tasks = None if compiled else [Delegating(DevelopedViewTask("ee", RADIUS))]
    controller = JogController(full_robot, RADIUS, tasks=tasks)
    q, still = random_configuration(full_robot, rng, 0.3), np.zeros(4)
    first = controller.step(q, still, 0.01)
    far = first.x + np.array([1e308, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(robin_pin.ConfigurationError, match=r"overflows: xdot = .*, e = \["):
        controller.step(first.q, still, 0.01, target=far)
    step = controller.step(first.q, still, 0.01)  # holds what it held before
    np.testing.assert_allclose(step.x + step.error, first.x, rtol=0, atol=1e-12)


def test_settings_changed_between_steps_are_checked(full_robot):
    controller = JogController(full_robot, RADIUS)
    with pytest.raises(robin_pin.ParameterError, match="null_space_gain"):
        controller.null_space_gain = -1.0
    with pytest.raises(robin_pin.ParameterError, match="damping_threshold"):
        controller.damping_threshold = 0.0
    with pytest.raises(robin_pin.ParameterError, match="corrector must be True or False"):
        controller.corrector = 1
    controller.feedback_gain = 5  # an int is taken as a float
    assert type(controller.feedback_gain) is float and controller.feedback_gain == 5.0


@pytest.mark.parametrize("kind", ["h_down", "z_across", "random", "full_turn"])
def test_the_one_call_step_equals_the_general_path_in_3d(kind):
    """Generated scenarios where the 3D layer slows and halts (dampers resolved in the null
    space, by bisection, halts) and the acceleration limits act: the one-call compiled step
    and the general path give the same steps (1e-12) and the same safety reports."""
    import scenario_family

    from robin_pin.scenario import parse_scenario

    raw = scenario_family.family(seed=23, count=1, kinds=(kind,))[0]
    scenario = parse_scenario(raw, raw["name"])
    robot = scenario.load_robot()
    fast, general = scenario.controller(robot), scenario.controller(robot, guard=Free())
    assert fast._core is not None
    q = scenario.start_configuration(robot)
    commands = [s.xdot for s in scenario.script for _ in range(round(s.duration / scenario.dt))]
    slowed = accelerated = 0
    for xdot in commands[:400]:
        a, b = fast.step(q, xdot, scenario.dt), general.step(q, xdot, scenario.dt)
        for name in FIELDS:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12)
        assert a.limited_joints == b.limited_joints
        sa, sb = a.safety, b.safety
        assert (sa.halted, sa.reason, sa.closest, sa.task_limited) == (
            sb.halted, sb.reason, sb.closest, sb.task_limited,
        )  # fmt: skip
        assert (sa.acceleration_limited, sa.heading_singular) == (
            sb.acceleration_limited, sb.heading_singular,
        )  # fmt: skip
        np.testing.assert_allclose(sa.scale, sb.scale, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sa.clearance, sb.clearance, rtol=0, atol=1e-12)
        slowed += sa.slowed
        accelerated += sa.acceleration_limited
        q = a.q
    if kind == "h_down":  # the layer did work on this run
        assert slowed > 0 and accelerated > 0


def test_switching_between_the_paths_mid_run_keeps_the_steps(full_robot, rng):
    """A guard set and removed every few steps moves the controller between the one-call
    step and the general path: its steps equal a twin's that stays on the general path,
    through a reset and a tracking segment too."""
    q0 = random_configuration(full_robot, rng, 0.3)
    inlets = obstacles_near(JogController(full_robot, RADIUS), q0)
    switching = JogController(full_robot, RADIUS, inlets, **OPTIONS)
    general = JogController(full_robot, RADIUS, inlets, guard=Free(), **OPTIONS)
    q = q0
    for k in range(60):
        switching.guard = Free() if (k // 4) % 2 else None
        if k == 30:
            switching.reset()
            general.reset()
        xdot = np.zeros(5)
        xdot[k % 4] = rng.normal(0.0, 0.03)
        target = None if k < 50 else general.task_coordinates(q) + 1e-4
        a = switching.step(q, xdot, 0.01, target=target)
        b = general.step(q, xdot, 0.01, target=target)
        for name in FIELDS:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12)
        q = a.q
