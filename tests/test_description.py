"""The ROBIN description against the report's D-H tables, yourdfpy and finite differences."""

from __future__ import annotations

import gc
import io
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import robin_description
import xacro
import yourdfpy
from conftest import random_configuration, random_lengths
from finite_difference import numerical_jacobian
from reference import dh_forward

import robin_pin
from robin_pin import model as robin_model
from robin_pin.kinematics import frame_jacobian_derivatives, frame_jacobians, frame_placements


def dh_names(nq: int) -> list[str]:
    return [f"dh_{k}" for k in range(nq + 1)]


def random_base(rng) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))


CASES = [("full", 3), ("conventional", None), ("alternative", 3), ("full", 5), ("alternative", 1)]


@pytest.mark.parametrize(("variant", "cells"), CASES)
def test_forward_kinematics_matches_dh_product(variant, cells, rng):
    for _ in range(6):
        p = random_lengths(rng)
        kwargs = dict(p)
        base = None
        if cells is not None:
            kwargs["cells"] = cells
        if variant == "alternative":
            base_se3 = random_base(rng)
            kwargs["base"] = base_se3
            base = base_se3.homogeneous
        robot = robin_pin.load(variant, **kwargs)
        q = random_configuration(robot, rng)
        frames, ee = dh_forward(variant, p, q, cells or 3, base)
        placements = frame_placements(robot.model, robot.data, q, [*dh_names(robot.nq), "ee"])
        for k, (expected, actual) in enumerate(zip([*frames, ee], placements, strict=True)):
            np.testing.assert_allclose(actual.homogeneous, expected, atol=1e-12, err_msg=f"k={k}")


def test_variants_have_the_report_sizes():
    assert robin_pin.load("full").nq == 13
    assert robin_pin.load("conventional").nq == 7
    assert robin_pin.load("alternative").nq == 6
    for cells, n in ((6, 19), (9, 25), (18, 43)):
        model = robin_pin.load("full", cells=cells).model
        assert (model.nq, model.nv) == (n, n)
        assert [model.names[i] for i in range(1, n + 1)] == [f"joint_{i}" for i in range(1, n + 1)]


def test_rail_joint_allows_a_full_turn(full_robot):
    model = full_robot.model
    assert model.joints[1].shortname() == "JointModelRZ"
    assert model.upperPositionLimit[0] - model.lowerPositionLimit[0] >= 2 * np.pi
    assert np.all(model.velocityLimit > 0)


@pytest.mark.parametrize("variant", ["full", "conventional", "alternative"])
def test_yourdfpy_gives_the_same_kinematics(variant, rng):
    p = random_lengths(rng)
    robot = robin_pin.load(variant, **p)
    urdf = yourdfpy.URDF.load(
        io.StringIO(robin_pin.urdf_string(variant, **p)),
        load_meshes=False,
        build_collision_scene_graph=False,
    )
    names = [*dh_names(robot.nq), "ee"]
    for _ in range(5):
        q = random_configuration(robot, rng)
        urdf.update_cfg({f"joint_{i + 1}": q[i] for i in range(robot.nq)})
        placements = frame_placements(robot.model, robot.data, q, names)
        root = "base" if variant == "alternative" else "dh_0"
        for name, placement in zip(names, placements, strict=True):
            actual = urdf.get_transform(frame_to=name, frame_from=root)
            np.testing.assert_allclose(actual, placement.homogeneous, atol=1e-10, err_msg=name)


@pytest.mark.parametrize("variant", ["full", "conventional", "alternative"])
def test_frame_jacobians_match_finite_differences(variant, rng):
    robot = robin_pin.load(variant, **random_lengths(rng))
    model, data = robot.model, robot.data
    names = [*dh_names(robot.nq)[1:], "ee"]
    for _ in range(3):
        q = random_configuration(robot, rng)
        jacobians = frame_jacobians(model, data, q, names)
        placements = frame_placements(model, data, q, names)
        for name, jac, ref in zip(names, jacobians, placements, strict=True):

            def twist(dq, name=name, ref=ref, q=q):
                (m,) = frame_placements(model, data, q + dq, [name])
                return np.concatenate([m.translation, pin.log3(m.rotation @ ref.rotation.T)])

            np.testing.assert_allclose(
                jac, numerical_jacobian(twist, np.zeros(model.nv)), atol=1e-8, err_msg=name
            )


def test_jacobian_time_derivatives_match_finite_differences(full_robot, rng):
    model, data = full_robot.model, full_robot.data
    names = ["dh_4", "dh_8", "dh_13", "ee"]
    for _ in range(3):
        q = random_configuration(full_robot, rng)
        v = rng.normal(size=model.nv)
        expected = numerical_jacobian(
            lambda t, q=q, v=v: frame_jacobians(model, data, q + t[0] * v, names), np.zeros(1)
        )[..., 0]
        actual = frame_jacobian_derivatives(model, data, q, v, names)
        np.testing.assert_allclose(actual, expected, atol=1e-7)


def test_home_posture_is_within_limits_and_collision_free():
    for variant in ("full", "conventional", "alternative"):
        robot = robin_pin.load(variant)
        model = robot.model
        assert np.all(robot.q0 >= model.lowerPositionLimit)
        assert np.all(robot.q0 <= model.upperPositionLimit)
        data = robot.collision_model.createData()
        assert not pin.computeCollisions(
            model, robot.data, robot.collision_model, data, robot.q0, False
        ), variant


def test_adjacent_links_are_not_checked_for_collision(full_robot):
    geoms = full_robot.collision_model.geometryObjects
    pairs = {
        frozenset((geoms[p.first].name.split("_")[1], geoms[p.second].name.split("_")[1]))
        for p in full_robot.collision_model.collisionPairs
        if geoms[p.first].name.startswith("cell_") and geoms[p.second].name.startswith("cell_")
    }
    assert frozenset(("7", "8")) not in pairs
    assert frozenset(("2", "9")) in pairs
    assert all(len(pair) == 2 for pair in pairs)


def test_every_moving_link_has_visual_and_collision_geometry(full_robot):
    for model in (full_robot.visual_model, full_robot.collision_model):
        parents = {g.parentJoint for g in model.geometryObjects}
        assert parents == set(range(full_robot.nq + 1))  # joint 0 carries the rail


def test_repeated_loads_are_independent_copies():
    a = robin_pin.load("full", L3=0.3)
    b = robin_pin.load("full", L3=0.3)
    a.model.lowerPositionLimit[3] = -0.1
    assert b.model.lowerPositionLimit[3] != -0.1
    assert robin_pin.load("full", L3=0.3).model.lowerPositionLimit[3] != -0.1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"variant": "snake"}, "unknown variant 'snake'.*full, conventional, alternative"),
        ({"L8": 0.1}, "unknown parameter.*'L8'.*valid"),
        ({"L3": -0.1}, r"L3 = -0.1 is outside its range \[0.001, 10\] m"),
        ({"L3": 0.0}, r"L3 = 0.0 is outside its range \[0.001, 10\] m"),
        ({"L4": float("nan")}, "L4 must be finite.*nan"),
        ({"pipe_radius": float("inf")}, "pipe_radius must be finite.*inf"),
        ({"L2": "0.1"}, "L2 must be a real number, got '0.1'"),
        ({"L2": True}, "L2 must be a real number, got True"),
        ({"L1": 0.2, "pipe_radius": 0.2}, "L1 = 0.2 m must exceed pipe_radius = 0.2 m"),
        ({"cells": 0}, "cells must be an integer >= 1, got 0"),
        ({"cells": 2.5}, "cells must be an integer >= 1, got 2.5"),
        ({"variant": "conventional", "cells": 3}, "cells does not apply"),
        ({"base": pin.SE3.Identity()}, "base applies to the alternative variant only"),
        ({"variant": "alternative", "base": np.eye(3)}, "base must be a pin.SE3"),
        ({"rail_limit": 3.0}, "rail_limit = 3.0 rad must be >= pi"),
    ],
)
def test_bad_parameters_are_named(kwargs, match):
    kwargs = dict(kwargs)
    variant = kwargs.pop("variant", "full")
    with pytest.raises(robin_pin.ParameterError, match=match):
        robin_pin.load(variant, **kwargs)


def test_bad_configurations_and_frames_are_named(full_robot):
    model, data = full_robot.model, full_robot.data
    with pytest.raises(robin_pin.ConfigurationError, match=r"shape \(13,\), got shape \(12,\)"):
        frame_placements(model, data, np.zeros(12), ["ee"])
    q = np.zeros(13)
    q[4] = np.nan
    with pytest.raises(robin_pin.ConfigurationError, match=r"q\[4\] = nan is not finite"):
        frame_jacobians(model, data, q, ["ee"])
    with pytest.raises(robin_pin.FrameError, match=r"no frame 'tool'.*dh_13, ee"):
        frame_placements(model, data, np.zeros(13), ["tool"])


def test_cli_prints_the_urdf():
    out = subprocess.run(
        [sys.executable, "-m", "robin_pin", "urdf", "--variant", "conventional", "--L1", "0.5"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    model = pin.buildModelFromXML(out)
    assert model.nq == 7
    (placement,) = frame_placements(model, model.createData(), np.zeros(7), ["dh_2"])
    assert placement.translation[1] == pytest.approx(-0.5)


def test_cli_rejects_bad_values():
    result = subprocess.run(
        [sys.executable, "-m", "robin_pin", "urdf", "--L3", "-1"], capture_output=True, text=True
    )
    assert result.returncode == 2
    assert "L3 = -1.0 is outside its range" in result.stderr


def test_the_description_package_names_its_files():
    """robin_description's constants, as in robot_descriptions: the folder and its xacro
    files, which plain xacro expands (to the default full robot) as the loader does."""
    assert os.path.isdir(os.path.join(robin_description.PACKAGE_PATH, "urdf"))
    for path in (robin_description.XACRO_PATH, robin_description.SRDF_XACRO_PATH):
        assert os.path.isfile(path) and path.startswith(robin_description.PACKAGE_PATH)
    model = pin.buildModelFromXML(xacro.process_file(robin_description.XACRO_PATH).toxml())
    assert model.nq == 13 and model.names[-1] == robin_pin.load().model.names[-1]


def test_the_pipe_radius_a_robot_was_loaded_for_is_kept_beside_it():
    robot = robin_pin.load(pipe_radius=0.25, L1=0.35)
    assert robin_model.loaded_pipe_radius(robot) == 0.25
    assert robin_model.loaded_pipe_radius(robin_pin.load()) == 0.203
    assert not hasattr(robot, "pipe_radius")  # a plain RobotWrapper
    for other in (robot.model, pin.RobotWrapper(robot.model), None, 3):
        assert robin_model.loaded_pipe_radius(other) is None
    count = len(robin_model._PIPE_RADII)
    del robot
    gc.collect()
    assert len(robin_model._PIPE_RADII) < count  # not kept alive by the record
