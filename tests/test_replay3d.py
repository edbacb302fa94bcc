"""The 3D replay oracle (tests/replay3d.py) against independent truths: coal distances of
the primitives that Pinocchio's own URDF parser builds, and closed-form cases."""

from __future__ import annotations

import math
import tomllib

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration
from replay3d import (
    PIPE_EXEMPT,
    Replay,
    inlet_sdf,
    inlets_of,
    link_groups,
    parse_collisions,
    pipe_sdf,
    sample_box,
    sample_cylinder,
    scene_sdf,
)
from scenario_family import KINDS, MODES, family, meta, scenario, write_toml

import robin_pin
from robin_pin.scene import Box, Cylinder

R = 0.203
#: Inlets (l, z, radius, height): one beside the arm, one across the seam l = +-pi R, one
#: short one whose top is within reach.
INLETS = ((0.12, 0.42, 0.08, 0.5), (math.pi * R - 0.02, 0.35, 0.1, 0.3), (-0.3, 0.25, 0.05, 0.05))
SCENE = (
    Box(center=(0.45, 0.1, 0.3), size=(0.1, 0.3, 0.05), rpy=(0.3, -0.2, 0.7), name="support"),
    Cylinder(center=(0.0, 0.5, 0.5), axis=(1.0, 0.2, 0.3), radius=0.06, length=0.6, name="tube"),
)
#: coal's GJK tolerance and warm start: a few micrometres.
COAL = 1e-5


@pytest.fixture(scope="module")
def urdf():
    return robin_pin.urdf_string("full")


@pytest.fixture(scope="module")
def replay(urdf):
    return Replay(urdf, R, INLETS, SCENE)


@pytest.fixture(scope="module")
def configurations(full_robot):
    rng = np.random.default_rng(20261216)
    qs = [full_robot.q0]
    qs += [random_configuration(full_robot, rng, 0.25) for _ in range(10)]
    qs += [random_configuration(full_robot, rng, 1.0) for _ in range(14)]
    return np.array(qs)


def _coal_obstacles():
    """The plant as coal shapes with their placements, independent of replay3d."""
    out = [("pipe", coal.Cylinder(R, 100.0), pin.SE3.Identity())]
    for i, (l, z, radius, height) in enumerate(INLETS):
        e = np.array([math.cos(l / R), math.sin(l / R), 0.0])
        length = R + height
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), e).matrix()
        centre = np.array([0.0, 0.0, z]) + 0.5 * length * e
        out.append((f"inlet_{i}", coal.Cylinder(radius, length), pin.SE3(rotation, centre)))
    box, cylinder = SCENE
    out.append(
        (
            box.name,
            coal.Box(*box.size),
            pin.SE3(pin.rpy.rpyToMatrix(*box.rpy), np.array(box.center)),
        )
    )
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), np.array(cylinder.axis))
    out.append(
        (
            cylinder.name,
            coal.Cylinder(cylinder.radius, cylinder.length),
            pin.SE3(rotation.matrix(), np.array(cylinder.center)),
        )
    )
    return out


def _coal_per_link(urdf: str, q: np.ndarray) -> dict[tuple[str, str], float]:
    """{(link, obstacle): smallest coal distance over the link's primitives}, the geometry
    from Pinocchio's URDF parser and its forward kinematics."""
    model = pin.buildModelFromXML(urdf)
    geometry = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION)
    data, gdata = model.createData(), geometry.createData()
    pin.framesForwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, gdata)
    out: dict[tuple[str, str], float] = {}
    for k, obj in enumerate(geometry.geometryObjects):
        link = model.frames[obj.parentFrame].name
        pose = gdata.oMg[k]
        for name, shape, placement in _coal_obstacles():
            result = coal.DistanceResult()
            d = coal.distance(
                obj.geometry,
                coal.Transform3s(pose.rotation, pose.translation),
                shape,
                coal.Transform3s(placement.rotation, placement.translation),
                coal.DistanceRequest(),
                result,
            )
            key = (link, name)
            out[key] = min(out.get(key, math.inf), d)
    return out


# ------------------------------------------------------------------------------ vs coal


def test_matches_coal_for_separated_pairs(replay, urdf, configurations):
    """Separated pairs: coal <= oracle <= coal + the link's covering radius (the oracle
    samples the surface, so it is never below the true distance). Penetrating pairs: the
    oracle is negative (below its sampling bound)."""
    result = replay.clearances(configurations)
    separated = penetrating = 0
    worst_gap = 0.0
    for t, q in enumerate(configurations):
        truth = _coal_per_link(urdf, q)
        for i, link in enumerate(replay.links):
            for j, obstacle in enumerate(replay.obstacle_names):
                value = result.clearance[t, i, j]
                if not replay.valid[i, j]:
                    assert np.isnan(value)
                    continue
                d = truth[(link, obstacle)]
                if d > 1e-4:
                    separated += 1
                    gap = value - d
                    worst_gap = max(worst_gap, gap)
                    assert -COAL <= gap <= replay.covering[i] + COAL, (t, link, obstacle, d)
                elif d < -1e-4:
                    penetrating += 1
                    assert value < replay.covering[i], (t, link, obstacle, d, value)
    assert separated > 2000 and penetrating > 20  # both kinds were exercised
    # the sampling error is in practice much smaller than its bound
    assert worst_gap < 0.5 * replay.covering.max()


def test_home_pose_pipe_clearance_against_coal(urdf, full_robot):
    """At the home pose every link is clear of the pipe (but the exempt ones) and the oracle
    agrees with coal to the sampling bound."""
    replay = Replay(urdf, R)
    result = replay.clearances(full_robot.q0)
    truth = _coal_per_link(urdf, full_robot.q0)
    per_link = result.min_per_link("pipe")
    assert set(per_link) == set(replay.links) - set(PIPE_EXEMPT)
    for link, value in per_link.items():
        d = truth[(link, "pipe")]
        assert d > 0
        i = replay.links.index(link)
        assert d - COAL <= value <= d + replay.covering[i] + COAL


def test_custom_link_shapes_against_coal():
    """A hand-written chain with turned boxes and cylinders (any origin rpy) on revolute
    and prismatic joints: the parsing of origins and shapes agrees with Pinocchio's."""
    urdf = """<robot name="toy">
      <link name="base"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <origin xyz="0.3 0 0.1" rpy="0.2 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <link name="a">
        <collision><origin xyz="0.05 0.01 -0.02" rpy="0.4 -0.7 1.1"/>
          <geometry><box size="0.08 0.03 0.05"/></geometry></collision>
        <collision><origin xyz="0.1 0 0" rpy="0 1.5707963 0.3"/>
          <geometry><cylinder radius="0.015" length="0.2"/></geometry></collision>
      </link>
      <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
        <origin xyz="0.2 0 0" rpy="0 0.5 0"/><axis xyz="1 0 0"/>
        <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
      <link name="b">
        <collision><geometry><cylinder radius="0.03" length="0.04"/></geometry></collision>
      </link>
    </robot>"""
    replay = Replay(urdf, R, INLETS, SCENE, pipe_exempt=())
    rng = np.random.default_rng(7)
    qs = np.column_stack([rng.uniform(-3, 3, 25), rng.uniform(-0.3, 0.3, 25)])
    result = replay.clearances(qs)
    checked = 0
    for t, q in enumerate(qs):
        truth = _coal_per_link(urdf, q)
        for i, link in enumerate(replay.links):
            for j, obstacle in enumerate(replay.obstacle_names):
                d = truth[(link, obstacle)]
                if d > 1e-4:
                    checked += 1
                    gap = result.clearance[t, i, j] - d
                    assert -COAL <= gap <= replay.covering[i] + COAL, (t, link, obstacle)
    assert checked > 200


# ---------------------------------------------------------------------- closed-form cases


def _slider(box_size=(0.04, 0.06, 0.02), offset=(0.02, 0.03, 0.0)) -> str:
    """One link on a prismatic joint along x_0 carrying one box, at ``offset``: with the
    default offset the box's lower x face is at x = q and its edge y = 0 lies on it."""
    return f"""<robot name="slider">
      <link name="world"/>
      <joint name="slide" type="prismatic"><parent link="world"/><child link="probe"/>
        <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <link name="probe"><collision>
        <origin xyz="{offset[0]} {offset[1]} {offset[2]}" rpy="0 0 0"/>
        <geometry><box size="{box_size[0]} {box_size[1]} {box_size[2]}"/></geometry>
      </collision></link>
    </robot>"""


def test_box_above_the_pipe_is_exact():
    """The box's lower face at x = R + h with an edge on y = 0 (a sampled line): the pipe
    clearance is |xy| - R = h exactly; below the surface it is negative, -h."""
    replay = Replay(_slider(), R)
    heights = np.array([0.3, 0.1, 0.01, 0.001, 0.0, -0.004, -0.05])
    result = replay.clearances((R + heights)[:, None])
    np.testing.assert_allclose(result.clearance[:, 0, 0], heights, atol=1e-14)
    point, value = replay.closest([R + 0.01], "probe", "pipe")
    np.testing.assert_allclose(point[:2], [R + 0.01, 0.0], atol=1e-14)
    assert value == pytest.approx(0.01, abs=1e-14)


def test_box_off_the_sampled_line_errs_by_at_most_the_covering_radius():
    """Centred on y = 0 the nearest point of the face may fall between samples: the error
    is second order (the pipe is curved) and within the covering radius."""
    replay = Replay(_slider(box_size=(0.04, 0.061, 0.02), offset=(0.02, 0.0, 0.0)), R)
    h = 0.02
    value = replay.clearances([R + h]).clearance[0, 0, 0]
    assert h <= value <= h + replay.covering[0]
    assert value - h < 1e-5  # second order: (spacing / 2)^2 / (2 R)


def test_inlet_sdf_closed_form():
    """Points on the inlet axis, beside it, above its top, at its top rim and behind the
    pipe axis (its bottom disc)."""
    l, z0, r, height = R * math.pi / 2, 0.3, 0.05, 0.2  # the axis is +y
    top = R + height
    points = np.array(
        [
            [0.0, 0.1, z0],  # on the axis inside the main pipe: nearest the side
            [0.0, top - 0.01, z0],  # on the axis near the top
            [0.0, top + 0.07, z0],  # above the top on the axis
            [0.0, 0.3, z0 + r + 0.04],  # beside, along z
            [0.09, 0.3, z0],  # beside, along x
            [0.0, top + 0.04, z0 + r + 0.03],  # above and beside the rim
            [0.0, -0.05, z0],  # behind the pipe axis: the bottom disc
            [0.0, 0.3, z0 + r],  # on the side surface
        ]
    )
    expected = [-r, -0.01, 0.07, 0.04, 0.09 - r, math.hypot(0.03, 0.04), 0.05, 0.0]
    np.testing.assert_allclose(inlet_sdf(points, R, l, z0, r, height), expected, atol=1e-14)
    # the same inlet at l = -pi/2 R points along -y
    mirrored = points * np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(inlet_sdf(mirrored, R, -l, z0, r, height), expected, atol=1e-14)


def test_pipe_and_scene_sdf_closed_form():
    np.testing.assert_allclose(
        pipe_sdf(np.array([[0.3, 0.4, 7.0], [0.0, 0.1, -3.0]]), 0.2), [0.3, -0.1], atol=1e-15
    )
    box = Box(center=(1.0, 2.0, 3.0), size=(0.2, 0.4, 0.6), rpy=(0.0, 0.0, math.pi / 2))
    # turned a quarter about z: the box's x (0.2) is along y_0, its y (0.4) along -x_0
    points = np.array(
        [[1.0, 2.0, 3.0], [1.0, 2.3, 3.0], [1.5, 2.0, 3.0], [1.3, 2.2, 3.4], [1.0, 2.0, 3.25]]
    )
    expected = [-0.1, 0.2, 0.3, math.sqrt(0.1**2 + 0.1**2 + 0.1**2), -0.05]
    np.testing.assert_allclose(scene_sdf(points, box), expected, atol=1e-14)
    cylinder = Cylinder(center=(0.0, 0.0, 1.0), axis=(0.0, 1.0, 0.0), radius=0.1, length=0.4)
    points = np.array([[0.0, 0.0, 1.0], [0.0, 0.5, 1.0], [0.3, 0.1, 1.0], [0.2, 0.3, 1.2]])
    expected = [-0.1, 0.3, 0.2, math.hypot(math.hypot(0.2, 0.2) - 0.1, 0.1)]
    np.testing.assert_allclose(scene_sdf(points, cylinder), expected, atol=1e-14)


# --------------------------------------------------------------------------- the sampling


def test_box_samples_cover_the_surface():
    size = (0.05, 0.031, 0.012)
    points, cover = sample_box(size, 0.002)
    half = np.array(size) / 2
    on_face = np.isclose(np.abs(points), half, atol=1e-15).any(axis=1)
    assert on_face.all() and (np.abs(points) <= half + 1e-15).all()
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for corner in corners * half:
        assert np.linalg.norm(points - corner, axis=1).min() < 1e-15
    assert cover <= 0.002 / math.sqrt(2) + 1e-15
    # random surface points lie within the covering radius of a sample
    rng = np.random.default_rng(3)
    probe = rng.uniform(-half, half, (2000, 3))
    axis = rng.integers(0, 3, 2000)
    probe[np.arange(2000), axis] = np.sign(rng.uniform(-1, 1, 2000)) * half[axis]
    nearest = np.sqrt(((probe[:, None] - points[None]) ** 2).sum(-1)).min(axis=1)
    assert nearest.max() <= cover + 1e-12


def test_cylinder_samples_cover_the_surface():
    radius, length = 0.0144, 0.05
    points, cover = sample_cylinder(radius, length, 0.002)
    rho = np.hypot(points[:, 0], points[:, 1])
    on_side = np.isclose(rho, radius, atol=1e-15)
    on_cap = np.isclose(np.abs(points[:, 2]), length / 2, atol=1e-15) & (rho <= radius + 1e-15)
    assert (on_side | on_cap).all()
    assert cover <= 0.002
    rng = np.random.default_rng(4)
    n = 3000
    theta = rng.uniform(0, 2 * math.pi, n)
    side = np.column_stack(
        [radius * np.cos(theta), radius * np.sin(theta), rng.uniform(-length / 2, length / 2, n)]
    )
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    cap = np.column_stack(
        [r * np.cos(theta), r * np.sin(theta), np.where(theta < math.pi, 1, -1) * length / 2]
    )
    for probe in (side, cap):
        nearest = np.sqrt(((probe[:, None] - points[None]) ** 2).sum(-1)).min(axis=1)
        assert nearest.max() <= cover + 1e-12


def test_collision_parsing_and_loud_failures(urdf):
    primitives = parse_collisions(urdf)
    kinds = {p.kind for p in primitives}
    assert kinds == {"box", "cylinder"}
    links = {p.link for p in primitives}
    assert {"dh_0", "cell_1", "cell_13", "ee_link", "ee"} <= links
    assert sum(p.link == "dh_0" for p in primitives) == 24
    sphere = _slider().replace('<box size="0.04 0.06 0.02"/>', '<sphere radius="0.02"/>')
    with pytest.raises(ValueError, match="sphere"):
        parse_collisions(sphere)
    with pytest.raises(ValueError, match="sphere"):
        Replay(sphere, R)


# ------------------------------------------------------------------------ the evaluation


def test_pruned_evaluation_equals_brute_force(replay, configurations):
    """The branch and bound over the sample tree returns the minimum over all samples."""
    result = replay.clearances(configurations)
    for t in range(0, len(configurations), 3):
        np.testing.assert_allclose(
            result.clearance[t], replay.brute_force(configurations[t]), atol=1e-12, rtol=0
        )


def test_pipe_exemption_and_names(replay):
    assert replay.obstacle_names == ("pipe", "inlet_0", "inlet_1", "inlet_2", "support", "tube")
    assert replay.links[:2] == ("dh_0", "cell_1")
    exempt = [replay.links.index(link) for link in PIPE_EXEMPT]
    assert not replay.valid[exempt, 0].any() and replay.valid[exempt, 1:].all()
    assert replay.valid[2:, :].all()
    assert replay.covering.max() < 0.0015


def test_result_helpers(replay, configurations):
    result = replay.clearances(configurations[:5])
    assert result.clearance.shape == (5, len(replay.links), len(replay.obstacle_names))
    step, link, obstacle, distance = result.worst()
    c = np.where(np.isnan(result.clearance), np.inf, result.clearance)
    assert distance == c.min()
    assert result.clearance[step, replay.links.index(link), result.obstacles.index(obstacle)] == (
        distance
    )
    per_link = result.min_per_link("inlet_1")
    assert set(per_link) == set(replay.links)
    assert min(per_link.values()) == result.worst("inlet_1")[3]
    np.testing.assert_array_equal(result.per_step(), c.min(axis=(1, 2)))
    groups = result.min_per_group()
    assert set(groups) == {"rail", "carriage", "arm", "snake", "probe"}
    assert "pipe" not in groups["rail"] and "pipe" not in groups["carriage"]
    assert min(v[0] for entry in groups.values() for v in entry.values()) == distance
    groups = link_groups(replay.links)
    assert groups["cell_7"] == "arm" and groups["cell_8"] == "snake" and groups["ee"] == "probe"
    assert set(link_groups(["cell_1", "cell_6", "ee"]).values()) == {"snake", "probe"}
    assert "rail" in result.format()


def test_inlets_of_scenario_obstacles():
    obstacles = (
        robin_pin.Inlet(0.1, 0.3, 0.05),
        robin_pin.Inlet(-0.2, 0.4, 0.06, weight=2.0, height=0.3, envelope="exact"),
    )
    assert inlets_of(obstacles) == ((0.1, 0.3, 0.05, 0.5), (-0.2, 0.4, 0.06, 0.3))


def test_the_rail_ring_against_an_inlet_over_it():
    """The rail ring (fixed to the world) is checked against the inlets once: an inlet
    standing over the ring at z = 0 cuts it, one farther along z does not."""
    urdf = robin_pin.urdf_string("full")
    rail = Replay(urdf, R, [(0.0, 0.0, 0.05, 0.5), (0.0, 0.3, 0.05, 0.5)])
    result = rail.clearances(np.zeros((2, 13)))
    i = rail.links.index("dh_0")
    assert (result.clearance[:, i, 1] < 0).all()
    assert (result.clearance[:, i, 2] > 0.2).all()
    np.testing.assert_array_equal(result.clearance[0, i], result.clearance[1, i])


# ---------------------------------------------------------------- the scenario family


def test_scenario_family_passes_the_checks_and_round_trips(tmp_path):
    """Generated scenarios of every kind and mode pass parse_scenario, survive the TOML
    writer unchanged, and place their inlets as documented."""
    raws = family(11, 4, modes=MODES)
    raws.append(scenario("full_turn", 150, seed=5, inlets=5))
    raws.append(scenario("z_across", 800, seed=6))
    assert {meta(raw)["kind"] for raw in raws} == set(KINDS)
    for raw in raws:
        path = write_toml(raw, tmp_path / f"{raw['name']}.toml")
        assert tomllib.loads(path.read_text()) == raw
        parsed = robin_pin.load_scenario(path)  # scenario() checked raw with parse_scenario
        info = meta(raw)
        k, R = float(info["k"]), parsed.pipe_radius
        assert parsed.robot_parameters["L1"] == pytest.approx(0.3 * k)
        assert math.isclose(R, 0.203 * k, rel_tol=1e-3)
        for o in parsed.obstacles:
            assert 0.15 * k <= abs(o.z) <= 0.9 * k and o.radius <= 0.7 * R
        if info["kind"] == "full_turn":
            turn = parsed.script[-1]
            assert abs(turn.xdot[0]) * turn.duration == pytest.approx(2 * math.pi * R)
        elif parsed.mode == "developed_view":
            assert 2.0 <= parsed.duration <= 6.0
    z_across = raws[-1]
    assert "inlet_0 path" in z_across["description"]
