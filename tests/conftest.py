"""Session fixtures: models built locally from the xacro (no network), seeded generators."""

from __future__ import annotations

import numpy as np
import pytest

import robin_pin
from robin_pin.weld import load_weld_scenario


@pytest.fixture(scope="session")
def full_robot():
    return robin_pin.load("full")


@pytest.fixture(scope="session")
def conventional_robot():
    return robin_pin.load("conventional")


@pytest.fixture(scope="session")
def alternative_robot():
    return robin_pin.load("alternative")


@pytest.fixture(scope="session")
def welds():
    """The shipped weld scenario (robin_pin/scenarios/welds.toml), loaded once."""
    return load_weld_scenario("welds")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_lengths(rng: np.random.Generator) -> dict[str, float]:
    """Random plausible link lengths [m] with L1 > pipe radius."""
    radius = rng.uniform(0.05, 0.4)
    p = {f"L{i}": float(rng.uniform(0.03, 0.4)) for i in range(2, 8)}
    p["pipe_radius"] = float(radius)
    p["L1"] = float(radius + rng.uniform(0.02, 0.2))
    return p


def random_configuration(robot, rng: np.random.Generator, fraction: float = 1.0) -> np.ndarray:
    """A configuration drawn uniformly within ``fraction`` of the joint limits."""
    lower = robot.model.lowerPositionLimit
    upper = robot.model.upperPositionLimit
    middle = 0.5 * (lower + upper)
    return middle + fraction * (rng.uniform(lower, upper) - middle)


@pytest.fixture(scope="session")
def mounted_alternative():
    """The alternative part mounted where the full robot's arm holds it at home (its base
    at dh_7, lifted 3 cm away from the pipe axis), so that its home is outside the pipe for
    the 3D safety layer."""
    import pinocchio as pin

    full = robin_pin.load("full")
    data = full.model.createData()
    pin.framesForwardKinematics(full.model, data, full.q0)
    base = pin.SE3(data.oMf[full.model.getFrameId("dh_7")])
    radial = np.array([base.translation[0], base.translation[1], 0.0])
    base.translation = base.translation + 0.03 * radial / np.linalg.norm(radial)
    return robin_pin.load("alternative", base=base)
