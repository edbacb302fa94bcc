"""The C++ seed step (benchmarks/seed_step, the measuring stick of issue 13) computes what the
numpy baseline benchmarks/matlab_style.py computes, step by step.

Skipped when the bench extra's build tools (nanobind, cmake) are missing; the module is built
once per session into a cache folder (benchmarks/seed_step/build.py, rebuilt only when its
sources change). Speed is never asserted here: ``benchmarks/bench.py`` measures it.
"""

from __future__ import annotations

import importlib.util
import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import random_configuration

import robin_pin
from robin_pin import Inlet
from robin_pin.scenario import load_scenario

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
TOLERANCE = 1e-12


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


builder = _load("seed_step_build", BENCHMARKS / "seed_step" / "build.py")
matlab_style = _load("matlab_style", BENCHMARKS / "matlab_style.py")

pytestmark = pytest.mark.skipif(
    bool(builder.missing_requirements()),
    reason=f"the bench extra is missing: {', '.join(builder.missing_requirements())}",
)


@pytest.fixture(scope="session")
def seed_step():
    """The compiled module, built once (or found up to date) for the session."""
    return builder.load()


@pytest.fixture(scope="session")
def seed():
    scenario = load_scenario("seed")
    return scenario, scenario.load_robot()


def pair(robot, params, radius, obstacles, cells, **options):
    """(numpy baseline, C++ stick) with the same robot, obstacles and options."""
    baseline = matlab_style.MatlabStyleJog(params, obstacles, cells=cells, **options)
    stick = builder.make(robot, radius, obstacles, **options)
    return baseline, stick


def obstacles_near(baseline, q, rng):
    """Two obstacles on an extremal point and on the middle of a link of q, one far away:
    the point and link terms (w1, w3) act as well as the heights (w2)."""
    frames, _ = baseline.forward(q)
    F = [baseline.developed_view(frames[k][0:3, 3])[0] for k in baseline.points]
    i = int(rng.integers(len(F) - 1))
    link = 0.5 * (F[i] + F[i + 1])
    return [
        Inlet(F[i + 1][0] + 0.01, F[i + 1][1] - 0.01, 0.03),
        Inlet(link[0] - 0.01, link[1] + 0.015, 0.03, weight=1.5),
        Inlet(-0.4, 1.2, 0.05, weight=2.0),
    ]


def active_terms(baseline, q):
    """(points, links) of q within reach of an obstacle, as the baseline's gradient tests."""
    frames, _ = baseline.forward(q)
    F = [baseline.developed_view(frames[k][0:3, 3])[0] for k in baseline.points]
    points = links = 0
    for l_j, z_j, r_j, _ in baseline.obstacles:
        reach2 = (r_j + baseline.margin) ** 2
        for f in F:
            dl = matlab_style.wrap(f[0] - l_j, baseline.R)
            points += dl * dl + (f[1] - z_j) ** 2 < reach2
        for a, b in itertools.pairwise(F):
            s = np.array([matlab_style.wrap(b[0] - a[0], baseline.R), b[1] - a[1]])
            d = np.array([matlab_style.wrap(a[0] - l_j, baseline.R), a[1] - z_j])
            k = -(d @ s) / (s @ s)
            links += 0.0 <= k <= 1.0 and np.sum((d + k * s) ** 2) < reach2
    return points, links


@pytest.mark.parametrize(("cells", "margin", "count"), [(3, 0.04, 60), (3, 0.0, 20), (6, 0.02, 20)])
def test_cpp_seed_step_equals_matlab_style_on_random_inputs(seed_step, cells, margin, count):
    rng = np.random.default_rng(1300 + cells)
    radius = 0.203
    robot = robin_pin.load("full", cells=cells, pipe_radius=radius)
    params = {**robin_pin.default_parameters(), "pipe_radius": radius}
    options = {"h_star": 0.08, "height_weights": 20.0, "obstacle_weights": 200.0}
    options |= {"margin": margin, "null_space_gain": float(rng.uniform(0.5, 1.5))}
    worst_q = worst_qdot = 0.0
    points = links = 0
    for _ in range(count):
        q = random_configuration(robot, rng, 0.5)
        obstacles = obstacles_near(matlab_style.MatlabStyleJog(params, cells=cells), q, rng)
        baseline, stick = pair(robot, params, radius, obstacles, cells, **options)
        assert stick.nq == baseline.n == robot.model.nq
        xdot = rng.normal(0.0, 0.03, 4)
        dt = float(rng.uniform(1e-3, 1e-2))
        q_next, qdot = stick.step(q, xdot, dt)
        worst_q = max(worst_q, np.abs(q_next - baseline.step(q, xdot, dt)).max())
        worst_qdot = max(worst_qdot, np.abs(qdot - baseline.qdot(q, xdot)).max())
        p, k = active_terms(baseline, q)
        points, links = points + p, links + k
    assert worst_q <= TOLERANCE, worst_q
    assert worst_qdot <= TOLERANCE, worst_qdot
    # the comparison covered the obstacle terms, not only the heights
    assert points > 0 and links > 0


def test_cpp_seed_step_follows_matlab_style_along_a_seed_run(seed_step, seed):
    scenario, robot = seed
    params = {**robin_pin.default_parameters(), **scenario.robot_parameters}
    keys = ("h_star", "height_weights", "obstacle_weights", "margin", "null_space_gain")
    options = {k: scenario.controller_options[k] for k in keys}
    baseline, stick = pair(robot, params, scenario.pipe_radius, scenario.obstacles, 3, **options)
    assert stick.frames == ["ee", "dh_4", "dh_6", "dh_8", "dh_10", "dh_13"]
    q = q_cpp = scenario.start_configuration(robot, scenario.controller(robot))
    worst_step = 0.0
    for segment in scenario.script:
        xdot = np.zeros(4)
        xdot[: len(segment.xdot)] = segment.xdot[:4]
        for _ in range(25):
            # step by step: the same q into both
            expected = baseline.step(q, xdot, scenario.dt)
            q_next, qdot = stick.step(q, xdot, scenario.dt)
            worst_step = max(worst_step, np.abs(q_next - expected).max())
            np.testing.assert_allclose(q_next, q + qdot * scenario.dt, rtol=0, atol=0)
            # and each on its own run
            q_cpp, _ = stick.step(q_cpp, xdot, scenario.dt)
            q = expected
    assert worst_step <= TOLERANCE, worst_step
    assert np.abs(q_cpp - q).max() <= TOLERANCE


def test_cpp_seed_step_times_itself(seed_step, seed):
    scenario, robot = seed
    stick = builder.make(robot, scenario.pipe_radius, scenario.obstacles)
    rng = np.random.default_rng(7)
    qs = np.array([random_configuration(robot, rng, 0.3) for _ in range(5)])
    xdots = rng.normal(0.0, 0.02, (5, 4))
    samples = stick.time_steps(qs, xdots, scenario.dt, 4, 3)
    assert len(samples) == 4 and all(0.0 < s < 0.1 for s in samples)
    with pytest.raises(ValueError):
        stick.time_steps(qs, xdots[:3], scenario.dt, 1)
    with pytest.raises(ValueError):
        stick.step(qs[0][:5], xdots[0], scenario.dt)
