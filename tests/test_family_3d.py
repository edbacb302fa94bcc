"""Generated scenarios (DN 150 to DN 800, 1 to 5 inlets, full turns, h jogged below the
surface, z jogs across inlets, random jogs, the three controllers), played by the project's
runner and replayed per control step by the independent 3D oracle (tests/replay3d.py):
no body in the main pipe (the probe: at most 2 mm, its contact), none in an inlet, no NaN,
no joint limit crossed, and a named reason wherever the JOG slowed or halted."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from replay3d import Replay
from scenario_family import scenario, write_toml

from robin_pin.bodies import ON_PIPE_LINKS
from robin_pin.runs import run_scenario
from robin_pin.safety_report import CONTACT_DEPTH
from robin_pin.scenario import parse_scenario

#: programs, pseudo-terminals, a browser or a long run: pytest -m integration
pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
#: The oracle samples surfaces about 1.4 mm apart: its distance can be that much too large.
SAMPLING = 0.0015
CASES = [
    ("full_turn", 150, "developed_view", 1),
    ("full_turn", 600, "developed_view", 2),
    ("h_down", 800, "developed_view", 3),
    ("h_down", 250, "developed_view", 4),
    ("z_across", 400, "developed_view", 5),
    ("z_across", 700, "developed_view", 6),
    ("random", 300, "developed_view", 7),
    ("random", 500, "conventional", 8),
    ("h_down", 400, "conventional", 9),
    ("random", 200, "alternative", 10),
]


def _shortened(raw: dict, seconds: float) -> dict:
    """The script cut to its first ``seconds`` of simulated time (CI budget)."""
    out, left = [], seconds
    for segment in raw["script"]:
        if left <= 0.0:
            break
        out.append({**segment, "duration": min(segment["duration"], left)})
        left -= segment["duration"]
    return {**raw, "script": out}


def check_run(sc, run) -> None:
    """The per-step 3D truth of a run against the oracle, and the run's own account."""
    assert np.all(np.isfinite(run.q))
    replay = Replay.for_scenario(sc)
    result = replay.clearances(run.q)
    lower, upper = replay.model.lowerPositionLimit, replay.model.upperPositionLimit
    assert np.all(run.q >= lower - 1e-9) and np.all(run.q <= upper + 1e-9)
    for obstacle in result.obstacles:
        probe_allowed = -CONTACT_DEPTH if obstacle == "pipe" else 0.0
        worst_probe = result.worst(obstacle, links=["ee"])
        assert worst_probe[3] >= probe_allowed, worst_probe
        others = [link for link in result.links if link != "ee"]
        worst = result.worst(obstacle, links=others)
        assert worst[3] >= 0.0, worst
    # the run's own per-step 3D clearances are conservative against the oracle: the arm and
    # holder (which also count self-collision) against all but the probe, the contact
    links = np.array(result.links)
    c = result.clearance
    pipe = result.obstacles.index("pipe")
    c = c.copy()
    c[:, np.isin(links, ON_PIPE_LINKS), pipe] = np.nan  # no joint moves them from the pipe
    truth = np.nanmin(np.where((links != "ee")[None, :, None], c, np.nan), axis=(1, 2))
    own = np.minimum(run.clearance[:, 0], run.clearance[:, 1])
    assert np.all(own <= truth + SAMPLING + 1e-9)
    if "ee" in result.links:
        contact = c[:, result.links.index("ee"), pipe]
        assert np.all(run.clearance[:, 3] <= contact + SAMPLING + 1e-9)
    # every slowed step names its reason
    for scale, reason in zip(run.safety_scale, run.safety_reason, strict=True):
        assert (scale < 1.0) == bool(reason)


@pytest.mark.parametrize(("kind", "dn", "mode", "seed"), CASES)
def test_generated_scenarios_stay_out_in_3d(kind, dn, mode, seed):
    raw = _shortened(scenario(kind, dn, mode=mode, seed=seed), 4.0 if kind != "full_turn" else 9.0)
    sc = parse_scenario(raw, raw["name"])
    run = run_scenario(sc)
    check_run(sc, run)
    if kind == "h_down" and mode == "developed_view":  # jogged 10 cm down: stopped, named
        assert any(r.startswith("ee - pipe") or " - pipe " in r for r in run.safety_reason)


def test_the_demo_script_writes_a_safe_trajectory(tmp_path):
    """The same truth through ``scripts/jog_demo.py --no-viewer --scenario FILE --out DIR``."""
    raw = _shortened(scenario("z_across", 600, seed=11), 3.0)
    path = write_toml(raw, tmp_path / "case.toml")
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "jog_demo.py"), "--no-viewer", "--scenario",
         str(path), "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    csvs = sorted(out.rglob("*.csv"))
    assert csvs, list(out.rglob("*"))
    header = csvs[0].read_text().splitlines()[0].split(",")
    assert {"clearance_arm", "clearance_holder", "clearance_probe", "clearance_contact"} <= set(
        header
    )
    data = np.genfromtxt(csvs[0], delimiter=",", skip_header=1, usecols=range(1 + 13))
    sc = parse_scenario(raw, raw["name"])
    replay = Replay.for_scenario(sc)
    result = replay.clearances(data[:, 1:])
    assert result.worst(links=[link for link in result.links if link != "ee"])[3] >= 0.0
