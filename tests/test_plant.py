"""The plant model (robin_pin.plant): Pipe and Inlet ranges over seeded generated values,
both envelopes, and the deprecated inlet names."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

import robin_pin
from robin_pin import checks, clearance, objective
from robin_pin.plant import ENVELOPES, PIPE_LENGTH, CircularObstacle, Inlet, InletObstacle, Pipe

INLET_RANGES = {
    "l": checks.POSITION,
    "z": checks.POSITION,
    "radius": checks.LENGTH,
    "weight": checks.GAIN,
    "height": checks.LENGTH,
}
PIPE_RANGES = {"radius": checks.LENGTH, "length": PIPE_LENGTH}


def inside(rng: np.random.Generator, within: checks.Range) -> float:
    """A value in ``within``: an end, or log-uniform within it (uniform across 0)."""
    pick = rng.integers(3)
    if pick < 2:
        return float((within.lower, within.upper)[pick])
    if within.lower > 0:
        return float(np.exp(rng.uniform(np.log(within.lower), np.log(within.upper))))
    return float(rng.uniform(within.lower, within.upper))


def outside(rng: np.random.Generator, within: checks.Range) -> float:
    """A value just or far beyond either end of ``within``."""
    scale = float(10.0 ** rng.uniform(-6, 3))
    if rng.integers(2):
        return within.upper * (1 + scale) + scale
    return within.lower - scale * max(abs(within.lower), 1.0)


@pytest.mark.parametrize("envelope", ENVELOPES)
def test_inlet_takes_every_value_in_its_ranges(rng, envelope):
    for _ in range(200):
        values = {name: inside(rng, within) for name, within in INLET_RANGES.items()}
        inlet = Inlet(
            values["l"],
            values["z"],
            values["radius"],
            weight=values["weight"],
            height=values["height"],
            envelope=envelope,
        )
        assert dataclasses.asdict(inlet) == {**values, "envelope": envelope}
        assert all(type(getattr(inlet, name)) is float for name in INLET_RANGES)


@pytest.mark.parametrize("envelope", ENVELOPES)
@pytest.mark.parametrize("name", INLET_RANGES)
def test_inlet_refuses_a_value_out_of_range_naming_it(rng, envelope, name):
    within = INLET_RANGES[name]
    for _ in range(20):
        values = {key: inside(rng, r) for key, r in INLET_RANGES.items()}
        values[name] = outside(rng, within)
        message = f"inlet {name} = {values[name]!r} is outside its range {within}"
        with pytest.raises(robin_pin.ParameterError, match=re.escape(message)):
            Inlet(**values, envelope=envelope)


@pytest.mark.parametrize("value", [math.nan, math.inf, "0.1", None, True, np.array([0.1])])
@pytest.mark.parametrize("name", INLET_RANGES)
def test_inlet_refuses_what_is_not_a_finite_number(name, value):
    values: dict[str, object] = {"l": 0.0, "z": 0.0, "radius": 0.05, name: value}
    with pytest.raises(robin_pin.ParameterError, match=rf"^inlet {name} must be"):
        Inlet(**values)  # type: ignore[arg-type]


@pytest.mark.parametrize("envelope", ["inlet", "Circle", "", None, 1])
def test_inlet_refuses_an_unknown_envelope(envelope):
    with pytest.raises(robin_pin.ParameterError, match=r"envelope .* is not one of circle, exact"):
        Inlet(0.0, 0.0, 0.05, envelope=envelope)


def test_inlet_defaults_and_keywords():
    inlet = Inlet(0.1, 0.2, 0.05)
    assert (inlet.weight, inlet.height, inlet.envelope) == (1.0, 0.5, "circle")
    with pytest.raises(TypeError):
        Inlet(0.1, 0.2, 0.05, 2.0)  # type: ignore[misc]  # weight, height, envelope: keywords
    with pytest.raises(dataclasses.FrozenInstanceError):
        inlet.radius = 0.1  # type: ignore[misc]


def test_pipe_takes_its_ranges_and_refuses_beyond_them(rng):
    for _ in range(200):
        values = {name: inside(rng, within) for name, within in PIPE_RANGES.items()}
        assert dataclasses.asdict(Pipe(**values)) == values
    for name, within in PIPE_RANGES.items():
        for _ in range(20):
            values = {key: inside(rng, r) for key, r in PIPE_RANGES.items()}
            values[name] = outside(rng, within)
            message = f"pipe {name} = {values[name]!r} is outside its range {within}"
            with pytest.raises(robin_pin.ParameterError, match=re.escape(message)):
                Pipe(**values)
    assert Pipe(0.203).length == 20.0


def test_environment_holds_its_pipe_and_inlets():
    inlets = [Inlet(0.1, 0.6, 0.05), Inlet(-0.2, 0.3, 0.04, height=0.3, envelope="exact")]
    environment = clearance.Environment(0.203, inlets, pipe_length=3.0)
    assert environment.pipe == Pipe(0.203, 3.0)
    assert (environment.pipe_radius, environment.pipe_length) == (0.203, 3.0)
    assert environment.inlets == tuple(inlets)
    taller = clearance.Environment(0.203, inlets, inlet_height=0.8).inlets
    assert taller == tuple(dataclasses.replace(o, height=0.8) for o in inlets)


@pytest.mark.parametrize(
    ("old", "envelope"), [(CircularObstacle, "circle"), (InletObstacle, "exact")]
)
def test_the_deprecated_names_warn_and_build_the_same_inlet(old, envelope):
    with pytest.warns(DeprecationWarning, match=f"{old.__name__} is deprecated"):
        built = old(0.1, 0.6, 0.05, 2.0, 0.3)  # the old positional order: weight, height
    assert type(built) is Inlet
    assert built == Inlet(0.1, 0.6, 0.05, weight=2.0, height=0.3, envelope=envelope)
    with pytest.warns(DeprecationWarning):
        assert old(l=0.1, z=0.6, radius=0.05) == Inlet(0.1, 0.6, 0.05, envelope=envelope)
    assert robin_pin.CircularObstacle is objective.CircularObstacle is CircularObstacle
    assert robin_pin.InletObstacle is objective.InletObstacle is InletObstacle
    assert clearance.Inlet is robin_pin.Inlet is Inlet
    assert robin_pin.Pipe is Pipe


def test_isinstance_with_the_deprecated_names_as_before():
    """An InletObstacle was a CircularObstacle: every inlet is a CircularObstacle, the exact
    ones are InletObstacles."""
    circle, exact = Inlet(0.0, 0.0, 0.05), Inlet(0.0, 0.0, 0.05, envelope="exact")
    assert isinstance(circle, CircularObstacle) and isinstance(exact, CircularObstacle)
    assert isinstance(exact, InletObstacle) and not isinstance(circle, InletObstacle)
    assert not isinstance((0.0, 0.0, 0.05), CircularObstacle)


def test_from_obstacle_is_deprecated():
    inlet = Inlet(0.1, 0.6, 0.05, envelope="exact")
    with pytest.warns(DeprecationWarning, match="from_obstacle is deprecated"):
        assert clearance.Inlet.from_obstacle(inlet) is inlet
    with pytest.warns(DeprecationWarning):
        assert Inlet.from_obstacle(inlet, 0.9) == dataclasses.replace(inlet, height=0.9)
