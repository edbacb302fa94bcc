"""The 3D safety layer: bodies enclose the URDF geometry, distances against coal, damper rows
against finite differences, and the step's promises (null space first, halts named, motion
away never held back) at seeded random cases."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration
from finite_difference import numerical_jacobian

import robin_pin
from robin_pin.bodies import robot_bodies
from robin_pin.distances import BOX, CYLINDER, PIPE, ROW, TORUS, capsule_solid
from robin_pin.safety import SafetySettings, _null_projector
from robin_pin.scene import Box, Cylinder

RADIUS = 0.203
DT = 0.004
SEED_INLETS = [
    robin_pin.Inlet(-0.17, 0.30, 0.05),
    robin_pin.Inlet(0.10, 0.62, 0.06),
]


def _surface_points(geometry, placement: pin.SE3, count: int = 12) -> np.ndarray:
    """Corners and edge points of a box, rim and axis-end points of a cylinder (frame of
    ``placement``)."""
    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide)
        grid = np.linspace(-1.0, 1.0, 5)
        local = np.array([[x, y, z] for x in grid for y in grid for z in grid])
        local = local[np.max(np.abs(local), axis=1) == 1.0] * h
    else:
        angles = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
        ring = np.column_stack([np.cos(angles), np.sin(angles)]) * geometry.radius
        local = np.array(
            [[x, y, z] for x, y in ring for z in np.linspace(-1, 1, 5) * geometry.halfLength]
        )
    return np.array([placement.act(p) for p in local])


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    v = b - a
    t = np.clip((points - a) @ v / max(v @ v, 1e-30), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * v), axis=1)


@pytest.mark.parametrize("variant", ["full", "conventional", "alternative"])
def test_capsules_enclose_the_collision_geometry(variant):
    robot = robin_pin.load(variant)
    bodies = robot_bodies(robot)
    model = robot.model
    capsules = iter(bodies.capsules)
    for g in robot.collision_model.geometryObjects:
        frame = model.frames[g.parentFrame]
        if frame.name == "dh_0":  # the rail ring: the torus, below
            continue
        capsule = next(capsules)
        assert capsule.name == frame.name
        in_link = pin.SE3(frame.placement).inverse() * g.placement
        points = _surface_points(g.geometry, in_link)
        assert np.all(_segment_distance(points, capsule.a, capsule.b) <= capsule.radius + 1e-12)
    if bodies.rail is not None:
        for g in robot.collision_model.geometryObjects:
            if model.frames[g.parentFrame].name != "dh_0":
                continue
            points = _surface_points(
                g.geometry, pin.SE3(model.frames[g.parentFrame].placement) * g.placement
            )
            rho = np.hypot(points[:, 0], points[:, 1])
            tube = np.hypot(rho - bodies.rail.radius, points[:, 2] - bodies.rail.z)
            assert np.all(tube <= bodies.rail.tube + 1e-12)


def _coal_distance(solid: coal.CollisionGeometry, pose: pin.SE3, a, b, radius) -> float:
    length = float(np.linalg.norm(b - a))
    capsule = coal.Capsule(radius, length)
    axis = (b - a) / length
    other = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    x = other / np.linalg.norm(other)
    rotation = np.column_stack([x, np.cross(axis, x), axis])
    result = coal.DistanceResult()
    return coal.distance(
        solid,
        coal.Transform3s(pose.rotation, pose.translation),
        capsule,
        coal.Transform3s(rotation, 0.5 * (a + b)),
        coal.DistanceRequest(),
        result,
    )


def test_capsule_distances_match_coal(rng):
    """Random capsules against the pipe, a finite inlet cylinder and a box, outside each."""
    rows, solids = [], []
    pipe = np.zeros(ROW)
    pipe[:2] = PIPE, RADIUS
    rows.append(pipe)
    solids.append((coal.Cylinder(RADIUS, 50.0), pin.SE3.Identity()))
    axis = np.array([np.cos(0.4), np.sin(0.4), 0.0])
    inlet = np.zeros(ROW)
    inlet[0], inlet[1:4], inlet[4:7], inlet[7], inlet[8] = CYLINDER, (0, 0, 0.3), axis, 0.7, 0.08
    rows.append(inlet)
    turn = np.column_stack([[0.0, 0.0, 1.0], np.cross(axis, [0.0, 0.0, 1.0]), axis])
    solids.append((coal.Cylinder(0.08, 0.7), pin.SE3(turn, 0.35 * axis + [0, 0, 0.3])))
    rotation = pin.rpy.rpyToMatrix(0.3, -0.2, 0.9)
    box = np.zeros(ROW)
    box[0], box[1:4], box[4:13], box[13:16] = (
        BOX,
        (0.4, -0.3, 0.5),
        rotation.ravel(),
        (0.1, 0.05, 0.2),
    )
    rows.append(box)
    solids.append((coal.Box(0.2, 0.1, 0.4), pin.SE3(rotation, np.array([0.4, -0.3, 0.5]))))
    checked = 0
    for row, (solid, pose) in zip(rows, solids, strict=True):
        for _ in range(60):
            a = rng.uniform(-0.6, 0.6, 3)
            b = a + rng.normal(scale=0.15, size=3)
            radius = float(rng.uniform(0.005, 0.03))
            witness, normal = np.zeros(3), np.zeros(3)
            ours = capsule_solid(row, a, b, radius, witness, normal)
            if ours < 0.002:  # coal's GJK is exact outside; deep inside it uses EPA
                continue
            assert ours == pytest.approx(_coal_distance(solid, pose, a, b, radius), abs=2e-5)
            checked += 1
    assert checked > 100


def test_torus_distance_is_the_rail_ring():
    row = np.zeros(ROW)
    row[:4] = TORUS, 0.25, 0.0, 0.02
    a, b = np.array([0.3, 0.0, 0.1]), np.array([0.3, 0.0, -0.1])  # crosses the ring's plane
    witness, normal = np.zeros(3), np.zeros(3)
    d = capsule_solid(row, a, b, 0.01, witness, normal)
    assert d == pytest.approx(0.05 - 0.02 - 0.01, abs=1e-9)
    # the witness is found to 7e-5 of the segment (golden section), the normal to ~1e-5
    np.testing.assert_allclose(normal, [1.0, 0.0, 0.0], atol=1e-4)


@pytest.mark.parametrize("variant", ["full", "conventional"])
def test_distance_jacobian_is_the_distance_rate(variant, rng):
    """Each row of the distance Jacobian (the damper rows of the step) is d(distance)/dq,
    against central finite differences, for every pair at seeded random configurations."""
    robot = robin_pin.load(variant)
    controller = (
        robin_pin.JogController(robot, RADIUS, SEED_INLETS)
        if variant == "full"
        else robin_pin.conventional_controller(robot, RADIUS)
    )
    layer = controller.safety_layer
    model, data = controller.model, controller.data
    for _ in range(4):
        q = random_configuration(robot, rng, 0.5)

        def distances(x):
            pin.framesForwardKinematics(model, data, x)
            return layer.distances()

        numeric = numerical_jacobian(distances, q, 1e-7)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        d, jacobian = layer.distances_and_jacobian()
        np.testing.assert_allclose(d, distances(q), atol=1e-12)
        np.testing.assert_allclose(jacobian, numeric, atol=2e-5)


def test_null_projector_annihilates_the_task(full_robot, rng):
    controller = robin_pin.JogController(full_robot, RADIUS)
    for _ in range(5):
        q = random_configuration(full_robot, rng, 0.4)
        jac = controller.task_jacobian(q)
        free = rng.uniform(size=full_robot.model.nv) > 0.2
        N = _null_projector(jac, free)
        np.testing.assert_allclose(jac @ N, 0.0, atol=1e-10)
        np.testing.assert_allclose(N[~free], 0.0)


def _run(controller, q, xdot, steps):
    out = []
    for _ in range(steps):
        step = controller.step(q, xdot, DT)
        q = step.q
        out.append(step)
    return out


def test_jog_down_halts_at_the_surface_and_can_jog_away(full_robot):
    controller = robin_pin.JogController(full_robot, RADIUS, SEED_INLETS)
    steps = _run(controller, full_robot.q0, np.array([0.0, 0.0, -0.02, 0.0]), 1500)
    last = steps[-1]
    assert last.safety.halted and last.safety.reason.startswith("ee - pipe")
    assert last.safety.task_limited == ("ee.h",)
    assert last.safety.clearance.probe > -0.002  # the face touches, at most its contact
    assert min(s.safety.clearance.holder for s in steps) > 0.0
    away = controller.step(last.q, np.array([0.0, 0.0, 0.02, 0.0]), DT)
    assert away.safety.scale == 1.0  # jogging up is never held back
    assert away.x[2] > last.x[2] - 1e-9


def test_full_turn_is_done_by_the_rail(full_robot):
    """A full turn round the pipe at the fastest l speed the rail carries: the arm's own
    winding (probe angle minus rail angle) stays below 0.2 rad, no body in the pipe."""
    far_inlets = [robin_pin.Inlet(0.3, 0.75, 0.06)]
    controller = robin_pin.JogController(full_robot, RADIUS, far_inlets, height_weights=20.0)
    speed = float(full_robot.model.velocityLimit[0]) * 0.999 * RADIUS
    q = full_robot.q0.copy()
    start = controller.task_coordinates(q)[0] / RADIUS - q[0]
    steps = int(2 * np.pi * RADIUS / speed / DT)
    winding, x = 0.0, None
    for step in _run(controller, q, np.array([speed, 0.0, 0.0, 0.0]), steps):
        winding = max(winding, abs(step.x[0] / RADIUS - step.q[0] - start))
        assert step.safety.clearance.arm > 0.0 and step.safety.clearance.holder > 0.0
        x = step.x
    assert winding < 0.2
    assert x[0] == pytest.approx(speed * DT * (steps - 1), abs=1e-3)


def test_null_space_keeps_the_task_when_it_can(full_robot):
    """A scene box placed over the arm: the arm moves away in the null space while the
    probe's held coordinates stay (the task is not slowed)."""
    controller = robin_pin.JogController(full_robot, RADIUS, safety=None)
    pin.framesForwardKinematics(controller.model, controller.data, full_robot.q0)
    elbow = controller.data.oMf[controller.model.getFrameId("dh_6")].translation
    box = Box(center=elbow + np.array([0.0, 0.0, 0.0]) + 0.09 * elbow / np.linalg.norm(elbow),
              size=(0.05, 0.05, 0.05), name="support")  # fmt: skip
    guarded = robin_pin.JogController(full_robot, RADIUS, scene=[box])
    steps = _run(guarded, full_robot.q0, np.zeros(4), 200)
    x0 = steps[0].x
    assert all(s.safety.scale == 1.0 for s in steps)
    np.testing.assert_allclose(steps[-1].x, x0, atol=1e-6)
    assert min(s.safety.clearance.arm for s in steps) > 0.0


def test_settings_are_checked():
    with pytest.raises(robin_pin.ParameterError, match="influence"):
        SafetySettings(influence=0.0)
    with pytest.raises(robin_pin.ParameterError, match="clearance"):
        SafetySettings(clearance=(0.1, 0.1, 0.1))
    with pytest.raises(robin_pin.ParameterError, match="safety=None"):
        robin_pin.JogController(robin_pin.load("full").model, RADIUS)
    with pytest.raises(robin_pin.ParameterError, match="scene"):
        robin_pin.JogController(
            robin_pin.load("full"),
            RADIUS,
            scene=[Cylinder((0, 0, 1), (1, 0, 0), 0.1, 1.0)],
            safety=None,
        )


def test_skipping_far_pairs_changes_no_step(full_robot):
    """Far pairs are skipped while the joints' motion cannot have brought them near: the
    steps are those of a layer that evaluates every pair every step, and every skipped
    distance is a lower bound of the exact one."""
    scenario = robin_pin.load_scenario("seed")
    skipping, evaluating = scenario.controller(full_robot), scenario.controller(full_robot)
    q1 = q2 = scenario.start_configuration(full_robot, skipping)
    slack = evaluating.safety_layer._pair_state[:, 1]  # the per-pair slack of the skip logic
    for segment in scenario.script:
        for _ in range(60):
            a = skipping.step(q1, segment.xdot, scenario.dt)
            slack[:] = -np.inf  # forget: every pair evaluated
            b = evaluating.step(q2, segment.xdot, scenario.dt)
            np.testing.assert_array_equal(a.q, b.q)
            bounds = skipping.safety_layer._work[:, 0]
            exact = evaluating.safety_layer._work[:, 0]
            assert np.all(bounds <= exact + 1e-12)
            q1, q2 = a.q, b.q


def test_null_space_inverse_is_the_unweighted_one(rng):
    """The solver's null space keeps the plain projector: its (J J^T + lambda^2 I)^-1 by
    Cholesky equals the eigendecomposition's (the solver's own), at seeded random
    Jacobians, with and without damping."""
    from robin_pin.solver import _unweighted, damped_inverse

    columns = np.arange(13)
    for k in range(50):
        jac = rng.normal(size=(5, 13))
        damping = 0.05 * (k % 2)
        plain, _, _ = damped_inverse(jac, columns, np.ones(13), 1e9 if damping else 1e-12, damping)
        np.testing.assert_allclose(
            _unweighted(jac, columns, damping), plain, rtol=1e-10, atol=1e-12
        )
