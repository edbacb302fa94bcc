"""Property-based tests (hypothesis) of the JOG controller and the developed view (issue 6).

Over random link lengths, configurations (inside and on the joint limits), commands,
obstacles and time steps: a step never returns NaN or inf, never leaves the joint position
limits, never exceeds the joint velocity limits; it stays bounded at and near singular poses
(stretched arm, x_6 parallel to the base z axis for the alternative part); a frame on the
pipe axis raises SingularityError, never NaN; l stays continuous while the rail turns round
the pipe several times. Derandomized, no example database: the same examples on every run.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import robin_pin
from robin_pin.developed_view import SINGULAR_TOLERANCE, coordinates, gradient, wrap_l
from robin_pin.kinematics import LWA

PROPERTY = settings(
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=40,
    # no shrinking: a failure reports its first example at once (and the run stays short)
    phases=(Phase.explicit, Phase.reuse, Phase.generate),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
FEW = settings(PROPERTY, max_examples=12)

# -- strategies ----------------------------------------------------------------------------


@st.composite
def lengths(draw) -> dict[str, float]:
    """Plausible ROBIN link lengths [m] with L1 > pipe radius (robin_pin.load(**params))."""
    radius = draw(st.floats(0.05, 0.4))
    params = {f"L{i}": draw(st.floats(0.03, 0.4)) for i in range(2, 8)}
    params["pipe_radius"] = radius
    params["L1"] = radius + draw(st.floats(0.02, 0.2))
    return params


def configurations(model: pin.Model):
    """Configurations inside the limits, some joints exactly on a limit."""
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    one = st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0]))
    return st.lists(one, min_size=model.nq, max_size=model.nq).map(
        lambda f: lower + np.array(f) * (upper - lower)
    )


def commands(dim: int, scale: tuple[float, ...]):
    """Task velocities, each coordinate zero (held) or up to its scale either way."""
    return st.tuples(*(st.one_of(st.just(0.0), st.floats(-s, s)) for s in (scale * dim)[:dim])).map(
        np.array
    )


time_steps = st.one_of(st.sampled_from([1e-3, 0.004, 0.02]), st.floats(1e-4, 0.02))


def obstacles(radius: float):
    return st.lists(
        st.builds(
            robin_pin.Inlet,
            l=st.floats(-math.pi * radius, math.pi * radius),
            z=st.floats(-0.3, 1.5),
            radius=st.floats(0.005, min(0.25, radius)),  # a branch is no wider than the pipe
            weight=st.floats(0.0, 5.0),
        ),
        max_size=3,
    )


# -- invariants ----------------------------------------------------------------------------


def check_step(controller: robin_pin.JogController, q: np.ndarray, step, dt: float) -> None:
    """What every step must satisfy, whatever the input."""
    for name in ("q", "qdot", "x", "error"):
        value = getattr(step, name)
        assert np.all(np.isfinite(value)), f"{name} not finite: {value}"
    for name in ("sigma_min", "damping", "velocity_scale", "null_space_scale"):
        assert math.isfinite(getattr(step, name)), name
    assert np.all(step.q >= controller.lower), step.q - controller.lower
    assert np.all(step.q <= controller.upper), controller.upper - step.q
    assert np.all(np.abs(step.qdot) <= controller.velocity_limit + 1e-12), (
        np.abs(step.qdot) - controller.velocity_limit
    )
    assert np.all(np.abs(step.q - q) <= controller.velocity_limit * dt + 1e-12)
    assert 0.0 <= step.velocity_scale <= 1.0
    assert 0.0 <= step.null_space_scale <= 1.0
    assert step.damping >= 0.0


def play(controller, q, xdot, dt, steps):
    out = []
    for _ in range(steps):
        step = controller.step(q, xdot, dt)
        check_step(controller, q, step, dt)
        out.append(step)
        q = step.q
    return out


# -- the full robot, the conventional and the alternative parts ---------------------------


@PROPERTY
@given(data=st.data(), params=lengths(), dt=time_steps, optimize=st.booleans())
def test_full_robot_step_is_finite_and_within_limits(data, params, dt, optimize):
    robot = robin_pin.load(**params)
    radius = params["pipe_radius"]
    controller = robin_pin.JogController(
        robot,
        radius,
        data.draw(obstacles(radius), label="obstacles"),
        h_star=data.draw(st.floats(0.0, 0.2), label="h_star"),
        height_weights=20.0,
        obstacle_weights=200.0,
        optimize=optimize,
    )
    q = data.draw(configurations(robot.model), label="q")
    xdot = data.draw(commands(4, (0.1, 0.1, 0.1, 1.0)), label="xdot")
    play(controller, q, xdot, dt, 4)


@PROPERTY
@given(data=st.data(), params=lengths(), dt=time_steps)
def test_conventional_step_is_finite_and_within_limits(data, params, dt):
    params = {k: v for k, v in params.items() if k in ("pipe_radius", "L1", "L2", "L3", "L4")}
    robot = robin_pin.load("conventional", **params)
    controller = robin_pin.conventional_controller(robot, params["pipe_radius"])
    q = data.draw(configurations(robot.model), label="q")
    xdot = data.draw(commands(6, (0.1, 0.1, 0.1, 1.0, 0.1, 0.1)), label="xdot")
    steps = play(controller, q, xdot, dt, 3)
    locked = controller.joint_names.index("joint_7")
    assert all(s.qdot[locked] == 0.0 for s in steps)


@st.composite
def rotations(draw) -> np.ndarray:
    quaternion = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(4)])
    if np.linalg.norm(quaternion) < 1e-3:
        quaternion = np.array([0.0, 0.0, 0.0, 1.0])
    quaternion /= np.linalg.norm(quaternion)
    return pin.Quaternion(*quaternion).toRotationMatrix()  # w, x, y, z


@PROPERTY
@given(data=st.data(), params=lengths(), dt=time_steps, rotation=rotations())
def test_alternative_step_is_finite_and_within_limits(data, params, dt, rotation):
    params = {k: v for k, v in params.items() if k in ("L5", "L6", "L7")}
    base = pin.SE3(rotation, np.array([0.1, -0.2, 0.3]))
    robot = robin_pin.load("alternative", base=base, **params)
    controller = robin_pin.alternative_controller(robot)
    q = data.draw(configurations(robot.model), label="q")
    xdot = data.draw(commands(5, (0.1, 0.1, 0.1, 1.0, 1.0)), label="xdot")
    play(controller, q, xdot, dt, 3)


# -- singular poses ------------------------------------------------------------------------


@FEW
@given(
    params=st.one_of(st.just({}), lengths()),
    offset=st.lists(st.floats(-1e-3, 1e-3), min_size=13, max_size=13),
    scale=st.sampled_from([0.0, 1e-9, 1e-6, 1.0]),
    xdot=commands(4, (0.1, 0.1, 0.1, 1.0)),
    dt=time_steps,
)
def test_stretched_arm_step_is_bounded(params, offset, scale, xdot, dt):
    """q = 0 stretches the arm and the snake (rank loss): damping keeps the step bounded."""
    robot = robin_pin.load(**params)
    radius = params.get("pipe_radius", robin_pin.default_parameters()["pipe_radius"])
    controller = robin_pin.JogController(robot, radius, height_weights=20.0)
    q = scale * np.array(offset)
    play(controller, q, xdot, dt, 3)  # the bounds are asserted inside play()


def test_stretched_arm_is_singular_and_damped(conventional_robot):
    """The 4-D developed-view task of the 13-DoF robot keeps full rank at q = 0 (sigma_min
    about 0.18); the 6-D task of the conventional part loses it there: damped, bounded."""
    controller = robin_pin.conventional_controller(conventional_robot, 0.203)
    q = np.zeros(7)
    xdot = np.array([0.05, 0.05, 0.02, 0.5, 0.01, -0.01])
    (step,) = play(controller, q, xdot, 0.004, 1)
    assert step.sigma_min < controller.damping_threshold
    assert step.damped
    play(controller, step.q, xdot, 0.004, 20)


@FEW
@given(
    offset=st.lists(st.floats(-1e-3, 1e-3), min_size=7, max_size=7),
    scale=st.sampled_from([0.0, 1e-9, 1e-6, 1.0]),
    xdot=commands(6, (0.1, 0.1, 0.1, 1.0, 0.1, 0.1)),
    dt=time_steps,
)
def test_conventional_stretched_arm_step_is_bounded(conventional_robot, offset, scale, xdot, dt):
    controller = robin_pin.conventional_controller(conventional_robot, 0.203)
    play(controller, scale * np.array(offset), xdot, dt, 3)


def _x6_up(q2: float) -> np.ndarray:
    """A pose of the alternative part with x_6 along the base z axis (q2 = +-pi/2)."""
    return np.array([0.3, q2, 0.0, 0.0, 0.0, 0.0])


@FEW
@given(
    sign=st.sampled_from([1.0, -1.0]),
    delta=st.one_of(st.just(0.0), st.floats(-1e-4, 1e-4)),
    xdot=commands(5, (0.1, 0.1, 0.1, 1.0, 1.0)),
    dt=time_steps,
)
def test_alternative_x6_parallel_to_base_z_is_bounded(alternative_robot, sign, delta, xdot, dt):
    controller = robin_pin.alternative_controller(alternative_robot)
    q = _x6_up(sign * math.pi / 2 + delta)
    model, data = alternative_robot.model, alternative_robot.model.createData()
    pin.framesForwardKinematics(model, data, q)
    x6 = data.oMf[model.getFrameId("ee")].rotation[:, 0]
    steps = play(controller, q, xdot, dt, 3)
    if np.linalg.norm(np.cross(x6, [0.0, 0.0, 1.0])) < 1e-6:
        assert steps[0].frame_degenerate


def _on_pipe_axis(robot, frame: str, offset: float = 0.0) -> np.ndarray:
    """Gauss-Newton on (O_x, O_y) of ``frame``: a configuration putting it at distance
    ``offset`` [m] from the pipe axis (along its current radial direction)."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(frame)
    q = robot.q0.copy()
    for _ in range(100):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        xy = data.oMf[fid].translation[:2]
        rho = float(np.hypot(*xy))
        target = xy * (offset / rho) if rho > 0 else xy
        residual = xy - target
        if np.linalg.norm(residual) < 1e-15:
            break
        jac = pin.getFrameJacobian(model, data, fid, LWA)[:2]
        q = np.clip(
            q - np.linalg.pinv(jac) @ residual, model.lowerPositionLimit, model.upperPositionLimit
        )
    pin.framesForwardKinematics(model, data, q)
    rho = float(np.hypot(*data.oMf[fid].translation[:2]))
    assert abs(rho - offset) < 1e-12 + 1e-6 * offset, (frame, rho, offset)
    return q


@pytest.mark.parametrize("frame", ["ee", "dh_13"])
def test_frame_on_pipe_axis_raises_singularity_error(full_robot, frame):
    """The task frame (ee) or an extremal point of the objective on the pipe axis."""
    q = _on_pipe_axis(full_robot, frame)
    controller = robin_pin.JogController(full_robot, 0.203)
    with pytest.raises(robin_pin.SingularityError):
        controller.step(q, np.array([0.01, 0.0, 0.0, 0.0]), 0.004)


@FEW
@given(
    exponent=st.floats(-8.5, -3.0),
    xdot=commands(4, (0.1, 0.1, 0.1, 1.0)),
    frame=st.sampled_from(["ee", "dh_13"]),
)
def test_frame_near_pipe_axis_is_bounded_or_raises(full_robot, exponent, xdot, frame):
    """Near the axis the developed view is defined but steep: bounded step or a
    SingularityError, never NaN."""
    q = _on_pipe_axis(full_robot, frame, offset=10.0**exponent)
    controller = robin_pin.JogController(full_robot, 0.203)
    try:
        play(controller, q, xdot, 0.004, 3)
    except robin_pin.SingularityError as error:
        assert "pipe axis" in str(error) or "radial" in str(error)


# -- l across the seam ---------------------------------------------------------------------


@settings(PROPERTY, max_examples=3)
@given(
    direction=st.sampled_from([1.0, -1.0]),
    speed=st.floats(0.03, 0.09),
    dt=st.sampled_from([0.01, 0.02]),
)
def test_l_continuous_over_several_turns_of_the_rail(direction, speed, dt):
    """Jog dl at constant speed for 2.2 turns of arc (the rail joint's travel is set to
    +-3 turns): l, as JogStep.x[0], runs on continuously across the seam at +-pi R.

    The minimal-norm JOG shares the circumferential motion between the rail and the arm, so
    the arm winds round the pipe until a snake joint meets its limit; the rail still makes
    more than a full turn."""
    robot = robin_pin.load(rail_limit=6 * math.pi)
    radius = robin_pin.default_parameters()["pipe_radius"]
    controller = robin_pin.JogController(robot, radius, height_weights=20.0)
    turn = 2 * math.pi * radius
    n = math.ceil(2.2 * turn / (speed * dt))
    xdot = np.array([direction * speed, 0.0, 0.0, 0.0])
    q, ls, rail, scale = robot.q0.copy(), [], [], []
    for _ in range(n):
        step = controller.step(q, xdot, dt)
        check_step(controller, q, step, dt)
        ls.append(step.x[0])
        rail.append(step.q[0])
        scale.append(step.velocity_scale)
        q = step.q
    ls = np.array(ls)
    jumps = np.abs(np.diff(ls))
    assert jumps.max() <= speed * dt * 1.01 + 1e-9, jumps.max()
    assert np.all(direction * np.diff(ls) > 0)
    travelled = direction * (ls[-1] - ls[0])
    # as commanded, less what the velocity limits took (a jogged coordinate is not fed back)
    assert travelled == pytest.approx(speed * dt * np.sum(scale[:-1]), rel=2e-3)
    assert travelled > 2 * turn
    # the raw l (in (-pi R, pi R]) crossed the seam at least twice
    raw = wrap_l(ls, radius)
    assert np.sum(np.abs(np.diff(raw)) > math.pi * radius) >= 2
    assert abs(rail[-1] - rail[0]) > 2 * math.pi


# -- the developed view itself -------------------------------------------------------------


@PROPERTY
@given(
    origin=st.tuples(*(st.floats(-2.0, 2.0),) * 3).map(np.array),
    rotation=rotations(),
    radius=st.floats(0.01, 1.0),
)
def test_developed_view_is_finite_or_singular(origin, rotation, radius):
    axis = rotation[:, 2]
    rho = math.hypot(origin[0], origin[1])
    try:
        f = coordinates(origin, axis, radius)
        g = gradient(origin, axis, radius)
    except robin_pin.SingularityError:
        c = (-origin[1] * axis[0] + origin[0] * axis[1]) / max(rho, 1e-300)
        assert rho < SINGULAR_TOLERANCE or math.hypot(c, axis[2]) < SINGULAR_TOLERANCE
        return
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(g))
    assert -math.pi * radius <= f[0] <= math.pi * radius
    assert f[2] == pytest.approx(rho - radius)


@PROPERTY
@given(
    rho=st.one_of(st.just(0.0), st.floats(0.0, 2 * SINGULAR_TOLERANCE)),
    phi=st.floats(-math.pi, math.pi),
)
def test_developed_view_on_the_axis_raises(rho, phi):
    origin = np.array([rho * math.cos(phi), rho * math.sin(phi), 0.3])
    if math.hypot(origin[0], origin[1]) >= SINGULAR_TOLERANCE:
        coordinates(origin, np.array([0.0, 0.0, 1.0]), 0.2)
        return
    with pytest.raises(robin_pin.SingularityError):
        coordinates(origin, np.array([0.0, 0.0, 1.0]), 0.2)
