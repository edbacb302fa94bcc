"""The benchmark baseline computes what the controller computes; the benchmark command runs.

Speed is never asserted here: ``benchmarks/bench.py`` measures it.
"""

from __future__ import annotations

import importlib.util
import inspect
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import random_configuration

import robin_pin
from robin_pin import REPORT_COORDINATES, Inlet, JogController
from robin_pin.tasks import DevelopedViewTask

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
RADIUS = 0.203
OPTIONS = {"height_weights": 20.0, "obstacle_weights": 200.0}


def _matlab_style():
    spec = importlib.util.spec_from_file_location("matlab_style", BENCHMARKS / "matlab_style.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def eq11_options(nv: int) -> dict:
    """Controller options that leave the step as eq. (11) alone: the report's task (l, z, h,
    alpha of ``ee``, no tilt), the plain least-norm inverse (every joint weighs 1), no 3D
    safety layer, no error feedback and, where the controller has them, no Newton corrector
    after the step and no link-height term w4 in w (the baseline has none of these)."""
    options = {
        "tasks": [DevelopedViewTask("ee", RADIUS, REPORT_COORDINATES)],
        "joint_weights": [1.0] * nv,
        "safety": None,
        "feedback_gain": 0.0,
    }
    parameters = inspect.signature(JogController).parameters
    if "corrector" in parameters:
        options["corrector"] = False
    if "link_heights" in parameters:  # the w4 term of the links' heights: not the report's w
        options["link_heights"] = False
    return options


def obstacles_on_the_arm(robot, q):
    """One obstacle on extremal point 2, one on the middle of link 3-4, one far away."""
    points = JogController(robot, RADIUS).objective_terms(q).points
    link = 0.5 * (points[2] + points[3])
    return [
        Inlet(points[1, 0] + 0.01, points[1, 1] - 0.01, 0.03),
        Inlet(link[0] - 0.01, link[1] + 0.015, 0.03),
        Inlet(-0.4, 1.2, 0.05, weight=2.0),
    ]


@pytest.mark.parametrize(("cells", "margin"), [(3, 0.02), (3, 0.0), (6, 0.02)])
def test_matlab_style_baseline_gives_the_controller_qdot(cells, margin, rng):
    # velocity limits far away and a tiny dt: no damping or limit acts, so the controller's
    # qdot is eq. (11) exactly, as the baseline computes it
    fast = {f"{part}_velocity": 100.0 for part in ("rail", "arm", "cell")}
    robot = robin_pin.load("full", cells=cells, pipe_radius=RADIUS, **fast)
    params = {**robin_pin.default_parameters(), "pipe_radius": RADIUS}
    matlab_style = _matlab_style()
    checked = active_points = active_links = 0
    while checked < 5:
        q = random_configuration(robot, rng, 0.4)
        try:
            obstacles = obstacles_on_the_arm(robot, q)
        except robin_pin.SingularityError:
            continue
        options = {"null_space_gain": 0.7, "margin": margin, **OPTIONS}
        controller = JogController(
            robot, RADIUS, obstacles, 0.08, **options, **eq11_options(robot.model.nv)
        )
        baseline = matlab_style.MatlabStyleJog(params, obstacles, 0.08, cells=cells, **options)
        xdot = rng.normal(0.0, 0.02, 4)
        step = controller.step(q, xdot, 1e-5)
        assert step.damping == 0.0 and step.limited_joints == ()
        assert step.velocity_scale == 1.0 and step.null_space_scale == 1.0
        np.testing.assert_allclose(baseline.qdot(q, xdot), step.qdot, rtol=0, atol=1e-9)
        np.testing.assert_allclose(baseline.step(q, xdot, 1e-5), step.q, rtol=0, atol=1e-12)
        terms = controller.objective_terms(q)
        active_points += int(np.count_nonzero(terms.w1))
        active_links += int(np.count_nonzero(terms.w3))
        checked += 1
    # the comparison covered the obstacle terms, not only the heights
    assert active_points > 0 and active_links > 0


def test_bench_quick_runs_the_step_cases_and_writes_json(tmp_path):
    out = tmp_path / "results.json"
    command = [sys.executable, str(BENCHMARKS / "bench.py"), "--quick", "--only", "step"]
    command += ["--budget", "0.05", "--json", str(out)]
    done = subprocess.run(
        command,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "step" in done.stdout and "median us" in done.stdout
    results = json.loads(out.read_text())
    # the group "step": the step, and the same step without the 3D safety layer
    assert list(results["cases"]) == ["step", "step.no3d"]
    for case in results["cases"].values():
        assert case["nq"] == 13 and case["obstacles"] == 2 and case["samples"] >= 10
        assert np.isfinite(case["median_us"])
    assert results["machine"]["numpy"] == np.__version__
