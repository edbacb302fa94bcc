"""The 3D clearance guard of the JOG (robin_pin.clearance.ClearanceGuard): slow from `slow`,
halt before contact at `stop`, never hold back a motion away; checked against the exact
clearance recomputed by an independent ClearanceModel."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import robin_pin
from robin_pin.clearance import (
    APPROACH_TOLERANCE,
    DEFAULT_EXCLUDE,
    DEFAULT_SLOW,
    DEFAULT_STOP,
    GUARD_EXCLUDE,
    PIPE,
    ClearanceGuard,
    ClearanceModel,
    Environment,
)
from robin_pin.jog import GuardReport
from robin_pin.programs import jog as demo

ROOT = Path(__file__).resolve().parents[1]
#: Slack [m] on the clearance kept: coal's accuracy (a few micrometres) plus the
#: second-order error of a scaled step (the guard judges the full step's end).
TOLERANCE = 1e-5
SPEED = 0.03  # [m/s] of the probe towards the inlet


@pytest.fixture(scope="module")
def seed():
    scenario = robin_pin.load_scenario("seed")
    return scenario, scenario.load_robot()


@pytest.fixture(scope="module")
def truth(seed):
    """An independent ClearanceModel (own data, no cache) of the seed plant."""
    scenario, robot = seed
    return ClearanceModel(robot, Environment.from_scenario(scenario))


@pytest.fixture(scope="module")
def guard_truth(seed):
    """An independent ClearanceModel of the pairs a scenario's guard watches by default:
    the probe and its holder against the main pipe are left to the JOG's safety layer."""
    scenario, robot = seed
    return ClearanceModel(robot, Environment.from_scenario(scenario), exclude=GUARD_EXCLUDE)


def probe_guard(scenario, robot, *args, **options) -> ClearanceGuard:
    """A guard of the seed plant that watches the probe against the main pipe too."""
    return ClearanceGuard.for_scenario(scenario, robot, *args, exclude=DEFAULT_EXCLUDE, **options)


def toward_inlet(scenario, robot, index: int = 1) -> tuple[np.ndarray, int]:
    """A JOG command driving the probe from the start pose straight at the axis of inlet
    ``index`` in the developed view (l, z), and the number of steps to get there."""
    controller = scenario.controller(robot)
    x0 = controller.task_coordinates(scenario.start_configuration(robot))
    inlet = scenario.obstacles[index]
    way = np.array([inlet.l - x0[0], inlet.z - x0[1]])
    distance = float(np.linalg.norm(way))
    direction = way / distance
    return np.array([*(SPEED * direction), 0.0, 0.0]), round(distance / SPEED / scenario.dt)


def guarded_only(scenario, robot, **options):
    """The seed controller without its 3D safety layer: the guard under test is the only
    protection (the layer would hold the probe off the inlet before the guard acts)."""
    return scenario.controller(robot, safety=None, **options)


def jog(controller, q, xdot, steps, dt):
    """Configurations (steps + 1, n) and the JogSteps of holding ``xdot`` from ``q``."""
    qs, out = [q], []
    for _ in range(steps):
        step = controller.step(q, xdot, dt)
        q = step.q
        qs.append(q)
        out.append(step)
    return np.array(qs), out


@pytest.fixture(scope="module")
def into_inlet(seed):
    """The probe jogged at inlet_1 with the guard: (guard, command, configurations, steps)."""
    scenario, robot = seed
    xdot, steps = toward_inlet(scenario, robot)
    guard = ClearanceGuard.for_scenario(scenario, robot)
    controller = guarded_only(scenario, robot, guard=guard)
    qs, result = jog(controller, scenario.start_configuration(robot), xdot, steps, scenario.dt)
    return guard, controller, xdot, qs, result


# --------------------------------------------------------------------------- seed, in 3D


def test_without_a_guard_the_probe_enters_inlet_1(seed, truth):
    scenario, robot = seed
    xdot, steps = toward_inlet(scenario, robot)
    start = scenario.start_configuration(robot)
    qs, _ = jog(guarded_only(scenario, robot), start, xdot, steps, scenario.dt)
    end = truth.distances(qs[-1])
    assert end.per_obstacle["inlet_1"] < -0.02  # centimetres deep into the branch
    # the controller's own 3D safety layer (on by default) keeps it out
    qs, _ = jog(scenario.controller(robot), start, xdot, steps, scenario.dt)
    assert truth.distances(qs[-1]).per_obstacle["inlet_1"] > 0.0


def test_guard_keeps_the_exact_clearance_above_stop(into_inlet, truth):
    guard, _, _, qs, _ = into_inlet
    trace = truth.along(qs)
    assert trace.distance.min() >= guard.stop - TOLERANCE
    assert trace.inlet_distance.min() < guard.stop + 1e-3  # it got there: 2-3 mm left
    assert trace.distance[0] == pytest.approx(truth.distance(qs[0]), abs=1e-6)


def test_guard_slows_then_halts_and_names_the_closest_pair(into_inlet, truth):
    guard, _, _, qs, steps = into_inlet
    reports = [step.guard for step in steps]
    assert all(isinstance(r, GuardReport) for r in reports)
    slowed = [step for step in steps if step.guarded]
    assert slowed and guard.slowed == len(slowed) and guard.steps == len(steps)
    # the scale falls as the probe closes in: at the end it barely moves
    assert steps[-1].guard.scale < 0.01
    assert np.abs(qs[-1] - qs[-2]).max() < 0.01 * np.abs(qs[1] - qs[0]).max()
    assert steps[-1].guard.closest == "ee - inlet_1"
    end = truth.distances(qs[-1])
    assert (end.link, end.obstacle) == ("ee", "inlet_1")
    # the report's clearance is the one at the planned (unscaled) next configuration: just
    # below where the arm went
    assert 0.0 < end.distance - steps[-1].guard.clearance < 1e-3
    # slowing for the inlet starts as the probe comes within `slow` of it (the probe is
    # closer to the main pipe all along: judged pair by pair, not by the smallest clearance)
    first = next(
        i for i, step in enumerate(steps) if step.guarded and step.guard.closest == "ee - inlet_1"
    )
    inlet = truth.distances(qs[first]).per_obstacle["inlet_1"]
    assert DEFAULT_SLOW - 1e-3 < steps[first].guard.clearance < DEFAULT_SLOW < inlet
    assert steps[first].guard.scale > 0.9
    assert truth.distances(qs[first]).distance < 0.01  # the probe to the pipe
    assert all(not step.guarded or step.guard.closest == "ee - inlet_1" for step in steps)


def inlets_only(scenario, robot, truth) -> ClearanceModel:
    """The seed plant without the main pipe (every link excluded from it)."""
    exclude = [(link, PIPE) for link in truth.links]
    return ClearanceModel(robot, Environment.from_scenario(scenario), exclude=exclude)


def test_motion_away_is_free_after_the_guard_held_the_arm(into_inlet, truth, seed):
    scenario, robot = seed
    _, _, xdot, qs, _ = into_inlet
    # against the inlets alone, backing off is entirely free
    controller = guarded_only(
        scenario, robot, guard=ClearanceGuard(inlets_only(scenario, robot, truth))
    )
    back, steps = jog(controller, qs[-1], -xdot, 40, scenario.dt)
    assert all(step.guard.scale == 1.0 for step in steps)
    inlet = [truth.distances(q).per_obstacle["inlet_1"] for q in back]
    assert np.all(np.diff(inlet) > 0.0)
    assert inlet[-1] - inlet[0] > 0.5 * 40 * SPEED * scenario.dt
    # against the whole plant, the probe against the main pipe included (3-4 mm off it, kept
    # level as h is held): only that pair may slow the motion, inlet_1 (the pair it leaves)
    # never does, nothing halts it
    controller = guarded_only(scenario, robot, guard=probe_guard(scenario, robot))
    back, steps = jog(controller, qs[-1], -xdot, 40, scenario.dt)
    assert all(step.guard.scale > 0.3 for step in steps)
    assert all(step.guard.closest == "ee - pipe" for step in steps if step.guarded)
    inlet = [truth.distances(q).per_obstacle["inlet_1"] for q in back]
    assert np.all(np.diff(inlet) > 0.0)


def test_a_halted_arm_stays_put_and_can_always_move_away(into_inlet, truth, seed):
    scenario, robot = seed
    _, _, xdot, qs, _ = into_inlet
    q = qs[-1]
    here = truth.distances(q).per_obstacle["inlet_1"]
    # a guard whose halt distance (3 mm) is beyond the probe's clearance to inlet_1 (2 mm):
    # no approach at all; and short of its clearance to the pipe (3.5 mm: the round probe's
    # underside is 0.2 L7 below z_e), which the motion away keeps level
    stop = 0.003
    assert here < stop < truth.distances(q).per_obstacle[PIPE]
    guard = ClearanceGuard(ClearanceModel(robot, Environment.from_scenario(scenario)), 0.02, stop)
    controller = guarded_only(scenario, robot, guard=guard)
    for _ in range(3):
        step = controller.step(q, xdot, scenario.dt)
        assert step.guarded and step.guard.scale == 0.0
        assert step.guard.closest == "ee - inlet_1"
        np.testing.assert_array_equal(step.q, q)
        np.testing.assert_array_equal(step.qdot, 0.0)
    assert guard.halted == 3
    away, steps = jog(controller, q, -xdot, 10, scenario.dt)
    assert all(s.guard.scale > 0.0 for s in steps)
    assert truth.distances(away[-1]).per_obstacle["inlet_1"] > here + 1e-4
    # the same with the inlets alone: scale 1
    guard = ClearanceGuard(inlets_only(scenario, robot, truth), 0.02, stop)
    controller = guarded_only(scenario, robot, guard=guard)
    assert controller.step(q, xdot, scenario.dt).guard.scale == 0.0
    _, steps = jog(controller, q, -xdot, 10, scenario.dt)
    assert all(s.guard.scale == 1.0 for s in steps)


def test_guard_on_the_seed_script(seed, truth, guard_truth):
    """Whatever the seed's script does now, the guarded run keeps `stop` in 3D for the pairs
    the guard watches, and nothing of the robot goes into anything (the probe against the
    pipe is the safety layer's: its face touches at most)."""
    scenario, robot = seed
    guard = ClearanceGuard.for_scenario(scenario, robot)
    run_q = [scenario.start_configuration(robot)]
    controller = scenario.controller(robot, guard=guard)
    for segment in scenario.script:
        for _ in range(round(segment.duration / scenario.dt)):
            run_q.append(controller.step(run_q[-1], segment.xdot, scenario.dt).q)
    assert truth.along(np.array(run_q)).distance.min() >= -TOLERANCE
    trace = guard_truth.along(np.array(run_q))
    assert trace.distance.min() >= min(guard.stop, trace.distance[0]) - TOLERANCE
    summary = guard.summary(np.array(run_q))
    assert f"{trace.distance.min():+.4f} m" in summary and f"of {len(run_q) - 1} steps" in summary


# --------------------------------------------------------------------------- the law


def test_scale_is_one_far_away(seed, truth):
    scenario, robot = seed
    # without the pipe: the inlets are 10 cm and more from the arm at home
    guard = ClearanceGuard(inlets_only(scenario, robot, truth))
    xdot, _ = toward_inlet(scenario, robot)
    controller = scenario.controller(robot, guard=guard)
    _, steps = jog(controller, scenario.start_configuration(robot), xdot, 20, scenario.dt)
    assert all(s.guard.scale == 1.0 and not s.guarded for s in steps)
    assert all(s.guard.clearance > DEFAULT_SLOW for s in steps)
    assert all(s.guard.closest.endswith(("inlet_0", "inlet_1")) for s in steps)


def test_scale_law(truth):
    guard = ClearanceGuard(truth, 0.02, 0.002)
    # approaching: linear from slow to stop, 0 at and below stop
    assert guard.scale(0.03, 0.0201) == 1.0
    assert guard.scale(0.0115, 0.011) == pytest.approx(0.5)
    assert guard.scale(0.003, 0.002) == 0.0
    assert guard.scale(0.001, -0.01) == 0.0
    assert guard.scale(0.0, -math.inf) == 0.0
    # coal's jitter: above stop an approach within the tolerance is free, at stop it halts
    tolerance = guard.approach_tolerance
    assert tolerance == APPROACH_TOLERANCE
    assert guard.scale(0.011 + 0.5 * tolerance, 0.011) == 1.0
    assert guard.scale(0.011 + 2.0 * tolerance, 0.011) == pytest.approx(0.5)
    assert guard.scale(0.002 + 0.5 * tolerance, 0.002) == 0.0
    strict = ClearanceGuard(truth, 0.02, 0.002, approach_tolerance=0.0)
    assert strict.scale(0.011 + 1e-12, 0.011) == pytest.approx(0.5)
    # per pair, the step gets the smallest: a pair receding at 1 mm does not free a pair
    # approaching at 1.1 cm
    scales = guard.scales([0.001, 0.0115], [0.0011, 0.011])
    np.testing.assert_allclose(scales, [1.0, 0.5])
    # moving away or level: always free, even in contact
    for d0, d1 in ((0.001, 0.0011), (-0.01, -0.005), (0.005, 0.005), (-math.inf, -math.inf)):
        assert guard.scale(d0, d1) == 1.0
    # monotone in the distance, for any approach per step
    d = np.linspace(-0.01, 0.04, 2001)
    for approach in (1e-7, 1e-4, 1e-2):
        scales = np.array([guard.scale(x + approach, x) for x in d])
        assert np.all(np.diff(scales) >= 0.0)
        assert scales[0] == 0.0 and scales[-1] == 1.0
        assert np.all((scales >= 0.0) & (scales <= 1.0))


def test_one_coal_query_per_unscaled_step(seed, monkeypatch):
    scenario, robot = seed
    guard = ClearanceGuard.for_scenario(scenario, robot)
    calls = []
    distances = guard.model.pair_distances
    monkeypatch.setattr(guard.model, "pair_distances", lambda q: calls.append(1) or distances(q))
    q = scenario.start_configuration(robot)
    controller = scenario.controller(robot, guard=guard)
    xdot = np.array([0.0, 0.0, 0.01, 0.0])  # lifting the probe: away from the pipe
    _, steps = jog(controller, q, xdot, 10, scenario.dt)
    assert not any(s.guarded for s in steps)
    assert len(calls) == 11  # the start once, then one per step
    guard.reset()
    assert guard.steps == 0 and guard.min_clearance == math.inf


def test_report_matches_the_exact_clearance(seed, truth, guard_truth):
    scenario, robot = seed
    for guard, exact_model in (
        (ClearanceGuard.for_scenario(scenario, robot), guard_truth),
        (probe_guard(scenario, robot), truth),
    ):
        q = scenario.start_configuration(robot)
        q_next = q + 1e-3
        report = guard.check(q, q_next)
        exact = exact_model.distances(q_next)
        assert report.clearance == pytest.approx(exact.distance, abs=1e-6)
        assert report.closest == f"{exact.link} - {exact.obstacle}"
        assert guard.min_clearance == pytest.approx(exact_model.distance(q), abs=1e-6)


@pytest.mark.parametrize(
    ("slow", "stop", "match"),
    [
        (0.002, 0.002, "greater than stop"),
        (0.001, 0.002, "greater than stop"),
        (0.02, -0.001, "stop = -0.001 is outside its range"),
        (math.nan, 0.0, "slow must be finite"),
        (math.inf, 0.0, "slow must be finite"),
        (0.02, math.nan, "stop must be finite"),
        (True, 0.0, "slow must be a real number"),
        ("0.02", 0.0, "slow must be a real number"),
        (0.02, None, "stop must be a real number"),
    ],
)
def test_bad_parameters(truth, slow, stop, match):
    with pytest.raises(robin_pin.ParameterError, match=match):
        ClearanceGuard(truth, slow, stop)


@pytest.mark.parametrize("value", [-1e-6, math.nan, math.inf, "0", True])
def test_bad_approach_tolerance(truth, value):
    with pytest.raises(robin_pin.ParameterError, match="approach_tolerance"):
        ClearanceGuard(truth, approach_tolerance=value)


def test_bad_model_and_defaults(seed, truth):
    scenario, robot = seed
    with pytest.raises(robin_pin.ParameterError, match="ClearanceModel"):
        ClearanceGuard(robot)
    guard = ClearanceGuard(truth)
    assert (guard.slow, guard.stop) == (DEFAULT_SLOW, DEFAULT_STOP) == (0.02, 0.002)
    custom = ClearanceGuard.for_scenario(
        scenario, robot, slow=0.05, stop=0.0, exclude=["ee"], inlet_height=0.2
    )
    assert (custom.slow, custom.stop) == (0.05, 0.0)
    assert ("ee", "inlet_1") in custom.model.excluded
    assert custom.model.environment.inlets[0].height == 0.2
    with pytest.raises(robin_pin.ParameterError, match="slow"):
        ClearanceGuard.for_scenario(scenario, robot, slow=0.001)


# --------------------------------------------------------------------------- the demo


def test_demo_guard_flag(tmp_path, capsys, seed, guard_truth):
    scenario = (ROOT / "robin_pin" / "scenarios" / "seed.toml").read_text()
    short = scenario.split("[[script]]")[0] + (
        "[[script]]\nduration = 0.4\nxdot = [0.0, 0.0, -0.01, 0.0]\n"  # the probe down
    )
    (tmp_path / "short.toml").write_text(short)
    argv = ["--script", "--no-viewer", "--scenario", str(tmp_path / "short.toml")]
    assert demo.main([*argv, "--guard", "0.02"]) == 0
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if "3D guard (slow 0.02 m, stop 0.002 m)" in line]
    assert len(lines) == 2  # null-space on and off
    # the probe going down to the pipe is the safety layer's business, not the guard's: it
    # slows nothing, and reports the smallest clearance of the pairs it watches along the run
    assert "(ee - pipe)" not in lines[0] and "0 of 100 steps slowed" in lines[0]
    from robin_pin.keyboard import ScriptPlayer

    run = ScriptPlayer(robin_pin.load_scenario(tmp_path / "short.toml"), seed[1]).play()
    trace = guard_truth.along(run.q)
    k = int(np.argmin(trace.distance))
    smallest = f"{trace.distance[k]:+.4f} m ({trace.link[k]} - {trace.obstacle[k]})"
    assert smallest in lines[0], (smallest, lines[0])
    assert demo.main(argv) == 0
    assert "3D guard" not in capsys.readouterr().out
    for value in ("0.001", "abc", "nan", "0.002"):
        with pytest.raises(SystemExit) as exit_info:
            demo.main([*argv, "--guard", value])
        assert exit_info.value.code == 2
        assert repr(value) in capsys.readouterr().err


def test_status_line_shows_the_guard(seed):
    from robin_pin.keyboard import JogSession, Keyboard, parse_status

    scenario, robot = seed
    session = JogSession(scenario, robot, guard=probe_guard(scenario, robot))
    for _ in range(3):
        session.step(np.array([0.0, 0.0, -0.01, 0.0]))  # the probe down, towards the pipe
    status = session.status(Keyboard(), 0.0)
    fields = parse_status(status.line())
    assert fields["closest"] == "ee-pipe" and "guard" in fields["lim"]
    assert fields["d3"] == pytest.approx(session.last_step.guard.clearance, abs=1e-4)
    # without a guard the 3D field is the safety layer's closest pair
    plain = JogSession(scenario, robot)
    plain.step(np.zeros(4))
    fields = parse_status(plain.status(Keyboard(), 0.0).line())
    safety = plain.last_step.safety
    assert fields["closest"] == safety.closest.replace(" ", "")
    assert fields["d3"] == pytest.approx(safety.distance, abs=1e-4)
    # with neither a guard nor the safety layer: no 3D field
    options = {**scenario.controller_options, "safety": None}
    bare = JogSession(dataclasses.replace(scenario, controller_options=options), robot)
    bare.step(np.zeros(4))
    assert "3d=" not in bare.status(Keyboard(), 0.0).line()
