"""Weld inspection (issue 7): weld paths, time law, tracking on the shipped scenario, coverage,
the trajectory CSV replayed through the independent D-H product of tests/reference.py."""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
from docs_numbers import agrees, quoted
from reference import developed_view_reference, dh_forward

import robin_pin
from robin_pin.exceptions import ParameterError, ScenarioError
from robin_pin.programs import weld as weld_program
from robin_pin.safety import SafetySettings
from robin_pin.weld import (
    STATES,
    CircumferentialWeld,
    LongitudinalWeld,
    SaddleWeld,
    ScanPattern,
    TimeLaw,
    Weld,
    inspect_weld,
    inspection_report,
    load_weld_scenario,
    plan_path,
    time_law,
    write_trajectory,
)

R = 0.203
POSITION_TOLERANCE = 1e-4  # m, the target on l, z, h
HEADING_TOLERANCE = math.radians(0.5)
#: Extremal points of the objective (D-H frame indices) and the probe, for the replay.
REPLAY_FRAMES = (4, 6, 8, 10, 13)


def wrap(x, period):
    return (np.asarray(x) + 0.5 * period) % period - 0.5 * period


@pytest.fixture(scope="module")
def robot(welds):
    return welds.scenario.load_robot()


@pytest.fixture(scope="module")
def inspected(welds, robot):
    """Inspections of the shipped welds, each computed once."""
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = inspect_weld(welds.scenario, welds.weld(name), robot, welds.settings)
        return cache[name]

    return get


# -- the shipped scenario ------------------------------------------------------------------
def test_shipped_scenario_is_the_seed_pipe_with_each_weld_kind(welds):
    seed = robin_pin.load_scenario("seed")
    assert welds.scenario.pipe_radius == seed.pipe_radius
    assert welds.scenario.obstacles == seed.obstacles
    kinds = {w.kind for w in welds.welds}
    assert kinds == {"circumferential", "saddle", "longitudinal"}
    saddle = welds.weld("saddle_inlet_0").geometry
    inlet = seed.obstacles[0]
    assert (saddle.l, saddle.z, saddle.branch_radius) == (inlet.l, inlet.z, inlet.radius)
    assert any(w.pattern.kind == "raster" for w in welds.welds)


# -- geometry ------------------------------------------------------------------------------
def test_circumferential_weld_goes_all_the_way_round():
    path = plan_path(Weld("g", CircumferentialWeld(0.2, l_start=-0.1), standoff=0.01), R)
    assert path.x[0, 0] == pytest.approx(-0.1)
    assert path.x[-1, 0] - path.x[0, 0] == pytest.approx(2 * math.pi * R)
    np.testing.assert_allclose(path.x[:, 1], 0.19)  # stand-off to the right of +l: -z
    np.testing.assert_allclose(path.x[:, 3], math.pi / 2)  # default heading: facing the weld
    assert path.length == pytest.approx(2 * math.pi * R)


def test_saddle_weld_is_the_intersection_of_the_cylinders():
    geometry = SaddleWeld(-0.17, 0.30, 0.05)
    line = geometry.centreline(R, 5e-4)
    residual = (line.z - 0.30) ** 2 + R**2 * np.sin((line.l + 0.17) / R) ** 2 - 0.05**2
    assert np.abs(residual).max() < 1e-12
    assert line.closed and line.l[0] == pytest.approx(line.l[-1]) and line.z[0] > 0.30
    # the tangent is perpendicular to the gradient of the surface equation
    grad = np.column_stack([R * np.sin(2 * (line.l + 0.17) / R), 2 * (line.z - 0.30)])
    tangent = np.column_stack([np.cos(line.tangent), np.sin(line.tangent)])
    cos = np.sum(grad * tangent, 1) / np.linalg.norm(grad, axis=1)
    assert np.abs(cos).max() < 1e-6
    # the probe path: outside, at the stand-off from the weld, facing it (heading 90 deg)
    path = plan_path(Weld("s", geometry, standoff=0.02), R, spacing=5e-4)
    d = np.hypot(path.x[:, None, 0] - line.l[None], path.x[:, None, 1] - line.z[None]).min(1)
    np.testing.assert_allclose(d, 0.02, atol=2e-6)
    inward = np.column_stack([-0.17 - path.x[:, 0], 0.30 - path.x[:, 1]])
    facing = np.column_stack([np.cos(path.x[:, 3]), np.sin(path.x[:, 3])])
    cos = np.sum(inward * facing, 1) / np.linalg.norm(inward, axis=1)
    assert cos.min() > 0.99


def test_raster_covers_the_band_in_strokes_across_the_weld():
    weld = Weld(
        "r",
        LongitudinalWeld(0.3, 0.1, 0.2),
        ScanPattern("raster", band_width=0.03, step=0.02),
        standoff=0.005,
    )
    path = plan_path(weld, R)
    offset = path.x[:, 0] - 0.3  # right of +z is +l
    assert offset.min() == pytest.approx(0.005 - 0.015) and offset.max() == pytest.approx(0.02)
    strokes = np.unique(path.u[np.abs(np.diff(path.x[:, 0], prepend=np.nan)) > 0])
    np.testing.assert_allclose(strokes, np.arange(0.0, 0.1 + 1e-9, 0.02), atol=1e-12)
    assert len(path.breaks) == 2 * len(strokes)  # a stop at both ends of every piece
    np.testing.assert_allclose(path.x[:, 3], math.pi)  # tangent +z, heading 90 deg: -l


def test_path_points_inside_an_inlet_are_blocked_and_bypassed():
    inlet = robin_pin.Inlet(0.10, 0.62, 0.06)
    weld = Weld("through", LongitudinalWeld(0.10, 0.50, 0.75), standoff=0.0)
    path = plan_path(weld, R, [inlet], spacing=5e-4, clearance=0.01)
    d = np.hypot(path.x[:, 0] - 0.10, path.x[:, 1] - 0.62)
    assert d.min() >= 0.06 - 1e-12
    transit = ~path.inspect
    assert transit.any() and d[transit].max() >= 0.07 - 1e-9
    assert path.blocked.min() == pytest.approx(0.06, abs=1e-3)
    assert path.blocked.max() == pytest.approx(0.18, abs=1e-3)


def test_time_law_respects_speed_heading_rate_acceleration_and_stops():
    weld = Weld("s", SaddleWeld(0.0, 0.4, 0.05), ScanPattern("raster", 0.02, 0.01), standoff=0.02)
    path = plan_path(weld, R)
    law = TimeLaw(speed=0.03, alpha_rate=0.4, acceleration=0.1)
    t = time_law(path, law)
    dt = np.diff(t)
    assert np.all(dt > 0)
    speed = np.linalg.norm(np.diff(path.x[:, :3], axis=0), axis=1) / dt
    rate = np.abs(np.diff(path.x[:, 3])) / dt
    assert speed.max() <= 0.03 * (1 + 1e-9) and rate.max() <= 0.4 * (1 + 1e-9)
    v = np.diff(path.s) / dt
    accel = np.diff(v) / (0.5 * (dt[1:] + dt[:-1]))
    assert np.abs(accel).max() < 0.1 * 1.1
    assert v[np.array(path.breaks[1:-1]) - 1].max() < 0.01  # slow into every corner


# -- inspections on the shipped scenario: the targets -------------------------------
@pytest.mark.parametrize("name", ["girth", "saddle_inlet_0"])
def test_weld_followed_within_tolerance_clear_of_inlets_and_limits(inspected, name):
    inspection = inspected(name)
    tr = inspection.tracking
    inspecting = tr.phase == 1
    error = np.abs(tr.error[inspecting])
    assert error[:, :3].max() < POSITION_TOLERANCE
    assert error[:, 3].max() < HEADING_TOLERANCE
    assert inspection.clearances.minimum.min() >= 0.0  # no point or link inside an inlet
    assert inspection.clearances.lowest.min() > 0.0  # nor in the pipe wall
    assert np.all(tr.q >= inspection.lower) and np.all(tr.q <= inspection.upper)
    assert np.all(np.abs(tr.qdot) <= inspection.velocity_limit * (1 + 1e-9))
    report = inspection_report(inspection)
    assert report["ok"] and report["coverage"]["inspected_fraction"] == 1.0
    assert report["tolerance"]["met"] and not report["joint_limits"]["crossed"]
    assert not report["time"]["cut_off"] and report["time"]["cut_off_reason"] == ""
    json.dumps(report)  # JSON-ready
    if report["clearance"]["3d"].get("available"):
        assert report["clearance"]["3d"]["min_inlet_m"] > 0.0


def test_girth_weld_is_inspected_all_the_way_round_on_the_rail(inspected):
    inspection = inspected("girth")
    tr = inspection.tracking
    weld_rows = tr.phase == 1
    assert np.ptp(tr.target[weld_rows, 0]) == pytest.approx(2 * math.pi * R)
    assert np.ptp(tr.achieved[weld_rows, 0]) == pytest.approx(2 * math.pi * R, abs=1e-6)
    assert np.ptp(tr.q[weld_rows, 0]) > math.pi  # the rail joint travels


def test_objective_clearance_of_the_controller_agrees(inspected, welds, robot):
    """The controller's own extremal points and links (ObjectiveTerms) stay outside."""
    controller = welds.scenario.controller(robot)
    for name in ("girth", "saddle_inlet_0"):
        for q in inspected(name).tracking.q[::20]:
            assert controller.objective_terms(q).min_clearance >= 0.0


def _read_csv(path):
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], rows[1:]
    columns = {name: [row[i] for row in body] for i, name in enumerate(header)}
    return header, columns


def _circle_clearance(points, obstacles, radius):
    """Smallest developed-view distance of points (P, 2) and the links between them to the
    inlet circles; l the short way round."""
    period = 2 * math.pi * radius
    best = math.inf
    for o in obstacles:
        rel = np.column_stack([wrap(points[:, 0] - o.l, period), points[:, 1] - o.z])
        seg = np.column_stack([wrap(np.diff(points[:, 0]), period), np.diff(points[:, 1])])
        k = np.clip(-np.sum(rel[:-1] * seg, 1) / np.sum(seg**2, 1), 0.0, 1.0)
        closest = rel[:-1] + k[:, None] * seg
        d = min(np.hypot(*rel.T).min(), np.hypot(*closest.T).min())
        best = min(best, d - o.radius)
    return best


@pytest.mark.parametrize("name", ["girth", "saddle_inlet_0"])
def test_csv_replayed_through_independent_kinematics(inspected, welds, name, tmp_path):
    inspection = inspected(name)
    write_trajectory(inspection, tmp_path / "trajectory.csv")
    header, cols = _read_csv(tmp_path / "trajectory.csv")
    joints = [f"joint_{i}" for i in range(1, 14)]
    assert header[:3] == ["time", "phase", "s"] and header[3:16] == joints
    t = np.array(cols["time"], dtype=float)
    np.testing.assert_allclose(np.diff(t), welds.scenario.dt, rtol=1e-9)
    q = np.column_stack([np.array(cols[j], dtype=float) for j in joints])
    planned = np.column_stack(
        [np.array(cols[c], dtype=float) for c in ("l_d", "z_d", "h_d", "alpha_d")]
    )
    reported = np.column_stack([np.array(cols[c], dtype=float) for c in ("l", "z", "h", "alpha")])
    inspecting = np.array(cols["phase"]) == "inspect"
    params = {**robin_pin.default_parameters(), **welds.scenario.robot_parameters}
    obstacles = welds.scenario.obstacles
    period = 2 * math.pi * R
    for i in range(0, len(t), 7):
        frames, ee = dh_forward("full", params, q[i])
        x = developed_view_reference(ee, R)[:4]  # the report's l, z, h, alpha
        for ref, label in ((reported[i], "reported"), (planned[i], "planned")):
            d = x - ref
            d[0] = wrap(d[0], period)
            d[3] = wrap(d[3], 2 * math.pi)
            # the start-up follows its plan to a few um (the joint acceleration limits may
            # lag it that much); on the weld the plan is met within the inspection tolerance
            tol = 1e-9 if label == "reported" else (POSITION_TOLERANCE if inspecting[i] else 1e-5)
            assert np.abs(d[:3]).max() < tol, (i, label, d)
            heading = (
                tol if label == "reported" else (10 * tol if tol < 1e-4 else HEADING_TOLERANCE)
            )
            assert abs(d[3]) < heading, (i, label, d)
        origins = np.array([frames[k][:3, 3] for k in REPLAY_FRAMES] + [ee[:3, 3]])
        points = np.column_stack([R * np.arctan2(origins[:, 1], origins[:, 0]), origins[:, 2]])
        assert _circle_clearance(points, obstacles, R) >= 0.0, i
        assert np.hypot(origins[:, 0], origins[:, 1]).min() > R, i  # above the pipe surface


# -- the raster, blocked parts, slowing down -----------------------------------------------
def test_longitudinal_raster_on_the_shipped_scenario(inspected):
    inspection = inspected("seam")
    report = inspection_report(inspection)
    assert report["weld"]["pattern"] == "raster"
    assert report["tolerance"]["met"] and report["ok"]
    assert inspection.clearances.minimum.min() >= 0.0
    assert report["coverage"]["inspected_fraction"] == 1.0


def test_coverage_reports_the_part_blocked_by_an_inlet(welds, robot):
    # heading -90 deg: alpha = 0 on this +z weld, as the probe at home
    weld = Weld("into_inlet_1", LongitudinalWeld(0.10, 0.47, 0.60), heading=-math.pi / 2)
    inspection = inspect_weld(
        welds.scenario, weld, robot, dataclasses.replace(welds.settings, clearance_3d_period=0)
    )
    fractions = inspection.coverage.fractions()
    # inlet 1 (z0 = 0.62, r = 0.06) takes the weld from z = 0.56 on in the developed view; in
    # 3D the probe body in front of ee meets it earlier: the 3D safety layer stops it at its
    # safety distance to the inlet, and the rest of the weld is blocked by the inlet
    assert fractions["blocked_inlet"] >= 0.04 / 0.13 - 0.01
    assert fractions["inspected"] + fractions["blocked_inlet"] == pytest.approx(1.0)
    states = [s for s, _, _ in inspection.coverage.intervals()]
    assert states == ["inspected", "blocked_inlet"]
    tr = inspection.tracking
    held = np.flatnonzero((tr.phase == 1) & (tr.safety_scale < 1.0))
    assert held.size and all(" - inlet_1 " in tr.safety_reason[k] for k in held)
    probe_d_s = SafetySettings().clearance.probe
    assert 0.0 <= tr.clearance[held[-1], 2] <= probe_d_s + 1e-3  # stopped at its d_s
    assert np.nanmin(tr.clearance[:, :3]) >= 0.0


def test_coverage_reports_the_part_out_of_reach(welds, robot):
    # up the pipe beyond the reach of the arm from its rail at z = 0
    weld = Weld("far", LongitudinalWeld(-0.45, 0.75, 1.0), heading=-math.pi / 2)
    inspection = inspect_weld(
        welds.scenario, weld, robot, dataclasses.replace(welds.settings, clearance_3d_period=0)
    )
    intervals = inspection.coverage.intervals()
    assert [s for s, _, _ in intervals] == ["inspected", "out_of_reach"]
    reach = intervals[0][2]
    assert 0.0 < reach < 0.25
    tr = inspection.tracking
    on = tr.phase == 1
    assert tr.duration < 3 * tr.planned_duration  # the time law does not stall on it
    # inspected rows are within the tolerance, the rest of the weld is not
    error = np.abs(tr.error[on, :3]).max(axis=1)
    assert error[tr.s[on] < 0.9 * reach].max() < POSITION_TOLERANCE
    assert error.max() > 10 * POSITION_TOLERANCE
    assert np.all(tr.q >= inspection.lower) and np.all(tr.q <= inspection.upper)


def test_time_law_slows_where_the_arm_cannot_keep_up(welds, robot, inspected):
    girth = inspected("girth")
    start = girth.tracking.q[np.flatnonzero(girth.tracking.phase == 1)[0]]
    fast = dataclasses.replace(welds.weld("girth"), speed=0.5)
    settings = dataclasses.replace(welds.settings, acceleration=1.0, clearance_3d_period=0)
    inspection = inspect_weld(welds.scenario, fast, robot, settings, q=start)
    tr = inspection.tracking
    on = tr.phase == 1
    assert tr.slowdown[on].min() < 0.5  # the planned 0.5 m/s was cut down
    assert (
        tr.times[on][-1] - tr.times[on][0]
        > 1.5 * time_law(inspection.path, TimeLaw(0.5, 0.5, 1.0))[-1]
    )
    assert np.all(np.abs(tr.qdot) <= inspection.velocity_limit * (1 + 1e-9))
    assert np.abs(tr.error[on, :3]).max() < POSITION_TOLERANCE
    assert inspection.coverage.fractions()["inspected"] == 1.0


def test_3d_clearance_is_optional(monkeypatch, robot, welds):
    import sys

    from robin_pin.weld import clearances as weld_module

    monkeypatch.setitem(sys.modules, "robin_pin.clearance", None)  # as if it were not there
    result = weld_module._clearance_3d(robot, R, welds.scenario.obstacles, robot.q0[None])
    assert result["available"] is False and "robin_pin.clearance" in result["reason"]


# -- the weld scenario format ----------------------------------------------------------------
SEED_TABLES = """
[robot]
pipe_radius = 0.203

[[obstacles]]
l = 0.10
z = 0.62
radius = 0.06
"""


def write(tmp_path, welds_text, name="w.toml"):
    path = tmp_path / name
    path.write_text(welds_text + SEED_TABLES)  # top-level keys before the tables
    return path


HEAD = '[[welds]]\nname = "a"\n'
GIRTH = HEAD + 'kind = "circumferential"\nz = 0.2\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (HEAD, "missing key 'kind'"),
        (HEAD + 'kind = "circumferential"\n', "missing key 'z'"),
        (GIRTH + "width = 1.0\n", "unknown key 'width'"),
        (HEAD + 'kind = "circumferential"\nz = "0.2"\n', "welds[0].z must be float"),
        (HEAD + 'kind = "spiral"\n', "welds[0].kind 'spiral'"),
        (HEAD + 'kind = "saddle"\ninlet = 3\n', "welds[0].inlet = 3"),
        (HEAD + 'kind = "saddle"\nl = 0.0\n', "missing key 'z'"),
        (HEAD + 'kind = "saddle"\ninlet = 0\nz = 0.1\n', "not 'z' too"),
        (GIRTH + 'pattern = "raster"\nstep = 0.01\n', "missing key 'band_width'"),
        (GIRTH + "step = 0.01\n", "applies to pattern 'raster' only"),
        (HEAD + 'kind = "longitudinal"\nl = 0.0\nz_start = 0.3\nz_end = 0.2\n', "z_end"),
        (GIRTH + "reverse = 1\n", "welds[0].reverse must be bool"),
        (GIRTH + "approach = [[0.1]]\n", "approach[0]"),
        (GIRTH + GIRTH, "used twice"),
        ("[inspection]\nspeed = -1.0\n" + GIRTH, "speed"),
        ("[inspection]\nfast = true\n" + GIRTH, "unknown key 'fast'"),
        ("", "missing key 'welds'"),
        ("welds = 1\n", "welds must be a non-empty array"),
        (GIRTH + "[extra]\nx = 1\n", "unknown key 'extra'"),
        (GIRTH + '[controller]\nmode = "conventional"\n', "controller.mode"),
    ],
)
def test_bad_weld_scenarios_name_the_key(tmp_path, text, message):
    with pytest.raises(ScenarioError) as info:
        load_weld_scenario(write(tmp_path, text))
    assert message in str(info.value)
    assert str(tmp_path / "w.toml") in str(info.value)


def test_weld_scenario_loads_without_script_and_explicit_saddle(tmp_path):
    text = (
        '[[welds]]\nname = "s"\nkind = "saddle"\nl = 0.1\nz = 0.62\nbranch_radius = 0.06\n'
        "start_deg = -90.0\nheading_deg = 60.0\nspeed = 0.02\n"
    )
    loaded = load_weld_scenario(write(tmp_path, text))
    weld = loaded.weld("s")
    assert weld.geometry == SaddleWeld(0.1, 0.62, 0.06, -90.0)
    assert weld.heading == pytest.approx(math.radians(60.0)) and weld.speed == 0.02
    assert loaded.scenario.source == str(tmp_path / "w.toml")
    with pytest.raises(ScenarioError, match="no weld 'x'"):
        loaded.weld("x")


def test_bad_weld_parameters_raise_parameter_errors():
    with pytest.raises(ParameterError, match="branch_radius"):
        SaddleWeld(0.0, 0.3, 0.0)
    with pytest.raises(ParameterError, match="smaller than the pipe radius"):
        SaddleWeld(0.0, 0.3, 0.25).centreline(R, 1e-3)
    with pytest.raises(ParameterError, match="raster"):
        ScanPattern("raster", 0.0, 0.01)
    with pytest.raises(ParameterError, match="weld height"):
        Weld("w", CircumferentialWeld(0.2), height=math.nan)
    with pytest.raises(ParameterError, match="approach"):
        Weld("w", CircumferentialWeld(0.2), approach=((0.1,),))


# -- the program ------------------------------------------------------------------------------
def test_script_writes_trajectory_report_and_plot(tmp_path, capsys):
    scenario = write(
        tmp_path,
        '[[welds]]\nname = "short"\nkind = "longitudinal"\nl = 0.10\nz_start = 0.47\n'
        "z_end = 0.60\nheading_deg = -90.0\n"
        '[[welds]]\nname = "other"\nkind = "circumferential"\nz = -0.2\n',
    )
    out = tmp_path / "out"
    status = weld_program.main(["--scenario", str(scenario), "--out", str(out), "--weld", "short"])
    assert status == 1  # part of the weld is blocked by inlet 1: not every target met
    for suffix in ("_trajectory.csv", "_report.json", "_developed_view.png", "_developed_view.svg"):
        assert (out / f"short{suffix}").stat().st_size > 0
    assert not (out / "other_report.json").exists()
    report = json.loads((out / "short_report.json").read_text())
    assert set(report["coverage"]) >= {f"{s}_fraction" for s in STATES}
    assert report["coverage"]["blocked_inlet_fraction"] > 0.2
    assert "blocked_inlet" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        weld_program.main(["--scenario", str(scenario), "--out", str(out), "--weld", "nope"])
    assert info.value.code == 2


def test_readme_weld_numbers_are_the_shipped_runs(inspected):
    """README, 'Weld inspection': the numbers it quotes for the shipped welds, to their
    written precision (issue 14: docs whose numbers are true)."""
    reports = [inspection_report(inspected(n)) for n in ("girth", "saddle_inlet_0", "seam")]
    steps = [r["clearance"]["3d_every_step"] for r in reports]
    errors = [r["tracking_error"]["inspect"]["max"] for r in reports]
    position_mm = 1e3 * max(max(e["l_m"], e["z_m"], e["h_m"]) for e in errors)
    heading_deg = max(e["alpha_deg"] for e in errors)
    nearest_mm = 1e3 * min(min(s["min_arm_m"], s["min_holder_m"], s["min_probe_m"]) for s in steps)
    values = [
        position_mm,
        heading_deg,
        nearest_mm,
        1e3 * min(s["min_contact_m"] for s in steps),
        sum(s["slowed_steps"] for s in steps),
        sum(r["time"]["steps"] for r in reports),
        min(r["joint_limits"]["min_margin_rad"] for r in reports),
    ]
    written = quoted(
        "README.md",
        r"at most {n} mm and {n} deg \(the joint acceleration limits\),\nno body comes closer "
        r"than {n} mm to anything in 3D at any control step \(the probe {n} mm\nabove the "
        r"pipe\), the safety layer slowed {n} of {n} steps and halted none, and no joint\n"
        r"limit is crossed \(smallest margin {n} rad\)",
    )
    assert all(agrees(w, v) for w, v in zip(written, values, strict=True)), (written, values)
    assert all(r["ok"] for r in reports) and sum(s["halted_steps"] for s in steps) == 0
    assert all(r["coverage"]["band"]["inspected_fraction"] == 1.0 for r in reports)
