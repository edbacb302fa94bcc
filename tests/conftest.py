"""Session fixtures: models built locally from the xacro (no network), seeded generators."""

from __future__ import annotations

import numpy as np
import pytest

import robin_pin


@pytest.fixture(scope="session")
def full_robot():
    return robin_pin.load("full")


@pytest.fixture(scope="session")
def conventional_robot():
    return robin_pin.load("conventional")


@pytest.fixture(scope="session")
def alternative_robot():
    return robin_pin.load("alternative")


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
