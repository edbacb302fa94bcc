"""Developed view (eq. 18-21) against an independent formula and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration
from finite_difference import numerical_jacobian
from reference import developed_view_reference

import robin_pin
from robin_pin.developed_view import coordinates, gradient, jacobian, unwrap_l, wrap_l
from robin_pin.kinematics import frame_jacobians, frame_placements


def random_frame(rng, radius):
    """A random placement at least 1 cm off the pipe axis."""
    rho = rng.uniform(0.01, 3 * radius)
    phi = rng.uniform(-np.pi, np.pi)
    origin = np.array([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(-1, 1)])
    return pin.SE3(pin.exp3(rng.normal(size=3) * 2), origin)


def test_coordinates_match_the_reference_formula(rng):
    for _ in range(200):
        radius = rng.uniform(0.05, 0.5)
        m = random_frame(rng, radius)
        np.testing.assert_allclose(
            robin_pin.developed_view(m, radius),
            developed_view_reference(m.homogeneous, radius),
            atol=1e-12,
        )


def test_batched_coordinates_equal_single_ones(rng):
    radius = 0.2
    frames = [random_frame(rng, radius) for _ in range(7)]
    origins = np.array([m.translation for m in frames])
    axes = np.array([m.rotation[:, 2] for m in frames])
    batch = coordinates(origins, axes, radius)
    for m, row in zip(frames, batch, strict=True):
        np.testing.assert_allclose(row, robin_pin.developed_view(m, radius), atol=1e-14)


def test_gradient_matches_finite_differences(rng):
    for _ in range(50):
        radius = rng.uniform(0.05, 0.5)
        m = random_frame(rng, radius)
        x = np.concatenate([m.translation, m.rotation[:, 2]])
        expected = numerical_jacobian(lambda x, radius=radius: coordinates(x[:3], x[3:], radius), x)
        np.testing.assert_allclose(gradient(x[:3], x[3:], radius), expected, atol=1e-7)


@pytest.mark.parametrize("frame", ["ee", "dh_13", "dh_6", "dh_2"])
def test_jacobian_matches_finite_differences_of_f_of_fk(full_robot, frame, rng):
    model, data = full_robot.model, full_robot.data
    radius = 0.203
    for _ in range(5):
        q = random_configuration(full_robot, rng, 0.5)
        (m,) = frame_placements(model, data, q, [frame])
        if np.hypot(*m.translation[:2]) < 0.02:
            continue

        l0 = robin_pin.developed_view(m, radius)[0]

        def f(q, frame=frame, l0=l0):
            (p,) = frame_placements(model, data, q, [frame])
            return robin_pin.developed_view(p, radius, previous_l=l0)

        (jac,) = frame_jacobians(model, data, q, [frame])
        actual = jacobian(jac, m.translation, m.rotation[:, 2], radius)
        np.testing.assert_allclose(actual, numerical_jacobian(f, q), atol=1e-7)


def test_batched_jacobians_equal_single_ones(full_robot, rng):
    model, data = full_robot.model, full_robot.data
    names = ["dh_4", "dh_8", "ee"]
    q = random_configuration(full_robot, rng, 0.3)
    jacs = frame_jacobians(model, data, q, names)
    placements = frame_placements(model, data, q, names)
    origins = np.array([m.translation for m in placements])
    axes = np.array([m.rotation[:, 2] for m in placements])
    batch = jacobian(jacs, origins, axes, 0.203)
    for k in range(3):
        np.testing.assert_allclose(batch[k], jacobian(jacs[k], origins[k], axes[k], 0.203))


def test_l_is_continuous_across_the_seam_for_several_turns(full_robot):
    model, data = full_robot.model, full_robot.data
    radius = 0.203
    q = full_robot.q0.copy()
    angles = np.linspace(-2 * np.pi, 2 * np.pi, 2001)  # two full turns of the rail joint
    values = []
    previous = None
    for angle in angles:
        q[0] = angle
        (m,) = frame_placements(model, data, q, ["ee"])
        f = robin_pin.developed_view(m, radius, previous_l=previous)
        previous = f[0]
        values.append(f[0])
    steps = np.diff(values)
    assert np.all(steps > 0)  # monotonic through the seam, no jump of 2 pi R
    np.testing.assert_allclose(values[-1] - values[0], 4 * np.pi * radius, rtol=1e-9)


def test_singular_inputs_raise():
    with pytest.raises(robin_pin.SingularityError, match="pipe axis"):
        robin_pin.developed_view(pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3])), 0.2)
    radial = pin.SE3(pin.exp3(np.array([0.0, np.pi / 2, 0.0])), np.array([0.5, 0.0, 0.0]))
    with pytest.raises(robin_pin.SingularityError, match="radial"):
        robin_pin.developed_view(radial, 0.2)
    for bad in (-0.1, 0.0, float("nan"), "0.2"):
        with pytest.raises(robin_pin.ParameterError, match="pipe radius"):
            robin_pin.developed_view(pin.SE3.Identity(), bad)


def test_wrap_takes_the_short_way_round():
    radius = 0.2
    period = 2 * np.pi * radius
    np.testing.assert_allclose(wrap_l(period - 0.01, radius), -0.01, atol=1e-15)
    np.testing.assert_allclose(
        unwrap_l(-np.pi * radius + 0.01, np.pi * radius, radius), np.pi * radius + 0.01
    )
