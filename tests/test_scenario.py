"""Scenario files: the documented format, checked keys, and runs written to CSV."""

from __future__ import annotations

import csv
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import robin_pin
from robin_pin.runs import run_scenario, summarize, write_csv
from robin_pin.weld import load_weld_scenario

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
    "negative radius": (("radius = 0.04", "radius = -0.04"), r"obstacles\[0\]: inlet radius"),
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


# -- the documents' examples (issue 12) ------------------------------------------------------

DOCS = Path(__file__).resolve().parents[1] / "docs"
#: The marker of a TOML block that is part of a file, not a whole file: an HTML comment on
#: the line before its fence (not shown when the Markdown is rendered).
FRAGMENT = "<!-- fragment"


def toml_blocks(name: str) -> list[tuple[str, str, bool]]:
    """(id, text, fragment) of every ```toml block of docs/<name>."""
    lines = (DOCS / name).read_text().splitlines()
    out, block, fragment = [], None, False
    for n, line in enumerate(lines):
        if block is None and line.strip() == "```toml":
            block, fragment = [], n > 0 and lines[n - 1].strip().startswith(FRAGMENT)
            start = n + 1
        elif block is not None and line.strip() == "```":
            out.append((f"{name}:{start}", "\n".join(block) + "\n", fragment))
            block = None
        elif block is not None:
            block.append(line)
    assert block is None, f"{name}: a ```toml block is not closed"
    return out


BLOCKS = [b for name in ("scenario-format.md", "weld-format.md") for b in toml_blocks(name)]


@pytest.mark.parametrize(("where", "text", "fragment"), BLOCKS, ids=[b[0] for b in BLOCKS])
def test_every_toml_example_of_the_docs_loads(tmp_path, where, text, fragment):
    """Each ```toml block of docs/scenario-format.md and docs/weld-format.md, copied
    verbatim into a file, loads (a weld file with load_weld_scenario), unless it is marked
    as a fragment of a file; a fragment is TOML all the same."""
    tables = tomllib.loads(text)
    if fragment:
        return
    path = write(tmp_path, text, "example.toml")
    if "welds" in tables:
        loaded = load_weld_scenario(path)
        assert loaded.welds and loaded.scenario.steps >= 1
    else:
        scenario = robin_pin.load_scenario(path)
        assert scenario.steps >= 1


def test_the_docs_have_toml_examples_and_mark_their_fragments():
    assert len([b for b in BLOCKS if not b[2]]) >= 3  # the reference, the alternative, welds
    assert len([b for b in BLOCKS if b[2]]) >= 2  # [robot] base, [[scene]]


def test_a_script_longer_than_max_steps_is_refused_naming_its_duration_and_dt(tmp_path):
    from robin_pin.scenario import MAX_STEPS

    dt = 0.004
    longest = MINIMAL.replace("dt = 0.005", f"dt = {dt}").replace(
        "duration = 1.0", f"duration = {MAX_STEPS * dt!r}"
    )
    assert robin_pin.load_scenario(write(tmp_path, longest)).steps == MAX_STEPS
    too_long = longest.replace(f"duration = {MAX_STEPS * dt!r}", "duration = 2000.0")
    with pytest.raises(robin_pin.ScenarioError) as raised:
        robin_pin.load_scenario(write(tmp_path, too_long))
    message = str(raised.value)
    assert "script duration 2000.0 s is 5e+05 steps of controller.dt = 0.004 s" in message
    assert f"at most {MAX_STEPS} steps ({MAX_STEPS * dt:g} s at this dt)" in message
    assert MAX_STEPS <= 500_000  # about 2.3 kB a step: a run stays under about 1 GB
