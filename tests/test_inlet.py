"""The exact inlet envelope in the developed view (robin_pin.inlet), checked against 3D
geometry, coal and finite differences; and the proposed exact-envelope terms, end to end
through the robot's kinematics (the check the Objective's exact-envelope Inlet must pass)."""

from __future__ import annotations

import math

import coal
import inlet_oracle as oracle
import numpy as np
import pinocchio as pin
import pytest
from finite_difference import numerical_jacobian

import robin_pin
from robin_pin import inlet
from robin_pin import objective as objective_module
from robin_pin.clearance import Environment
from robin_pin.developed_view import point_coordinates, point_gradient, wrap_l
from robin_pin.kinematics import frame_jacobians, frame_placements
from robin_pin.model import EXTREMAL_FRAMES
from robin_pin.plant import Inlet

R = 0.203
CASES = [(0.1, 0.0, 0.0), (0.6, 0.1, 0.62), (1.0, -0.17, 0.3), (0.6, 0.6, 0.0)]


def surface_point(l: float, z: float, h: float = 0.0) -> np.ndarray:
    phi = l / R
    return np.array([(R + h) * math.cos(phi), (R + h) * math.sin(phi), z])


def branch_axis(l0: float, z0: float) -> tuple[np.ndarray, np.ndarray]:
    phi = l0 / R
    return np.array([0.0, 0.0, z0]), np.array([math.cos(phi), math.sin(phi), 0.0])


def distance_to_half_line(p: np.ndarray, start: np.ndarray, axis: np.ndarray) -> float:
    t = max(float((p - start) @ axis), 0.0)
    return float(np.linalg.norm(p - start - t * axis))


# -- the envelope is the 3D intersection curve -------------------------------------------------


@pytest.mark.parametrize(("ratio", "l0", "z0"), CASES)
def test_zero_set_is_the_intersection_of_the_two_cylinders(ratio, l0, z0):
    """Points of the branch cylinder's surface on the main pipe surface, mapped with
    developed_view, give g = 0."""
    r = ratio * R
    start, e = branch_axis(l0, z0)
    b = np.cross(e, [0.0, 0.0, 1.0])
    for theta in np.linspace(-math.pi, math.pi, 37):
        t = math.sqrt(R**2 - (r * math.sin(theta)) ** 2)
        p = start + t * e + r * (math.cos(theta) * np.array([0.0, 0.0, 1.0]) + math.sin(theta) * b)
        assert math.hypot(p[0], p[1]) == pytest.approx(R, abs=1e-12)
        f = robin_pin.developed_view(pin.SE3(np.eye(3), p), R, previous_l=l0)
        value, _ = inlet.envelope(f[0], f[1], l0, z0, r, R)
        assert value == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("ratio", "l0", "z0"), CASES)
def test_inside_means_inside_the_branch(ratio, l0, z0, rng):
    """g < 0 exactly where the surface point lies within r of the branch axis half-line;
    and sqrt(g + r^2) is that distance, at any height."""
    r = ratio * R
    start, e = branch_axis(l0, z0)
    l = rng.uniform(-math.pi * R, math.pi * R, 400)
    z = z0 + rng.uniform(-1.5 * r, 1.5 * r, 400)
    h = rng.uniform(0.0, 0.2, 400)
    value, _ = inlet.envelope(l, z, l0, z0, r, R)
    lifted = inlet.axis_distance(l, z, l0, z0, R, h)
    for i in range(400):
        on_surface = distance_to_half_line(surface_point(l[i], z[i]), start, e)
        assert (value[i] < 0) == (on_surface < r)
        assert math.sqrt(value[i] + r**2) == pytest.approx(on_surface, abs=1e-12)
        above = distance_to_half_line(surface_point(l[i], z[i], h[i]), start, e)
        assert lifted[i] == pytest.approx(above, abs=1e-12)


def test_raw_formula_has_a_ghost_on_the_far_side():
    r = 0.05
    raw, _ = inlet.envelope(0.3 + math.pi * R, 0.5, 0.3, 0.5, r, R, front_only=False)
    cut, _ = inlet.envelope(0.3 + math.pi * R, 0.5, 0.3, 0.5, r, R)
    assert raw == pytest.approx(-(r**2))
    assert cut == pytest.approx(R**2 - r**2)


def test_clearance_is_the_coal_distance_to_the_inlet(rng):
    """s - r against coal: a 1 mm sphere at points above the surface near the inlet."""
    radius = 1e-3
    branch = Inlet(0.1, 0.62, 0.6 * R, height=0.5)
    env = Environment(R, [branch])
    sphere = coal.Sphere(radius)
    for _ in range(100):
        l = branch.l + rng.uniform(-0.2, 0.2)
        z = branch.z + rng.uniform(-0.2, 0.2)
        h = rng.uniform(0.005, 0.2)
        expected = float(inlet.clearance(l, z, branch.l, branch.z, branch.radius, R, h))
        if math.cos((l - branch.l) / R) <= 0.1:
            continue
        got = env.distances_to(sphere, pin.SE3(np.eye(3), surface_point(l, z, h)))[1]
        if expected > 0:
            assert got == pytest.approx(expected - radius, abs=1e-6)
        else:
            assert got < 0


# -- gradients ------------------------------------------------------------------------------


@pytest.mark.parametrize(("ratio", "l0", "z0"), CASES)
def test_gradient_by_finite_differences(ratio, l0, z0, rng):
    r = ratio * R
    for _ in range(50):
        x = np.array(
            [l0 + rng.uniform(-3.0, 3.0) * R, z0 + rng.uniform(-0.3, 0.3), rng.uniform(0, 0.2)]
        )
        if abs(math.cos(float(wrap_l(x[0] - l0, R)) / R)) < 1e-3:
            continue  # the C^1 seam of S: its second derivative jumps there

        def g(y):
            return inlet.envelope(y[0], y[1], l0, z0, r, R, y[2])[0]

        _, grad = inlet.envelope(x[0], x[1], l0, z0, r, R, x[2])
        np.testing.assert_allclose(grad, numerical_jacobian(g, x), atol=1e-8)


def test_envelope_is_c1_where_the_front_half_ends():
    l0, z0, r = 0.1, 0.5, 0.1
    for side in (1.0, -1.0):
        l = l0 + side * 0.5 * math.pi * R
        for eps in (1e-7, -1e-7):
            a, ga = inlet.envelope(l + eps, 0.6, l0, z0, r, R, 0.05)
            b, gb = inlet.envelope(l - eps, 0.6, l0, z0, r, R, 0.05)
            assert a == pytest.approx(b, abs=1e-9)
            np.testing.assert_allclose(ga, gb, atol=1e-6)


# -- where the circle is wrong ---------------------------------------------------------------


def _root(f, lo, hi):
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("ratio", [0.1, 0.3, 0.6, 0.9, 1.0])
def test_half_width_is_the_boundary(ratio):
    r = ratio * R
    for dz in (0.0, 0.3 * r, 0.9 * r):
        for h in (0.0, 0.05):
            width = float(inlet.half_width(R, r, dz, h))
            if ratio == 1.0 and dz == 0.0 and h == 0.0:  # equal tee: tangent at u = pi / 2
                assert width == pytest.approx(0.5 * math.pi * R)
                continue
            root = _root(
                lambda dl, dz=dz, h=h: inlet.envelope(dl, dz, 0.0, 0.0, r, R, h)[0],
                0.0,
                0.5 * math.pi * R - 1e-12,
            )
            assert width == pytest.approx(root, abs=1e-10)
    assert np.isnan(inlet.half_width(R, r, 1.01 * r))


@pytest.mark.parametrize("ratio", [0.05, 0.25, 0.3, 0.6, 0.9, 1.0])
def test_circle_comparison(ratio):
    r = ratio * R
    c = inlet.compare_circle(R, r)
    assert c.exact_half_width >= c.circle_half_width
    assert c.max_error == pytest.approx(R * math.asin(ratio) - r, rel=1e-6, abs=1e-12)
    # the envelope's area, by a grid count of g < 0
    n = 801
    grid_l = np.linspace(-1.0, 1.0, n) * c.exact_half_width * 1.02
    grid_z = np.linspace(-1.0, 1.0, n) * r * 1.02
    L, Z = np.meshgrid(grid_l, grid_z)
    inside = inlet.envelope(L, Z, 0.0, 0.0, r, R)[0] < 0
    cell = (grid_l[1] - grid_l[0]) * (grid_z[1] - grid_z[0])
    assert c.area_envelope == pytest.approx(inside.sum() * cell, rel=1e-2)
    assert c.area_envelope >= c.area_circle
    assert float(inlet.half_width(R, r, 0.0, c.crossover_height)) == pytest.approx(r)
    if ratio <= 0.1:  # small inlet: R asin(r/R) - r ~ r^3 / 6 R^2
        assert c.max_error == pytest.approx(r**3 / (6 * R**2), rel=0.01)


def test_large_inlet_numbers():
    """r = 0.6 R on the seed's DN 400 pipe: the circle misses 8.8 mm on z = z0."""
    c = inlet.compare_circle(R, 0.6 * R)
    assert c.max_error == pytest.approx(8.83e-3, abs=1e-5)
    assert c.missed_fraction == pytest.approx(0.05, abs=0.005)
    # a surface point 4 mm beyond the circle on z = z0 is inside the true envelope
    point_l = 0.1 + 0.6 * R + 0.004
    assert inlet.misclassified(point_l, 0.62, 0.1, 0.62, 0.6 * R, R)
    assert not inlet.misclassified(point_l + 0.006, 0.62, 0.1, 0.62, 0.6 * R, R)


# -- the link term: minimum of g on a segment --------------------------------------------------


def _brute(p0, p1, l0, z0, r):
    d = np.array([float(wrap_l(p1[0] - p0[0], R)), p1[1] - p0[1]])
    k = np.linspace(0.0, 1.0, 200_001)
    pts = p0 + np.outer(k, d)
    values = inlet.envelope(pts[:, 0], pts[:, 1], l0, z0, r, R)[0]
    i = int(np.argmin(values))
    return k[i], values[i]


@pytest.mark.parametrize(("ratio", "l0", "z0"), CASES)
def test_segment_minimum_against_brute_force_and_finite_differences(ratio, l0, z0, rng):
    r = ratio * R
    for _ in range(15):
        p0 = np.array([l0 + rng.uniform(-0.4, 0.4), z0 + rng.uniform(-0.3, 0.3)])
        p1 = p0 + rng.uniform(-0.3, 0.3, 2)
        m = oracle.segment_minimum(p0, p1, l0, z0, r, R)
        k, value = _brute(p0, p1, l0, z0, r)
        assert m.value == pytest.approx(value, abs=1e-10)
        assert m.value <= value + 1e-14
        if 1e-4 < m.k < 1 - 1e-4:
            assert m.k == pytest.approx(k, abs=1e-4)

        def f(x):
            return oracle.segment_minimum(x[:2], x[2:], l0, z0, r, R).value

        x = np.concatenate([p0, p1])
        fd = numerical_jacobian(f, x, step=1e-7)
        np.testing.assert_allclose(np.concatenate([m.gradient0, m.gradient1]), fd, atol=1e-6)


def test_segment_across_the_seam_goes_the_short_way():
    l0 = math.pi * R - 0.01  # inlet right at the seam
    p0 = np.array([math.pi * R - 0.05, 0.3])
    p1 = np.array([-math.pi * R + 0.05, 0.3])  # 0.1 m away the short way, across the seam
    m = oracle.segment_minimum(p0, p1, l0, 0.3, 0.05, R)
    assert m.interior
    assert m.k == pytest.approx(0.4, abs=1e-6)
    assert m.value == pytest.approx(-(0.05**2), abs=1e-10)


# -- the proposed objective terms, end to end through the kinematics ---------------------------


def _developed_points(robot, q):
    placements = frame_placements(robot.model, robot.data, q, EXTREMAL_FRAMES)
    return np.array([m.translation for m in placements])


def _proposed_w(robot, q, inlets, weights, margin):
    origins = _developed_points(robot, q)
    points = point_coordinates(origins, R)
    total = 0.0
    for l0, z0, r, w in inlets:
        t = oracle.inlet_terms(points, l0, z0, r, R, weight=w, point_weights=weights, margin=margin)
        total += t.w1 + t.w3
    return total


def _proposed_gradient(robot, q, inlets, weights, margin):
    origins = _developed_points(robot, q)
    jac = frame_jacobians(robot.model, robot.data, q, EXTREMAL_FRAMES)[:, :3]
    point_jac = point_gradient(origins, R) @ jac
    points = point_coordinates(origins, R)
    dw = np.zeros((len(points), 3))
    for l0, z0, r, w in inlets:
        dw += oracle.inlet_terms(
            points, l0, z0, r, R, weight=w, point_weights=weights, margin=margin
        ).gradient
    return np.einsum("pc,pcn->n", dw, point_jac)


def _inlets_over_the_arm(robot, q):
    """Inlets placed on the arm's points and links so that every term is active."""
    points = point_coordinates(_developed_points(robot, q), R)
    middle = 0.5 * (points[1] + points[2])
    return [
        (points[0, 0] + 0.02, points[0, 1] - 0.01, 0.6 * R, 2.0),  # large, on point 0
        (middle[0] + 0.03, middle[1] + 0.01, 0.05, 1.0),  # beside link 1-2
        (points[4, 0] - 0.01, points[4, 1] + 0.02, 0.3 * R, 1.5),
    ]


def test_proposed_terms_gradient_through_the_kinematics(full_robot, rng):
    weights = np.array([200.0, 150.0, 100.0, 100.0, 50.0])
    active = 0
    for _ in range(6):
        q = full_robot.q0 + rng.normal(scale=0.05, size=13)
        inlets = _inlets_over_the_arm(full_robot, full_robot.q0)
        points = point_coordinates(_developed_points(full_robot, q), R)
        for l0, z0, r, w in inlets:
            t = oracle.inlet_terms(points, l0, z0, r, R, weight=w, point_weights=weights)
            active += int(t.w1 < 0) + int(t.w3 < 0)
        analytic = _proposed_gradient(full_robot, q, inlets, weights, 0.02)
        fd = numerical_jacobian(
            lambda x, inlets=inlets: _proposed_w(full_robot, x, inlets, weights, 0.02), q
        )
        np.testing.assert_allclose(analytic, fd, rtol=1e-5, atol=1e-6)
    assert active >= 6


@pytest.mark.parametrize("margin", [0.0, 0.002])
def test_proposed_terms_reduce_to_the_circle_for_a_small_inlet(margin):
    """For r << R the envelope is the circle: near the inlet, w1, w3 and the clearances of
    the proposed terms agree with the Objective's circle to O((d/R)^2), in the report's form
    (margin 0) and in the C1 margin form (far from the inlet the chord s is shorter than
    the arc: the third point)."""
    points = np.array(
        [[0.001, 0.002, 0.08], [0.004, -0.001, 0.08], [0.0, -0.004, 0.08], [0.05, 0.05, 0.08]]
    )
    r = 0.005
    t = oracle.inlet_terms(points, 0.0, 0.0, r, R, margin=margin)
    circle = objective_module.Objective(R, [Inlet(0.0, 0.0, r)], n_points=4, margin=margin)
    origins = np.array([surface_point(p[0], p[1], p[2]) for p in points])
    terms = circle.terms(origins)
    assert t.w1 < 0 and t.w3 < 0
    assert t.w1 == pytest.approx(float(terms.w1[0]), rel=1e-3)
    assert t.w3 == pytest.approx(float(terms.w3[0]), rel=1e-3)
    np.testing.assert_allclose(t.point_clearance[:3], terms.point_clearance[:3, 0], atol=1e-6)
    assert t.point_clearance[3] < terms.point_clearance[3, 0]


def test_penalty_is_c1_at_the_margin_circle():
    r, m = 0.05, 0.02
    reach2 = (r + m) ** 2
    for eps in (1e-9, -1e-9):
        f, fp = oracle.penalty(reach2 + eps, r, m)
        assert abs(float(f)) < 1e-12 and abs(float(fp)) < 1e-6
    f, fp = oracle.penalty(r**2, r, m)  # at contact: r^2 - r_m^2, twice the slope
    assert float(f) == pytest.approx(r**2 - reach2)
    assert float(fp) == pytest.approx(2.0)
    value = np.linspace(0.0, reach2 * 1.2, 7)
    fd = numerical_jacobian(lambda x: oracle.penalty(x, r, m)[0], value, step=1e-9)
    np.testing.assert_allclose(np.diag(fd), oracle.penalty(value, r, m)[1], atol=1e-5)


# -- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, 0.3, R), "exceeds the pipe radius"),
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, 0.0, R), "inlet radius"),
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, math.nan, R), "inlet radius"),
        (lambda: inlet.envelope(math.nan, 0.0, 0.0, 0.0, 0.1, R), "l must be finite"),
        (lambda: inlet.envelope(0.0, 0.0, math.inf, 0.0, 0.1, R), "l0 must be finite"),
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, 0.1, -R), "pipe radius"),
        (lambda: inlet.compare_circle(R, 2 * R), "exceeds"),
        (lambda: oracle.segment_minimum([0, 0], [0, math.nan], 0, 0, 0.1, R), "p1"),
        (lambda: oracle.inlet_terms(np.zeros((3, 2)), 0, 0, 0.1, R), r"\(P, 3\)"),
        (lambda: oracle.inlet_terms(np.zeros((3, 3)), 0, 0, 0.19, R, margin=0.02), "exceeds"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        call()


# -- the Objective's exact-envelope Inlet ------------------------------------------------------


def test_objective_inlet_obstacle_matches_the_proposed_terms(full_robot, rng):
    """Inlet(l, z, radius, weight=w, envelope="exact") in Objective: value and dw/dq equal
    the terms proposed here, and dw/dq is the finite-difference derivative of w(q)."""
    weights = np.array([200.0, 150.0, 100.0, 100.0, 50.0])
    inlets = _inlets_over_the_arm(full_robot, full_robot.q0)
    obj = objective_module.Objective(
        R,
        [Inlet(l0, z0, r, weight=w, envelope="exact") for l0, z0, r, w in inlets],
        h_star=0.08,
        n_points=5,
        height_weights=0.0,
        obstacle_weights=weights,
        margin=0.02,
    )
    for _ in range(4):
        q = full_robot.q0 + rng.normal(scale=0.05, size=13)
        origins = _developed_points(full_robot, q)
        jac = frame_jacobians(full_robot.model, full_robot.data, q, EXTREMAL_FRAMES)[:, :3]
        assert obj.value(origins) == pytest.approx(
            _proposed_w(full_robot, q, inlets, weights, 0.02), rel=1e-9, abs=1e-12
        )
        gradient = obj.gradient(origins, jac)
        np.testing.assert_allclose(
            gradient, _proposed_gradient(full_robot, q, inlets, weights, 0.02), atol=1e-9
        )
        fd = numerical_jacobian(lambda x: obj.value(_developed_points(full_robot, x)), q)
        np.testing.assert_allclose(gradient, fd, rtol=1e-5, atol=1e-6)
