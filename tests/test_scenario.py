"""Scenario files: the documented format, checked keys, and runs written to CSV."""

from __future__ import annotations

import csv
import textwrap

import numpy as np
import pytest

import robin_pin
from robin_pin.runs import run_scenario, summarize, write_csv

MINIMAL = """
[robot]
pipe_radius = 0.25
L1 = 0.34

[controller]
h_star = 0.07
height_weights = 20.0
obstacle_weights = 200.0
dt = 0.005

[[obstacles]]
l = 0.05
z = 0.55
radius = 0.04

[[script]]
duration = 1.0
xdot = [0.02, 0.0, 0.0, 0.1]
"""


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_seed_is_shipped_and_loads():
    assert "seed" in robin_pin.scenario.shipped_scenarios()
    scenario = robin_pin.load_scenario("seed")
    assert scenario.pipe_radius == pytest.approx(0.203)
    assert len(scenario.obstacles) == 2
    assert scenario.duration == pytest.approx(15.0)


def test_a_scenario_written_in_the_documented_format_runs(tmp_path):
    scenario = robin_pin.load_scenario(write(tmp_path, MINIMAL))
    robot = scenario.load_robot()
    assert robot.model.nq == 13
    run = run_scenario(scenario, robot=robot)
    summary = summarize(run)
    assert run.q.shape == (201, 13)
    assert max(summary.task_error.values()) < 1e-6
    assert run.x[-1, 0] - run.x[0, 0] == pytest.approx(0.02, abs=1e-6)


def test_csv_holds_joints_coordinates_and_recomputable_clearances(tmp_path):
    scenario = robin_pin.load_scenario("seed")
    robot = scenario.load_robot()
    run = run_scenario(scenario, robot=robot)
    path = tmp_path / "trajectory.csv"
    write_csv(run, path)
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[:15] == ["time", *(f"joint_{i}" for i in range(1, 14)), "l"]
    assert len(rows) == len(run.times)
    ctrl = scenario.controller(robot)
    for row in rows[:: len(rows) // 7]:
        q = np.array([float(row[f"joint_{i}"]) for i in range(1, 14)])
        terms = ctrl.objective_terms(q)
        assert float(row["point_clearance"]) == pytest.approx(
            terms.point_clearance.min(), abs=1e-12
        )
        assert float(row["link_clearance"]) == pytest.approx(terms.link_clearance.min(), abs=1e-12)
        f = robin_pin.developed_view(robot.framePlacement(q, robot.model.getFrameId("ee")), 0.203)
        np.testing.assert_allclose([float(row[k]) for k in ("z", "h", "alpha")], f[1:4], atol=1e-12)


BAD_EDITS = {
    "missing key": (("pipe_radius = 0.25\n", ""), "robot: missing key 'pipe_radius'"),
    "unknown key": (("h_star", "hstar"), "controller: unknown key 'hstar'"),
    "wrong type": (("h_star = 0.07", 'h_star = "low"'), "controller.h_star must be float"),
    "bool for float": (("dt = 0.005", "dt = true"), "controller.dt must be float, got True"),
    "nan": (("radius = 0.04", "radius = nan"), r"obstacles\[0\].radius must be finite"),
    "negative radius": (("radius = 0.04", "radius = -0.04"), r"obstacles\[0\]: obstacle radius"),
    "obstacle key": (("l = 0.05\n", ""), r"obstacles\[0\]: missing key 'l'"),
    "zero duration": (("duration = 1.0", "duration = 0.0"), r"script\[0\].duration must be > 0"),
    "xdot size": (("[0.02, 0.0, 0.0, 0.1]", "[0.02, 0.0]"), "xdot has 2 values; this mode takes 4"),
    "unknown section": (("[[script]]", "[[scripts]]"), "unknown key 'scripts'"),
    "L1 inside pipe": (("L1 = 0.34", "L1 = 0.2"), "L1 = 0.2 m must exceed pipe_radius"),
    "unknown length": (("L1 = 0.34", "L8 = 0.34"), "robot: unknown key 'L8'"),
    "bad toml": (("[robot]", "[robot\n"), "not valid TOML"),
    "start size": (("[robot]", "[start]\nq = [0.0, 0.0]\n[robot]"), "start.q has 2 values"),
    "start outside": (
        ("[robot]", "[start]\nq = [9.0" + ", 0.0" * 12 + "]\n[robot]"),
        r"start.q\[0\] = 9.0 is outside the limits of joint_1",
    ),
}


@pytest.mark.parametrize(("edit", "match"), BAD_EDITS.values(), ids=BAD_EDITS.keys())
def test_malformed_scenarios_are_named(tmp_path, edit, match):
    path = write(tmp_path, MINIMAL.replace(*edit))
    with pytest.raises(robin_pin.RobinError, match=match):
        scenario = robin_pin.load_scenario(path)
        robot = scenario.load_robot()
        scenario.start_configuration(robot)


def test_missing_file_lists_the_shipped_scenarios(tmp_path):
    with pytest.raises(robin_pin.ScenarioError, match=r"not a file nor a shipped scenario.*seed"):
        robin_pin.load_scenario(tmp_path / "nope.toml")
