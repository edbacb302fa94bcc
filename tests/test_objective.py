"""The objective (eq. 22-30): an independent loop implementation and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_configuration
from finite_difference import numerical_jacobian

import robin_pin
from robin_pin.jog import JogController
from robin_pin.objective import Objective
from robin_pin.plant import Inlet

RADIUS = 0.203


def objective_by_loops(points, obstacles, h_star, k1, k2, margin, radius):
    """eq. (23), (25), (27), (30) written as the report's sums, one term at a time; with a
    margin, the C1 form -(r_m^2 - d^2)^2 / (r_m^2 - r^2) documented in robin_pin.objective."""
    period = 2 * np.pi * radius

    def rel(p, s):
        dl = (p[0] - s[0] + period / 2) % period - period / 2
        return np.array([dl, p[1] - s[1]])

    def penalty(d2, r):
        if margin == 0:
            return d2 - r**2
        return -(((r + margin) ** 2 - d2) ** 2) / ((r + margin) ** 2 - r**2)

    w = -sum(0.5 * k2[i] * (points[i][2] - h_star) ** 2 for i in range(len(points)))
    for ob in obstacles:
        s, r2 = (ob.l, ob.z), (ob.radius + margin) ** 2
        for i, p in enumerate(points):
            d2 = rel(p, s) @ rel(p, s)
            if d2 - r2 < 0:
                w += 0.5 * ob.weight * k1[i] * penalty(d2, ob.radius)
        for i in range(len(points) - 1):
            a = rel(points[i], s)
            seg = rel(points[i + 1], s) - a
            k = -(a @ seg) / (seg @ seg)
            closest = a + k * seg
            if closest @ closest - r2 < 0 and 0 <= k <= 1:
                w += 0.5 * ob.weight * k1[i] * penalty(closest @ closest, ob.radius)
    return w


def obstacles_near_the_arm(ctrl, q, rng, count=3):
    points = ctrl.objective_terms(q).points
    out = []
    for _ in range(count):
        i = rng.integers(len(points) - 1)
        centre = points[i, :2] + rng.uniform(0, 1) * (points[i + 1, :2] - points[i, :2])
        centre = centre + rng.normal(scale=0.02, size=2)
        out.append(Inlet(centre[0], centre[1], rng.uniform(0.02, 0.08), weight=rng.uniform(0.5, 2)))
    return out


def controller(robot, obstacles=(), margin=0.0, **kw):
    return JogController(
        robot,
        RADIUS,
        obstacles,
        0.08,
        margin=margin,
        height_weights=[1, 2, 3, 4, 5],
        obstacle_weights=[5, 4, 3, 2, 1],
        **kw,
    )


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_value_matches_the_report_sums(full_robot, rng, margin):
    for _ in range(20):
        q = random_configuration(full_robot, rng, 0.3)
        obstacles = obstacles_near_the_arm(controller(full_robot), q, rng)
        # the report's w (eq. 30): without the links' height term w4 of this project
        ctrl = controller(full_robot, obstacles, margin, link_heights=False)
        terms = ctrl.objective_terms(q)
        expected = objective_by_loops(
            terms.points, obstacles, 0.08, [5, 4, 3, 2, 1], [1, 2, 3, 4, 5], margin, RADIUS
        )
        assert terms.value == pytest.approx(expected, abs=1e-14)
        assert terms.value == pytest.approx(terms.w2 + terms.w1.sum() + terms.w3.sum())


def test_gradient_matches_finite_differences(full_robot, rng):
    checked = active = 0
    while checked < 25:
        q = random_configuration(full_robot, rng, 0.3)
        obstacles = obstacles_near_the_arm(controller(full_robot), q, rng)
        ctrl = controller(full_robot, obstacles, margin=0.01)
        step = 1e-6
        # skip samples within a step of a switching surface (the report's terms switch on)
        on = [
            (t.w1 != 0, t.w3 != 0)
            for t in (ctrl.objective_terms(q + step * e) for e in np.eye(13)[::3])
        ]
        if any(not (np.array_equal(a[0], on[0][0]) and np.array_equal(a[1], on[0][1])) for a in on):
            continue
        fd = numerical_jacobian(lambda q, ctrl=ctrl: np.array(ctrl.objective(q)), q, step)
        np.testing.assert_allclose(ctrl.objective_gradient(q), fd, atol=1e-6, rtol=1e-5)
        checked += 1
        active += bool(np.any(on[0][0]) or np.any(on[0][1]))
    assert active >= 5  # the obstacle terms were really exercised


def test_report_form_is_zero_outside_and_margin_pushes_before_contact():
    obstacle = Inlet(0.0, 0.0, 0.05, weight=1.0)
    origin = np.array([[RADIUS + 0.08, 0.0, 0.06]])  # 6 cm from the centre, outside r
    report = Objective(RADIUS, [obstacle], 0.08, n_points=1, margin=0.0)
    early = Objective(RADIUS, [obstacle], 0.08, n_points=1, margin=0.02)
    assert report.terms(origin).w1[0] == 0.0
    assert early.terms(origin).w1[0] == pytest.approx(
        -0.5 * (0.07**2 - 0.06**2) ** 2 / (0.07**2 - 0.05**2)
    )
    assert report.terms(origin).point_clearance[0, 0] == pytest.approx(0.01)


def test_distances_wrap_round_the_pipe():
    edge = np.pi * RADIUS
    obstacle = Inlet(edge - 0.01, 0.0, 0.05)
    phi = -np.pi + 0.01 / RADIUS  # l = -pi R + 0.01: 2 cm from the obstacle the short way
    origin = np.array([[(RADIUS + 0.05) * np.cos(phi), (RADIUS + 0.05) * np.sin(phi), 0.0]])
    terms = Objective(RADIUS, [obstacle], 0.05, n_points=1, margin=0.0).terms(origin)
    assert terms.point_clearance[0, 0] == pytest.approx(0.02 - 0.05)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"radius": -0.05}, "inlet radius = -0.05 is outside its range"),
        ({"weight": -1.0}, "inlet weight = -1.0 is outside its range"),
        ({"l": float("nan")}, "inlet l must be finite, got nan"),
        ({"z": "0"}, "inlet z must be a real number"),
    ],
)
def test_bad_obstacles_are_named(kwargs, match):
    values = {"l": 0.0, "z": 0.0, "radius": 0.05, **kwargs}
    with pytest.raises(robin_pin.ParameterError, match=match):
        Inlet(**values)


def test_bad_weights_are_named(full_robot):
    with pytest.raises(robin_pin.ParameterError, match=r"height_weights\[2\] = -1.0"):
        JogController(full_robot, RADIUS, height_weights=[1, 1, -1, 1, 1])
    with pytest.raises(robin_pin.ParameterError, match="margin must be finite and >= 0"):
        JogController(full_robot, RADIUS, margin=-0.01)
