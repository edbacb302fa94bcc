"""Exact 3D clearance (robin_pin.clearance): coal through Pinocchio against independent
computations, the exclusion list, bad input, and the report script."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

import robin_pin
from robin_pin.clearance import (
    DEFAULT_EXCLUDE,
    PIPE,
    ClearanceModel,
    Environment,
    inlet_placement,
)
from robin_pin.plant import Inlet
from robin_pin.programs import clearance as report_program

R = 0.203


# -- independent references ------------------------------------------------------------------


def point_to_cylinder(p: np.ndarray, radius: float, half_length: float) -> float:
    """Signed distance from point p (cylinder frame: axis z, centred) to a solid cylinder."""
    s = math.hypot(p[0], p[1])
    t = abs(p[2])
    if s <= radius and t <= half_length:
        return -min(radius - s, half_length - t)
    return math.hypot(max(s - radius, 0.0), max(t - half_length, 0.0))


def ball_robot(radius: float) -> pin.RobotWrapper:
    """A sphere on three prismatic joints x, y, z: q is the position of its centre."""
    model = pin.Model()
    model.name = "ball"
    joint = 0
    for name, kind in (("x", pin.JointModelPX), ("y", pin.JointModelPY), ("z", pin.JointModelPZ)):
        joint = model.addJoint(joint, kind(), pin.SE3.Identity(), f"joint_{name}")
    frame = model.addFrame(pin.Frame("ball", joint, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    collision = pin.GeometryModel()
    collision.addGeometryObject(
        pin.GeometryObject("ball_0", joint, frame, pin.SE3.Identity(), coal.Sphere(radius))
    )
    return pin.RobotWrapper(model, collision, collision.copy())


def cylinder_to_line_distance(
    center, rotation, radius, half_length, point, direction, iterations=4000
) -> float:
    """min over the solid cylinder (centre, rotation, axis its local z, radius, half length)
    of the distance to the line through ``point`` along unit ``direction``: a convex QP over
    the cylinder's local coordinates s, solved by projected gradient (the projection onto
    the cylinder clips s_z to the half length and s_xy to the disc)."""
    P = np.eye(3) - np.outer(direction, direction)
    A = P @ rotation
    b = P @ (center - point)
    step = 1.0 / (2.0 * np.linalg.norm(A, 2) ** 2)
    s = np.zeros(3)
    for _ in range(iterations):
        s = s - step * 2.0 * A.T @ (A @ s + b)
        s[2] = min(max(s[2], -half_length), half_length)
        across = math.hypot(s[0], s[1])
        if across > radius:
            s[:2] *= radius / across
    return float(np.linalg.norm(A @ s + b)), center + rotation @ s


# -- the environment against analytic distances ------------------------------------------------


@pytest.fixture
def environment():
    return Environment(R, [Inlet(0.10, 0.62, 0.06), Inlet(-0.17, 0.30, 0.05, height=0.3)])


def test_environment_objects(environment):
    assert environment.names == ("pipe", "inlet_0", "inlet_1")
    pipe, a, b = environment.objects
    assert pipe.geometry.radius == R
    assert a.geometry.radius == 0.06
    assert a.geometry.halfLength == pytest.approx(0.5 * (R + 0.5))
    assert b.geometry.halfLength == pytest.approx(0.5 * (R + 0.3))


@pytest.mark.parametrize("l", [0.1, -0.17, 0.6, -0.63, 2.0])
def test_inlet_axis_meets_the_surface_at_its_developed_view_position(l):
    inlet = Inlet(l, 0.4, 0.05)
    placement = inlet_placement(R, inlet)
    axis = placement.rotation[:, 2]
    assert np.linalg.det(placement.rotation) == pytest.approx(1.0)
    start = placement.translation - 0.5 * (R + inlet.height) * axis
    np.testing.assert_allclose(start, [0.0, 0.0, 0.4], atol=1e-12)
    on_surface = pin.SE3(np.eye(3), start + R * axis)
    f = robin_pin.developed_view(on_surface, R)
    period = 2 * math.pi * R
    assert (f[0] - l + 0.5 * period) % period - 0.5 * period == pytest.approx(0.0, abs=1e-12)
    assert f[1] == pytest.approx(0.4)
    assert f[2] == pytest.approx(0.0, abs=1e-12)


def test_ball_distances_match_analytic(environment, rng):
    """A sphere of radius 1 cm at random places round the pipe: coal through Pinocchio
    against the analytic point-to-cylinder distance less the sphere radius."""
    radius = 0.01
    model = ClearanceModel(ball_robot(radius), environment)
    assert model.links == ("ball",)
    for _ in range(200):
        rho = rng.uniform(R + 0.002, R + 0.25)
        phi = rng.uniform(-math.pi, math.pi)
        centre = np.array([rho * math.cos(phi), rho * math.sin(phi), rng.uniform(0.0, 0.9)])
        c = model.distances(centre)
        expected = {PIPE: rho - R - radius}
        for obj in environment.objects[1:]:
            local = obj.placement.actInv(centre)
            expected[obj.name] = (
                point_to_cylinder(local, obj.geometry.radius, obj.geometry.halfLength) - radius
            )
        for name, value in expected.items():
            assert c.per_obstacle[name] == pytest.approx(value, abs=1e-6), name
        assert c.distance == pytest.approx(min(expected.values()), abs=1e-6)
        assert c.link == "ball" and c.geometry == "ball_0"
        assert c.in_contact == (c.distance <= 0)


def test_ball_penetration_is_negative(environment):
    """Signed distances (coal EPA): a 10 mm sphere whose centre is 6 mm outside an inlet's
    side is 4 mm into it; with the centre 6 mm inside, 16 mm."""
    model = ClearanceModel(ball_robot(0.01), environment)
    inlet = environment.inlets[0]
    phi = inlet.l / R
    rho = R + 0.03  # 3 cm above the surface, on the branch's side facing -z
    for offset, expected in ((-0.006, -0.004), (0.006, -0.016)):
        z = inlet.z - inlet.radius + offset
        c = model.distances(np.array([rho * math.cos(phi), rho * math.sin(phi), z]))
        assert c.obstacle == "inlet_0"
        assert c.distance == pytest.approx(expected, abs=1e-6)
        assert c.in_contact


def test_probe_cylinder_against_the_pipe_and_an_inlet(full_robot, rng):
    """The probe cylinder ee_0 of the full robot at random poses: coal against an independent
    convex QP (cylinder to the pipe axis line, and to the inlet axis line)."""
    inlet = Inlet(0.0, 0.55, 0.06)
    env = Environment(R, [inlet])
    model = ClearanceModel(full_robot, env)
    geometry = full_robot.collision_model.geometryObjects[
        full_robot.collision_model.getGeometryId("ee_0")
    ]
    probe = geometry.geometry
    assert isinstance(probe, coal.Cylinder)
    # the URDF's probe: diameter 0.4 L7, length 0.3 L7 (L7 = 0.1 m by default)
    L7 = robin_pin.default_parameters()["L7"]
    assert probe.radius == pytest.approx(0.2 * L7) and probe.halfLength == pytest.approx(0.15 * L7)
    size = (probe.radius, probe.halfLength)
    data = full_robot.model.createData()
    gdata = full_robot.collision_model.createData()
    probe_id = full_robot.collision_model.getGeometryId("ee_0")
    placement = inlet_placement(R, inlet)
    axis_point = placement.translation
    axis = placement.rotation[:, 2]
    checked = 0
    for _ in range(30):
        q = full_robot.q0 + rng.normal(scale=0.15, size=13)
        q = np.clip(q, full_robot.model.lowerPositionLimit, full_robot.model.upperPositionLimit)
        pin.framesForwardKinematics(full_robot.model, data, q)
        pin.updateGeometryPlacements(full_robot.model, data, full_robot.collision_model, gdata)
        cylinder = gdata.oMg[probe_id]
        ee = data.oMf[full_robot.model.getFrameId("ee")]  # the probe: on z_e, in front of ee
        z_e = ee.rotation[:, 2]
        np.testing.assert_allclose(cylinder.rotation[:, 2], z_e, atol=1e-12)
        np.testing.assert_allclose(
            cylinder.translation, ee.translation + probe.halfLength * z_e, atol=1e-12
        )
        c = model.distances(q)
        to_pipe, _ = cylinder_to_line_distance(
            cylinder.translation, cylinder.rotation, *size, np.zeros(3), np.array([0.0, 0.0, 1.0])
        )
        if to_pipe - R > 1e-4:  # outside the pipe: the signed distance is the QP's
            assert c.per_pair[("ee_0", PIPE)] == pytest.approx(to_pipe - R, abs=1e-6)
            checked += 1
        to_axis, nearest = cylinder_to_line_distance(
            cylinder.translation, cylinder.rotation, *size, axis_point, axis
        )
        along = float((nearest - axis_point) @ axis)
        if to_axis - inlet.radius > 1e-4 and abs(along) < 0.5 * (R + inlet.height) - 0.05:
            assert c.per_pair[("ee_0", "inlet_0")] == pytest.approx(
                to_axis - inlet.radius, abs=1e-6
            )
            checked += 1
    assert checked >= 30


def test_clearance_model_matches_coal_directly(full_robot, environment):
    """The Pinocchio plumbing (placements, pairs) against coal.distance on each geometry."""
    model = ClearanceModel(full_robot, environment)
    q = full_robot.q0
    c = model.distances(q)
    data = full_robot.model.createData()
    gdata = full_robot.collision_model.createData()
    pin.framesForwardKinematics(full_robot.model, data, q)
    pin.updateGeometryPlacements(full_robot.model, data, full_robot.collision_model, gdata)
    for i, geometry in enumerate(full_robot.collision_model.geometryObjects):
        direct = environment.distances_to(geometry.geometry, gdata.oMg[i])
        for name, value in zip(environment.names, direct, strict=True):
            if (geometry.name, name) in c.per_pair:
                # coal's GJK tolerance and Pinocchio's warm start: a few micrometres
                assert c.per_pair[(geometry.name, name)] == pytest.approx(value, abs=1e-5)
    best = min(c.per_pair, key=c.per_pair.get)
    assert (c.geometry, c.obstacle) == best
    assert c.per_link[c.link] == c.distance
    assert np.linalg.norm(c.robot_point - c.obstacle_point) == pytest.approx(
        abs(c.distance), abs=1e-6
    )
    link, distance = c.closest_to("inlet_0")
    assert distance == c.per_obstacle["inlet_0"]
    assert c.per_link[link] <= distance


def test_along_matches_distances(full_robot, environment):
    model = ClearanceModel(full_robot, environment)
    qs = np.array([full_robot.q0, full_robot.q0 + 0.05, full_robot.q0 - 0.05])
    trace = model.along(qs)
    for t, q in enumerate(qs):
        c = model.distances(q)
        close = {"abs": 1e-5}  # warm-started GJK: equal to a few micrometres
        assert trace.distance[t] == pytest.approx(c.distance, **close)
        assert trace.link[t] == c.link and trace.obstacle[t] == c.obstacle
        for j, name in enumerate(trace.obstacles):
            assert trace.per_obstacle[t, j] == pytest.approx(c.per_obstacle[name], **close)
        for j, name in enumerate(trace.links):
            assert trace.per_link[t, j] == pytest.approx(c.per_link[name], **close)
        assert trace.inlet_distance[t] == pytest.approx(c.inlet_distance, **close)
    assert trace.to(PIPE) == pytest.approx(trace.per_obstacle[:, 0])


# -- the exclusion list --------------------------------------------------------------------------


def test_default_exclusion_rail_and_carriage_from_the_pipe_only(full_robot, environment):
    model = ClearanceModel(full_robot, environment)
    assert model.excluded == frozenset(DEFAULT_EXCLUDE)
    pairs = set(model.pairs)
    for name in ("dh_0_0", "dh_0_23", "cell_1_0"):
        assert (name, PIPE) not in pairs
        assert (name, "inlet_0") in pairs  # still checked against the inlets
    # without exclusion the carriage box sits on the pipe: distance 0
    everything = ClearanceModel(full_robot, environment, exclude=())
    c = everything.distances(full_robot.q0)
    assert c.per_pair[("cell_1_0", PIPE)] == pytest.approx(0.0, abs=1e-9)
    assert c.distance <= 1e-9
    assert ClearanceModel(full_robot, environment).distances(full_robot.q0).distance > 0


def test_exclusion_of_a_link_and_of_a_pair(full_robot, environment):
    model = ClearanceModel(full_robot, environment, exclude=["ee", ("ee_link", PIPE)])
    c = model.distances(full_robot.q0)
    assert not any(g == "ee_0" for g, _ in model.pairs)
    assert "ee" not in c.per_link
    assert ("ee_link_0", PIPE) not in c.per_pair
    assert ("ee_link_0", "inlet_0") in c.per_pair
    # dh_0 and cell_1 are no longer excluded when an explicit list is given
    assert ("cell_1_0", PIPE) in c.per_pair


def test_alternative_variant_without_rail(alternative_robot):
    """The alternative part alone has no rail ring, and its cell_1 is a snake cell, not the
    carriage: no default exclusions."""
    model = ClearanceModel(alternative_robot, Environment(R))
    assert model.excluded == frozenset()
    assert ("cell_1_0", PIPE) in model.pairs
    assert np.isfinite(model.distance(alternative_robot.q0))


def test_failed_query_is_recomputed(full_robot, environment):
    """A pair whose coal result is absurd is recomputed from scratch (coal.distance)."""
    model = ClearanceModel(full_robot, environment)
    values = model._compute(full_robot.q0)
    for k in (0, len(values) // 2, len(values) - 1):
        assert model._recompute(k) == pytest.approx(values[k], abs=1e-5)


# -- bad input -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((-0.2,), {}, "pipe radius"),
        ((math.nan,), {}, "pipe radius"),
        (("0.2",), {}, "pipe radius"),
        ((True,), {}, "pipe radius"),
        ((R, [Inlet(0.0, 0.0, 0.3)]), {}, r"inlets\[0\].radius"),
        ((R, [object()]), {}, r"inlets\[0\]"),
        ((R, Inlet(0.0, 0.0, 0.1)), {}, "sequence"),
        ((R,), {"pipe_length": 0.0}, "pipe length"),
        ((R,), {"pipe_length": math.inf}, "pipe length"),
        ((R,), {"inlet_height": -1.0}, "inlet_height"),
    ],
)
def test_environment_bad_input(args, kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        Environment(*args, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"l": math.nan, "z": 0.0, "radius": 0.1}, "inlet l"),
        ({"l": 0.0, "z": math.inf, "radius": 0.1}, "inlet z"),
        ({"l": 0.0, "z": 0.0, "radius": 0.0}, "inlet radius"),
        ({"l": 0.0, "z": 0.0, "radius": 0.1, "height": -0.1}, "inlet height"),
        ({"l": "0", "z": 0.0, "radius": 0.1}, "inlet l"),
    ],
)
def test_inlet_bad_input(kwargs, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        Inlet(**kwargs)


@pytest.mark.parametrize(
    ("exclude", "match"),
    [
        (["no_such_link"], "no_such_link"),
        ([("ee", "no_such_object")], "no_such_object"),
        ("ee", "did you mean"),
        ([42], "link name or a"),
        ([("ee", "pipe", "x")], "link name or a"),
    ],
)
def test_exclude_bad_input(full_robot, environment, exclude, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        ClearanceModel(full_robot, environment, exclude=exclude)


def test_exclude_everything_is_an_error(full_robot, environment):
    links = list(dict.fromkeys(ClearanceModel(full_robot, environment).links))
    with pytest.raises(robin_pin.ParameterError, match="nothing to compute"):
        ClearanceModel(full_robot, environment, exclude=links)


def test_model_bad_input(full_robot, environment):
    with pytest.raises(robin_pin.ParameterError, match="RobotWrapper"):
        ClearanceModel(full_robot.model, environment)
    with pytest.raises(robin_pin.ParameterError, match="Environment"):
        ClearanceModel(full_robot, R)
    model = ClearanceModel(full_robot, environment)
    with pytest.raises(robin_pin.ConfigurationError, match="shape"):
        model.distances(np.zeros(12))
    q = full_robot.q0.copy()
    q[3] = math.nan
    with pytest.raises(robin_pin.ConfigurationError, match=r"q\[3\]"):
        model.distances(q)
    with pytest.raises(robin_pin.ParameterError, match="shape"):
        model.along(np.zeros((3, 12)))
    with pytest.raises(robin_pin.ParameterError, match="unknown object"):
        model.along([full_robot.q0]).to("nothing")
    with pytest.raises(robin_pin.ParameterError, match="no distances"):
        model.distances(full_robot.q0).closest_to("nothing")


# -- the report program ----------------------------------------------------------------------------


def test_report_script_on_seed(tmp_path, capsys):
    assert report_program.main(["--scenario", "seed", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "smallest 3D clearance" in out and "inlet_1" in out
    for name in ("trajectory.csv", "clearance.csv", "report.txt"):
        assert (tmp_path / name).is_file()
    rows = (tmp_path / "clearance.csv").read_text().splitlines()
    scenario = robin_pin.load_scenario("seed")
    assert len(rows) == 1 + round(scenario.duration / scenario.dt) + 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "no_such_scenario"], "no_such_scenario"),
        (["--scenario", "seed", "--inlet-height", "-1"], "--inlet-height"),
        (["--scenario", "seed", "--pipe-length", "nan"], "--pipe-length"),
        ([], "--scenario"),
    ],
)
def test_report_script_bad_input(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        report_program.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_report_script_out_is_a_file(tmp_path, capsys):
    file = tmp_path / "taken"
    file.write_text("")
    with pytest.raises(SystemExit) as exit_info:
        report_program.main(["--scenario", "seed", "--out", str(file)])
    assert exit_info.value.code == 2
    assert "not a folder" in capsys.readouterr().err


def test_dense_scenario_is_shipped_and_starts_clear():
    """dense: five inlets, two of them r/R = 0.6; the start pose is clear of all of them
    in the developed view and in 3D."""
    scenario = robin_pin.load_scenario("dense")
    ratios = sorted(o.radius / scenario.pipe_radius for o in scenario.obstacles)
    assert len(ratios) == 5 and ratios[-1] == pytest.approx(0.6, abs=1e-3)
    robot = scenario.load_robot()
    q = scenario.start_configuration(robot)
    assert scenario.controller(robot).objective_terms(q).min_clearance > 0
    c = ClearanceModel(robot, Environment.from_scenario(scenario)).distances(q)
    assert c.inlet_distance > 0


# -- copies and pickles (issue 12) ------------------------------------------------------------


def _copies(obj):
    """The original, its deepcopy and its pickle round trip."""
    import copy
    import pickle

    return [obj, copy.deepcopy(obj), pickle.loads(pickle.dumps(obj))]


def _jog(rng, controllers, q, steps, guards=()):
    """Step every controller from ``q`` with the same seeded commands; every step and every
    report of the standalone ``guards`` (checking the first controller's steps) must agree
    bit for bit."""
    qs = [q] * len(controllers)
    for _ in range(steps):
        xdot = rng.uniform(-0.05, 0.05, 4)
        results = [c.step(qq, xdot, 0.004) for c, qq in zip(controllers, qs, strict=True)]
        for r in results[1:]:
            assert np.array_equal(r.q, results[0].q)
            assert np.array_equal(r.qdot, results[0].qdot)
            assert r.guard == results[0].guard
        reports = [g.check(qs[0], results[0].q) for g in guards]
        assert all(r == reports[0] for r in reports[1:])
        if guards:
            distances = [g.model.pair_distances(results[0].q) for g in guards]
            assert all(np.array_equal(d, distances[0]) for d in distances[1:])
        qs = [r.q for r in results]
    return qs[0]


def test_a_clearance_guard_and_a_controller_with_one_copy_and_pickle(full_robot):
    """copy.deepcopy and pickle of a ClearanceGuard, and of a JogController guarded by one
    (which copies its guard along): the copies, made fresh and after 10 steps (coal's warm
    starts included), give the original's steps, guard reports and pair distances bit for
    bit over 30 seeded steps; a copy shares no coal shape with the original."""
    from robin_pin.clearance import ClearanceGuard
    from robin_pin.jog import JogController

    environment = Environment(R, [Inlet(-0.17, 0.30, 0.05)])
    fresh = JogController(
        full_robot, R, guard=ClearanceGuard(ClearanceModel(full_robot, environment))
    )
    copies = _copies(fresh)  # the reproduction raised TypeError / RuntimeError here
    assert all(isinstance(c.guard, ClearanceGuard) for c in copies)
    assert len({id(c.guard) for c in copies}) == 3
    _jog(np.random.default_rng(3), copies, full_robot.q0.copy(), 30)

    controller = JogController(
        full_robot, R, guard=ClearanceGuard(ClearanceModel(full_robot, environment))
    )
    guard = ClearanceGuard(ClearanceModel(full_robot, environment), slow=0.03, stop=0.003)
    rng = np.random.default_rng(7)
    q = full_robot.q0.copy()
    for _ in range(10):  # used: cached distances, statistics and warm starts to carry over
        q_next = controller.step(q, rng.uniform(-0.05, 0.05, 4), 0.004).q
        guard.check(q, q_next)
        q = q_next
    guards = _copies(guard)
    for g in guards[1:]:
        assert (g.slow, g.stop, g.steps, g.slowed, g.min_clearance) == (
            guard.slow, guard.stop, guard.steps, guard.slowed, guard.min_clearance,
        )  # fmt: skip
        assert g.model.pairs == guard.model.pairs and g.model.excluded == guard.model.excluded
    _jog(rng, _copies(controller), q, 30, guards)
    assert len({g.steps for g in guards}) == 1 and guards[0].steps == 40


def _grow(model: ClearanceModel) -> None:
    """Make every robot shape of ``model`` three times as large, in place."""
    for item in model.geometry_model.geometryObjects:
        shape = item.geometry
        if isinstance(shape, coal.Box):
            shape.halfSide = 3.0 * shape.halfSide
        elif isinstance(shape, coal.Cylinder | coal.Capsule | coal.Sphere):
            shape.radius = 3.0 * shape.radius


def test_copies_of_a_clearance_model_share_no_shapes(full_robot):
    """The shapes of a copy or pickle are clones: growing them changes the copy's distances,
    neither the original's nor the robot's (beyond coal's warm-start jitter)."""
    import copy

    q = full_robot.q0
    model = ClearanceModel(full_robot, Environment(R))
    before = model.pair_distances(q).copy()
    for duplicate in _copies(model)[1:]:
        _grow(duplicate)
        assert np.max(np.abs(duplicate.pair_distances(q) - before)) > 0.05
    mine = copy.deepcopy(model)
    assert np.max(np.abs(model.pair_distances(q) - before)) < 1e-5
    assert (
        np.max(np.abs(ClearanceModel(full_robot, Environment(R)).pair_distances(q) - before)) < 1e-5
    )
    _grow(model)  # nor the copies' (made before)
    assert np.max(np.abs(mine.pair_distances(q) - before)) < 1e-5


def test_clearance_models_and_results_copy_and_pickle(full_robot):
    """A ClearanceModel (with its exclusions) and a Clearance copy and pickle; the copies
    give the same distances and the same result, its mappings still read-only."""
    environment = Environment(R, [Inlet(0.10, 0.62, 0.06)])
    model = ClearanceModel(full_robot, environment, exclude=[("dh_0", PIPE), "cell_1"])
    q = full_robot.q0.copy()
    model.distance(q)  # a warm start to carry over
    models = _copies(model)
    for copy_ in models[1:]:
        assert copy_.excluded == model.excluded and copy_.pairs == model.pairs
        assert copy_.environment.names == model.environment.names
    for q_next in (q, q + 0.01, q - 0.02):
        distances = [m.pair_distances(q_next) for m in models]
        for values in distances[1:]:
            np.testing.assert_array_equal(values, distances[0])
    result = model.distances(q)
    for copy_ in _copies(result)[1:]:
        assert (copy_.distance, copy_.link, copy_.obstacle) == (
            result.distance, result.link, result.obstacle,
        )  # fmt: skip
        assert dict(copy_.per_pair) == dict(result.per_pair)
        np.testing.assert_array_equal(copy_.robot_point, result.robot_point)
        assert copy_.closest_to(PIPE) == result.closest_to(PIPE)
        with pytest.raises(TypeError):
            copy_.per_link["cell_3"] = 0.0  # type: ignore[index]


def test_a_clearance_model_owns_its_robot():
    """Changes to the caller's collision shapes after construction (in place) do not reach
    the ClearanceModel (its own clones)."""
    robot = robin_pin.load("full")
    model = ClearanceModel(robot, Environment(R))
    before = model.pair_distances(robot.q0).copy()
    grown = ClearanceModel(robot, Environment(R))
    for item in robot.collision_model.geometryObjects:
        shape = item.geometry
        if isinstance(shape, coal.Box):
            shape.halfSide = 3.0 * shape.halfSide
        elif isinstance(shape, coal.Cylinder | coal.Capsule | coal.Sphere):
            shape.radius = 3.0 * shape.radius
    assert (
        np.max(np.abs(ClearanceModel(robot, Environment(R)).pair_distances(robot.q0) - before))
        > 0.05
    )
    # (coal's warm start: the same configuration again agrees to a few micrometres)
    np.testing.assert_allclose(model.pair_distances(robot.q0), before, atol=1e-5)
    np.testing.assert_allclose(grown.pair_distances(robot.q0), before, atol=1e-5)
