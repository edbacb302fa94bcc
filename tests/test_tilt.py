"""The tilt, the fifth developed-view coordinate (not in the report): the angle of a frame's
z axis out of the pipe surface's tangent plane, against asin(z . e_r) and finite differences,
its compiled kernel against the numpy functions, and its lack of a radial-axis singularity."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration
from finite_difference import numerical_jacobian

import robin_pin
from robin_pin import JogController
from robin_pin.developed_view import (
    COORDINATES,
    RADIAL_AXIS,
    REPORT_COORDINATES,
    coordinates,
    frame_kernel,
    frame_terms,
    gradient,
    jacobian,
)
from robin_pin.kinematics import frame_jacobians, frame_placements
from robin_pin.tasks import (
    DevelopedViewTask,
    developed_view_arrays,
    developed_view_error,
    developed_view_stack,
)

RADIUS = 0.203
TILT = COORDINATES.index("tilt")


def random_frame(rng, radius):
    """A random placement at least 1 cm off the pipe axis."""
    rho = rng.uniform(0.01, 3 * radius)
    phi = rng.uniform(-np.pi, np.pi)
    origin = np.array([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(-1, 1)])
    return pin.SE3(pin.exp3(rng.normal(size=3) * 2), origin)


def radial_frame(phi: float, outwards: bool = True) -> pin.SE3:
    """A frame at angle ``phi`` round the pipe whose z axis is radial (out of or into the
    surface)."""
    e_r = np.array([math.cos(phi), math.sin(phi), 0.0])
    e_phi = np.array([-math.sin(phi), math.cos(phi), 0.0])
    z = e_r if outwards else -e_r
    x = np.array([0.0, 0.0, 1.0])
    rotation = np.column_stack([x, np.cross(z, x), z])
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    assert abs(rotation[:, 1] @ e_phi) == pytest.approx(1.0)
    return pin.SE3(rotation, 0.3 * e_r + np.array([0.0, 0.0, 0.4]))


def test_coordinates_name_five_values_the_report_four():
    assert COORDINATES == ("l", "z", "h", "alpha", "tilt")
    assert REPORT_COORDINATES == ("l", "z", "h", "alpha") == COORDINATES[:4]
    assert robin_pin.REPORT_COORDINATES == REPORT_COORDINATES


def test_tilt_is_the_arcsine_of_the_radial_part_of_a_unit_axis(rng):
    for _ in range(300):
        radius = rng.uniform(0.05, 0.5)
        m = random_frame(rng, radius)
        axis, origin = m.rotation[:, 2], m.translation
        e_r = np.array([origin[0], origin[1], 0.0]) / math.hypot(origin[0], origin[1])
        f = robin_pin.developed_view(m, radius)
        assert f.shape == (5,)
        assert -math.pi / 2 <= f[TILT] <= math.pi / 2
        assert f[TILT] == pytest.approx(math.asin(axis @ e_r), abs=1e-12)
        # the other four are untouched: the report's F
        np.testing.assert_allclose(f[:4], coordinates(origin, axis, radius)[:4], atol=1e-15)


def test_tilt_signs_and_extremes():
    for phi in np.linspace(-math.pi, math.pi, 9):
        e_r = np.array([math.cos(phi), math.sin(phi), 0.0])
        e_phi = np.array([-math.sin(phi), math.cos(phi), 0.0])
        origin = 0.3 * e_r
        for axis, expected in (
            (e_r, math.pi / 2),  # straight out of the surface
            (-e_r, -math.pi / 2),  # into the pipe wall
            (e_phi, 0.0),  # tangent: round the pipe
            (np.array([0.0, 0.0, -1.0]), 0.0),  # tangent: along the pipe
            ((e_r + e_phi) / math.sqrt(2), math.pi / 4),
            ((np.array([0.0, 0.0, 1.0]) - e_r) / math.sqrt(2), -math.pi / 4),
        ):
            f, _ = frame_terms(origin, axis, RADIUS, rows=False, alpha=False)
            assert f[TILT] == pytest.approx(expected, abs=1e-12)


def test_tilt_does_not_depend_on_the_axis_length(rng):
    m = random_frame(rng, RADIUS)
    origin, axis = m.translation, m.rotation[:, 2]
    for scale in (1e-3, 0.5, 7.0):
        f = coordinates(origin, scale * axis, RADIUS)
        assert f[TILT] == pytest.approx(coordinates(origin, axis, RADIUS)[TILT], abs=1e-12)


def test_tilt_gradient_matches_finite_differences(rng):
    for _ in range(100):
        radius = rng.uniform(0.05, 0.5)
        m = random_frame(rng, radius)
        x = np.concatenate([m.translation, m.rotation[:, 2] * rng.uniform(0.5, 2.0)])

        def tilt(x, radius=radius):
            return coordinates(x[:3], x[3:], radius)[TILT]

        expected = numerical_jacobian(tilt, x)
        np.testing.assert_allclose(gradient(x[:3], x[3:], radius)[TILT], expected, atol=1e-8)


def test_tilt_gradient_near_a_radial_axis_is_bounded_and_right(rng):
    for _ in range(20):
        phi = rng.uniform(-math.pi, math.pi)
        e_r = np.array([math.cos(phi), math.sin(phi), 0.0])
        tangent = rng.normal(size=3)
        tangent -= (tangent @ e_r) * e_r
        tangent /= np.linalg.norm(tangent)
        origin = rng.uniform(0.05, 0.6) * e_r + [0.0, 0.0, rng.uniform(-1, 1)]
        axis = np.sign(rng.normal()) * e_r + 1e-3 * tangent  # 1 mrad off radial
        x = np.concatenate([origin, axis])
        f, m = frame_terms(origin, axis, RADIUS, alpha=False)
        assert abs(f[TILT]) == pytest.approx(math.pi / 2 - 1e-3, abs=1e-9)
        g = gradient(origin, axis, RADIUS)[TILT]
        assert np.linalg.norm(g[3:]) == pytest.approx(1.0, rel=1e-5)  # 1/|z| out of the plane
        expected = numerical_jacobian(lambda x: coordinates(x[:3], x[3:], RADIUS)[TILT], x, 1e-8)
        np.testing.assert_allclose(g, expected, atol=1e-6)
        np.testing.assert_allclose(m[TILT], jacobian(np.eye(6), origin, axis, RADIUS)[TILT])


@pytest.mark.parametrize("frame", ["ee", "dh_13", "dh_6", "dh_2"])
def test_tilt_jacobian_matches_finite_differences_of_tilt_of_fk(full_robot, frame, rng):
    model, data = full_robot.model, full_robot.data
    for _ in range(5):
        q = random_configuration(full_robot, rng, 0.5)
        (m,) = frame_placements(model, data, q, [frame])
        if np.hypot(*m.translation[:2]) < 0.02:
            continue

        def tilt(q, frame=frame):
            (p,) = frame_placements(model, data, q, [frame])
            f, _ = frame_terms(p.translation, p.rotation[:, 2], RADIUS, rows=False, alpha=False)
            return f[TILT]

        (jac,) = frame_jacobians(model, data, q, [frame])
        expected = numerical_jacobian(tilt, q)
        actual = jacobian(jac, m.translation, m.rotation[:, 2], RADIUS)[TILT]
        np.testing.assert_allclose(actual, expected, atol=1e-7)
        _, rows = frame_terms(m.translation, m.rotation[:, 2], RADIUS, alpha=False)
        np.testing.assert_allclose(rows[TILT] @ jac, expected, atol=1e-7)


def test_compiled_kernel_equals_the_numpy_functions(rng):
    for _ in range(100):
        radius = rng.uniform(0.05, 0.5)
        m = random_frame(rng, radius)
        origin, axis = m.translation, m.rotation[:, 2] * rng.uniform(0.5, 2.0)
        expected_f = coordinates(origin, axis, radius)
        expected_m = jacobian(np.eye(6), origin, axis, radius)
        for heading in (False, True):
            for tilt in (False, True):
                f, rows = np.zeros(5), np.zeros((5, 6))
                status = frame_kernel(*origin, *axis, radius, heading, tilt, True, f, rows)
                assert status == 0
                wanted = [0, 1, 2] + [3] * heading + [4] * tilt
                skipped = [k for k in range(5) if k not in wanted]
                np.testing.assert_allclose(f[wanted], expected_f[wanted], rtol=0, atol=1e-14)
                np.testing.assert_allclose(rows[wanted], expected_m[wanted], rtol=0, atol=1e-13)
                assert not f[skipped].any() and not rows[skipped].any()  # left as passed
        f, rows = frame_terms(origin, axis, radius)
        np.testing.assert_allclose(f, expected_f, rtol=0, atol=1e-14)
        np.testing.assert_allclose(rows, expected_m, rtol=0, atol=1e-13)
        f, rows = frame_terms(origin, axis, radius, alpha=False)
        assert math.isnan(f[3]) and not rows[3].any()
        np.testing.assert_allclose(f[[0, 1, 2, 4]], expected_f[[0, 1, 2, 4]], atol=1e-14)


def test_radial_axis_alone_is_singular_only_for_alpha():
    for outwards in (True, False):
        m = radial_frame(0.7, outwards)
        o, a = m.translation, m.rotation[:, 2]
        f, rows = np.zeros(5), np.zeros((5, 6))
        assert frame_kernel(*o, *a, RADIUS, False, True, True, f, rows) == 0
        assert f[TILT] == pytest.approx(math.pi / 2 if outwards else -math.pi / 2)
        assert not rows[TILT].any()  # the extremum of a cone: the row is taken as 0
        f, rows = np.zeros(5), np.zeros((5, 6))
        assert frame_kernel(*o, *a, RADIUS, True, True, True, f, rows) == RADIAL_AXIS
        assert f[TILT] == pytest.approx(math.pi / 2 if outwards else -math.pi / 2)
        with pytest.raises(robin_pin.SingularityError, match="radial"):
            frame_terms(o, a, RADIUS)
        with pytest.raises(robin_pin.SingularityError, match="radial"):
            robin_pin.developed_view(m, RADIUS)


def test_a_tilt_task_on_a_radial_axis_works():
    m = radial_frame(-2.0)
    jac = np.random.default_rng(3).normal(size=(6, 7))
    for coords in (("tilt",), ("h", "tilt"), ("l", "z", "h", "tilt")):
        task = DevelopedViewTask("ee", RADIUS, coords)
        state, rows = task.evaluate([m], [jac], None)
        assert state.shape == (len(coords),) and rows.shape == (len(coords), 7)
        assert state[coords.index("tilt")] == pytest.approx(math.pi / 2)
        assert not rows[coords.index("tilt")].any()
        np.testing.assert_allclose(task.measure([m], None), state)
    for coords in (("tilt", "alpha"), ("alpha",), COORDINATES):
        task = DevelopedViewTask("ee", RADIUS, coords)
        with pytest.raises(robin_pin.SingularityError, match=r"task frame 'ee'.*radial"):
            task.evaluate([m], [jac], None)
    # the compiled stack: a tilt alone passes, an alpha (before or after it) stops it
    origins, axes = m.translation[None, :], m.rotation[:, 2][None, :]
    jacobians = jac[None]
    for kinds, status in (([4], 0), ([2, 4], 0), ([4, 3], RADIAL_AXIS), ([3, 4], RADIAL_AXIS)):
        slots, radii = np.zeros(len(kinds), dtype=int), np.full(len(kinds), RADIUS)
        got, state, _ = developed_view_stack(
            jacobians, origins, axes, slots, np.array(kinds), radii, np.zeros(len(kinds)), False
        )
        assert got == status, kinds
        if not status:
            assert state[-1] == pytest.approx(math.pi / 2)


def test_tilt_is_not_wrapped_in_the_error():
    reference, state = np.array([3.0, 3.0, 1.5]), np.array([-3.0, -3.0, -1.5])
    e = developed_view_error(reference, state, np.array([3, 4, 4]))
    np.testing.assert_allclose(e, [6.0 - 2 * math.pi, 6.0, 3.0])
    task = DevelopedViewTask("ee", RADIUS, ("tilt", "alpha"))
    np.testing.assert_allclose(task.error(reference[:2], state[:2]), [6.0, 6.0 - 2 * math.pi])


@pytest.mark.parametrize(
    "coords",
    [
        COORDINATES,
        REPORT_COORDINATES,
        ("tilt",),
        ("tilt", "alpha"),
        ("alpha", "tilt", "l"),
        ("h", "tilt", "z"),
        ("l", "z", "h", "tilt"),
    ],
)
def test_task_and_compiled_stack_agree_with_the_numpy_functions(full_robot, rng, coords):
    model, data = full_robot.model, full_robot.data
    task = DevelopedViewTask("ee", RADIUS, coords)
    assert task.labels == tuple(f"ee.{c}" for c in coords)
    slots, kinds, radii = developed_view_arrays([task], ("ee",))
    index = [COORDINATES.index(c) for c in coords]
    for _ in range(5):
        q = random_configuration(full_robot, rng, 0.5)
        (m,) = frame_placements(model, data, q, ["ee"])
        (jac,) = frame_jacobians(model, data, q, ["ee"])
        state, rows = task.evaluate([m], [jac], None)
        origin, axis = m.translation, m.rotation[:, 2]
        np.testing.assert_allclose(state, coordinates(origin, axis, RADIUS)[index], atol=1e-14)
        np.testing.assert_allclose(rows, jacobian(jac, origin, axis, RADIUS)[index], atol=1e-12)
        status, stacked, stacked_jac = developed_view_stack(
            jac[None], origin[None], axis[None], slots, kinds, radii, np.zeros(len(coords)), False
        )
        assert status == 0
        np.testing.assert_allclose(stacked, state, rtol=0, atol=1e-14)
        np.testing.assert_allclose(stacked_jac, rows, rtol=0, atol=1e-12)


def test_compiled_stack_of_several_frames_with_tilts(full_robot, rng):
    tasks = [
        DevelopedViewTask("ee", RADIUS, ("l", "tilt")),
        DevelopedViewTask("dh_8", RADIUS, ("tilt", "h")),
        DevelopedViewTask("ee", 0.25, ("alpha", "tilt")),
        DevelopedViewTask("ee", RADIUS, ("tilt",)),
    ]
    controller = JogController(full_robot, RADIUS, tasks=tasks)
    assert controller.dim == 7
    q = random_configuration(full_robot, rng, 0.4)
    x0 = controller.task_coordinates(q)
    expected = numerical_jacobian(lambda x: controller.task_coordinates(x, x0), q)
    np.testing.assert_allclose(controller.task_jacobian(q), expected, atol=1e-7)


def test_jog_of_the_tilt_moves_the_tilt_only(full_robot, rng):
    tasks = [DevelopedViewTask("ee", RADIUS, COORDINATES)]
    controller = JogController(full_robot, RADIUS, tasks=tasks, optimize=False)
    q = full_robot.q0.copy()
    x0 = controller.task_coordinates(q)
    xdot, dt = np.array([0.0, 0.0, 0.0, 0.0, 0.2]), 0.01
    for _ in range(10):
        step = controller.step(q, xdot, dt)
        q = step.q
    x1 = controller.task_coordinates(q, previous=x0)
    assert x1[TILT] - x0[TILT] == pytest.approx(10 * dt * 0.2, rel=1e-3)
    np.testing.assert_allclose(x1[:4], x0[:4], atol=1e-6)
