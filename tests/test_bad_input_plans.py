"""Bad input that plans endless or huge work (issue 12, items 8 and 10): every value of a
weld, an inspection, a scenario file, the clearance environment, the inlet envelope and the
scene is refused outside its documented range with the package's exception naming it; the
sizes derived from them are bounded; a tracked weld that cannot finish in 10x its plan is
cut off and says so; every way a file can fail to be a scenario is a ScenarioError naming
it; the obstacle overlap check is near-linear with the brute force's answer.
"""

from __future__ import annotations

import dataclasses
import math
import os
import random
import re
import time
from pathlib import Path

import numpy as np
import pytest

import robin_pin
from robin_pin import inlet
from robin_pin.clearance import ClearanceGuard, Environment
from robin_pin.exceptions import ParameterError, RobinError, ScenarioError
from robin_pin.plant import Inlet
from robin_pin.scenario import MAX_FILE_BYTES, first_overlap, load_scenario, overlap
from robin_pin.scene import Box, Cylinder
from robin_pin.weld import (
    MAX_PLANNED_STEPS,
    CircumferentialWeld,
    InspectionSettings,
    LongitudinalWeld,
    SaddleWeld,
    ScanPattern,
    TimeLaw,
    Weld,
    WeldPath,
    follow,
    format_report,
    heading_turn,
    inspect_weld,
    inspection_report,
    load_weld_scenario,
    plan_path,
    startup_path,
    time_law,
)

R = 0.203
SCENARIOS = Path(robin_pin.__file__).parent / "scenarios"
SEED = (SCENARIOS / "seed.toml").read_text()
WELDS = (SCENARIOS / "welds.toml").read_text()


def write(tmp_path: Path, text: str | bytes, name: str = "case.toml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.fixture(scope="module")
def robot(welds):
    return welds.scenario.load_robot()


# -- the reproductions: weld plans --------------------------------------------------


def test_weld_speed_below_its_range_is_refused():
    with pytest.raises(ParameterError, match=r"weld speed = 1e-06 is outside its range \[1e-05"):
        Weld("slow", LongitudinalWeld(0.0, 0.2, 0.4), speed=1e-6)
    with pytest.raises(ParameterError, match=r"speed = 1e-06 is outside its range"):
        InspectionSettings(speed=1e-6)
    with pytest.raises(ParameterError, match=r"speed = 1e-06 is outside its range"):
        TimeLaw(speed=1e-6)


def test_weld_speed_below_its_range_is_refused_in_a_file(tmp_path):
    path = write(tmp_path, edit(WELDS, "\nspeed = 0.05", "\nspeed = 1e-6"))
    with pytest.raises(ScenarioError, match=r"case\.toml: welds\[0\]\.speed = 1e-06 is outside"):
        load_weld_scenario(path)


def test_a_slow_weld_in_range_whose_plan_is_too_long_is_refused_at_load(tmp_path):
    # the girth weld (1.28 m) at 10 um/s: 1.3e5 s, 3.2e7 steps of 4 ms
    path = write(tmp_path, edit(WELDS, "\nspeed = 0.05", "\nspeed = 1e-5"))
    with pytest.raises(ScenarioError, match=rf"welds\[0\].*speed 1e-05 m/s.*{MAX_PLANNED_STEPS}"):
        load_weld_scenario(path)


def test_a_plan_of_too_many_steps_is_refused_before_it_runs(welds, robot):
    weld = Weld("slow", LongitudinalWeld(-0.45, 0.2, 0.4), speed=1e-5, heading=math.pi / 2)
    start = time.perf_counter()
    with pytest.raises(ParameterError, match=r"speed 1e-05 m/s.*control steps") as raised:
        inspect_weld(welds.scenario, weld, robot, welds.settings)
    assert time.perf_counter() - start < 30.0  # refused from the plan, nothing tracked
    # the program prefixes the weld's name: the library's message does not name it again
    assert str(raised.value).startswith("the plan is ") and "'slow'" not in str(raised.value)


def test_a_slow_heading_rate_is_refused_at_load_naming_the_weld_once(tmp_path):
    """Issue 12: alpha_rate = 0.001 on the saddle weld was refused 8 s in, after the plan
    was computed, its message naming the weld twice. A saddle turns the heading by 2 pi: at
    0.001 rad/s that is at least 6283 s, refused at load."""
    path = write(tmp_path, edit(WELDS, "alpha_rate = 0.5 ", "alpha_rate = 0.001 "))
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as raised:
        load_weld_scenario(path)
    assert time.perf_counter() - start < 5.0
    message = str(raised.value)
    assert message.startswith(f"{path}: welds[1] ('saddle_inlet_0'): the probe heading turns")
    assert message.count("saddle_inlet_0") == 1
    assert "alpha_rate = 0.001 rad/s" in message and "6283.19 s" in message
    assert f"at most {MAX_PLANNED_STEPS}" in message


def test_the_heading_bound_at_load_is_a_lower_bound_of_the_plan(welds):
    """heading_turn / alpha_rate never exceeds the planned duration of a weld's path (the
    time law keeps every interval within the heading rate), for the shipped welds, their
    reverses and rasters; an inlet at an end of the path switches the bound off."""
    sc, st = welds.scenario, welds.settings
    law = TimeLaw(st.speed, st.alpha_rate, st.acceleration)
    saddle = welds.weld("saddle_inlet_0")
    raster = dataclasses.replace(saddle, pattern=ScanPattern("raster", 0.02, 0.01), standoff=0.07)
    variants = [
        *((weld, st.spacing) for weld in welds.welds),
        (dataclasses.replace(saddle, reverse=True), st.spacing),
        (raster, st.spacing),
        # strokes a sample apart: two-sample moves between two stops
        (dataclasses.replace(raster, pattern=ScanPattern("raster", 0.02, 0.001)), 0.002),
    ]
    for weld, spacing in variants:
        turn = heading_turn(weld, sc.pipe_radius, sc.obstacles, spacing)
        path = plan_path(weld, sc.pipe_radius, sc.obstacles, spacing, st.bypass_clearance)
        alpha = path.x[:, 3]
        assert turn <= np.abs(np.diff(alpha)).sum() + 1e-9, weld.name
        assert turn / law.alpha_rate <= time_law(path, law)[-1] + 1e-9, weld.name
        assert turn == pytest.approx(2 * math.pi if weld.kind == "saddle" else 0.0)
    # a saddle starting (and ending) inside another inlet: ends dropped, no bound
    geometry = dataclasses.replace(saddle.geometry, start_deg=-90.0)
    blocker = robin_pin.Inlet(l=saddle.geometry.l, z=saddle.geometry.z - 0.05 - 0.055, radius=0.02)
    weld = dataclasses.replace(saddle, geometry=geometry)
    assert heading_turn(weld, sc.pipe_radius, (*sc.obstacles, blocker), st.spacing) == 0.0


def test_time_law_between_two_stops_keeps_the_limits():
    """An interval between two stops (two samples, both breaks) took 2 sqrt(ds / a)
    whatever its heading change or speed limit; it now takes at least its heading change
    / alpha_rate and its length / speed."""
    law = TimeLaw(speed=0.01, alpha_rate=0.1, acceleration=10.0)
    x = np.array([[0.0, 0.0, 0.03, 0.0], [0.001, 0.0, 0.03, 1.0]])
    path = WeldPath(
        s=np.array([0.0, 0.001]), x=x, u=np.zeros(2), inspect=np.ones(2, bool), breaks=(0, 1)
    )
    assert time_law(path, law)[-1] >= 1.0 / 0.1
    x = np.array([[0.0, 0.0, 0.03, 0.0], [0.1, 0.0, 0.03, 0.0]])
    path = dataclasses.replace(path, x=x, s=np.array([0.0, 0.1]))
    assert time_law(path, law)[-1] == pytest.approx(0.1 / 0.01 + 0.01 / 10.0)  # trapezoid
    slow = TimeLaw(speed=10.0, alpha_rate=100.0, acceleration=0.1)
    assert time_law(path, slow)[-1] == pytest.approx(2.0 * math.sqrt(0.1 / 0.1))  # triangle


TINY = """
[robot]
pipe_radius = 0.203
[controller]
dt = {dt}
[[welds]]
name = "tiny"
kind = "longitudinal"
l = -0.45
z_start = 0.20
z_end = 0.2005
speed = 0.05
"""


@pytest.mark.parametrize("dt", [1e-5, 1e-3 / 3, 5e-4, 9.9e-4, 1e-3, 0.004, 0.0137, 0.02])
def test_a_weld_file_without_a_script_loads_at_any_dt_in_range(tmp_path, dt):
    """Issue 12: without [[script]] the one-step hold of duration dt was refused below
    1 ms (script[0].duration, a key not in the file). Now whole periods, >= 1 ms."""
    loaded = load_weld_scenario(write(tmp_path, TINY.format(dt=repr(dt))))
    assert loaded.scenario.dt == dt
    (hold,) = loaded.scenario.script
    assert hold.duration >= 1e-3 and not np.any(hold.xdot)
    assert loaded.scenario.steps == round(hold.duration / dt) >= 1
    assert abs(loaded.scenario.steps * dt - hold.duration) < 1e-12


@pytest.mark.parametrize("dt", ["5e-6", "0.05", "true", '"fast"', "1" + "0" * 400])
def test_a_bad_dt_of_a_weld_file_without_a_script_names_controller_dt(tmp_path, dt):
    with pytest.raises(ScenarioError) as raised:
        load_weld_scenario(write(tmp_path, TINY.format(dt=dt)))
    assert "controller.dt" in str(raised.value) and "script" not in str(raised.value)


def test_an_inspection_tracks_at_most_max_tracked_steps(welds, robot, monkeypatch):
    """The whole inspection (start-up and weld together) stops at MAX_TRACKED_STEPS, cut
    off and reported, whatever the stretch allows; follow takes a smaller max_steps."""
    scenario = welds.scenario
    controller = scenario.controller(robot)
    q = scenario.start_configuration(robot, controller)
    weld = tiny_weld(controller, q)
    monkeypatch.setattr(robin_pin.weld.inspection, "MAX_TRACKED_STEPS", 10)
    monkeypatch.setattr(robin_pin.weld.tracking, "MAX_TRACKED_STEPS", 10)
    inspection = inspect_weld(scenario, weld, robot, welds.settings, q=q, controller=controller)
    tracking = inspection.tracking
    assert len(tracking.times) == 10 + 1  # the steps and the end row
    assert "the most it was given" in tracking.cut_off
    assert inspection_report(inspection)["time"]["cut_off"]
    x0 = controller.task_coordinates(q)[:4]
    path = startup_path(x0, x0 + np.array([2e-3, 0.0, 0.0, 0.0]), R, spacing=1e-4)
    times = time_law(path, TimeLaw(speed=1e-3))
    short = follow(controller, q, path, times, scenario.dt, max_steps=5)
    assert len(short.times) == 6 and "after 5 steps" in short.cut_off
    with pytest.raises(ParameterError, match="max_steps"):
        follow(controller, q, path, times, scenario.dt, max_steps=11)


def test_the_memory_caps_keep_a_run_under_about_a_gigabyte():
    """Measured per step (docs): a scripted run about 2.3 kB, an inspection about 3.3 kB;
    the robot, the kernels and Python take about 0.3 GB."""
    assert robin_pin.scenario.MAX_STEPS * 2.3e3 + 0.3e9 <= 1.0e9
    assert robin_pin.weld.MAX_TRACKED_STEPS * 3.3e3 + 0.3e9 <= 1.0e9
    assert robin_pin.weld.MAX_PLANNED_STEPS <= robin_pin.weld.MAX_TRACKED_STEPS


def tiny_weld(controller, q) -> Weld:
    """A 1 mm seam starting where the probe is, heading as it is."""
    l0, z0, h0, alpha0 = (float(v) for v in controller.task_coordinates(q)[:4])
    return Weld(
        "tiny",
        LongitudinalWeld(l0, z0, z0 + 1e-3),
        height=h0,
        heading=alpha0 - math.pi / 2,
        speed=0.01,
    )


def test_a_slow_run_in_range_is_cut_off_at_ten_times_its_plan(welds, robot):
    scenario = welds.scenario
    controller = scenario.controller(robot)
    q = scenario.start_configuration(robot, controller)
    x0 = controller.task_coordinates(q)[:4]
    path = startup_path(x0, x0 + np.array([2e-4, 0.0, 0.0, 0.0]), R, spacing=1e-5)
    times = time_law(path, TimeLaw(speed=1e-3))  # a slow speed, in range
    planned = times[-1] / scenario.dt
    # a joint speed share this small holds the time law at its 5 % floor: 20x the plan
    tracking = follow(controller, q, path, times, scenario.dt, joint_speed_share=1e-6)
    assert len(tracking.times) == math.ceil(10 * planned - 1e-9) + 1  # the steps, the end row
    assert tracking.s[-1] < path.s[-1]
    assert "not done after 10 times its planned" in tracking.cut_off
    # the same plan at the default share finishes, not cut off
    done = follow(controller, q, path, times, scenario.dt)
    assert done.cut_off == "" and done.s[-1] == pytest.approx(path.s[-1])


def test_a_cut_off_inspection_is_reported(welds, robot):
    scenario = welds.scenario
    controller = scenario.controller(robot)
    q = scenario.start_configuration(robot, controller)
    settings = dataclasses.replace(welds.settings, joint_speed_share=1e-6, clearance_3d_period=0)
    inspection = inspect_weld(scenario, tiny_weld(controller, q), robot, settings, q, controller)
    tracking = inspection.tracking
    assert len(tracking.times) <= 10 * tracking.planned_duration / scenario.dt + 10 + 2
    report = inspection_report(inspection)
    assert report["time"]["cut_off"] and "the path was not done" in report["time"]["cut_off_reason"]
    assert report["time"]["max_stretch"] == 10.0
    assert not report["ok"]
    assert "CUT OFF: " in format_report(report)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: InspectionSettings(spacing=5e-324), r"spacing = 5e-324 is outside its range"),
        (
            lambda: plan_path(Weld("w", LongitudinalWeld(0.0, 0.2, 0.4)), R, spacing=5e-324),
            r"spacing = 5e-324 is outside its range",
        ),
        (lambda: ScanPattern("raster", 0.03, 1e-12), r"step = 1e-12 is outside its range"),
        (lambda: ScanPattern("raster", 1e300, 0.01), r"band_width = 1e\+300 is outside its range"),
        (lambda: LongitudinalWeld(0.0, 0.2, 1e300), r"z_end = 1e\+300 is outside its range"),
        (lambda: CircumferentialWeld(10**400), r"circumferential weld z must be a finite"),
        (lambda: SaddleWeld(0.0, 0.4, 1e-300), r"branch_radius = 1e-300 is outside its range"),
        (lambda: Weld("w", CircumferentialWeld(0.2), height=1e300), r"weld height = 1e\+300"),
        (lambda: Weld("w", CircumferentialWeld(0.2), heading=1e300), r"weld heading = 1e\+300"),
        (lambda: Weld("w", CircumferentialWeld(0.2), standoff=-1e300), r"weld standoff"),
        (lambda: Weld("w", CircumferentialWeld(0.2), approach=[(1e300, 0.0)]), r"approach\[0\].l"),
        (lambda: Weld("w", CircumferentialWeld(0.2), approach=[1.0]), r"approach\[0\] must be"),
        (lambda: Weld("w", CircumferentialWeld(0.2), reverse="no"), r"weld reverse"),
        (lambda: TimeLaw(alpha_rate=1e300), r"alpha_rate = 1e\+300 is outside its range"),
        (lambda: TimeLaw(acceleration=5e-324), r"acceleration = 5e-324 is outside its range"),
        (lambda: InspectionSettings(joint_speed_share=1.5), r"joint_speed_share = 1.5"),
        (lambda: InspectionSettings(heading_tolerance=7.0), r"heading_tolerance = 7.0"),
        (lambda: InspectionSettings(clearance_3d_period=1e-9), r"clearance_3d_period = 1e-09"),
        (lambda: InspectionSettings(position_tolerance=0.0), r"position_tolerance must be"),
    ],
)
def test_weld_values_out_of_range_are_refused(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


@pytest.mark.parametrize(
    ("weld", "radius", "spacing", "match"),
    [
        (Weld("w", LongitudinalWeld(0.0, -900.0, 900.0)), R, 1e-3, "1800 m sampled every"),
        (Weld("w", CircumferentialWeld(0.2)), 10.0, 1e-5, r"62.83.* m sampled every"),
        (
            Weld("w", LongitudinalWeld(0.0, 0.2, 0.4), ScanPattern("raster", 10.0, 1e-3)),
            R,
            1e-4,
            r"raster: .*band_width = 10.0 m.*samples; at most",
        ),
    ],
)
def test_paths_of_too_many_samples_are_refused_before_sampling(weld, radius, spacing, match):
    start = time.perf_counter()
    with pytest.raises(ParameterError, match=match):
        plan_path(weld, radius, (), spacing)
    assert time.perf_counter() - start < 1.0


def test_a_start_up_move_of_too_many_samples_is_refused():
    with pytest.raises(ParameterError, match=r"start-up move: .* samples; at most"):
        startup_path([0.0, 0.0, 0.03, 0.0], [0.0, 900.0, 0.03, 0.0], R, spacing=1e-5)


def test_weld_file_values_at_the_ends_of_their_ranges_load(tmp_path):
    text = edit(
        WELDS, "joint_speed_share = 0.3", "joint_speed_share = 1.0\nclearance_3d_period = 0"
    )
    text = edit(text, "spacing = 0.0005", "spacing = 0.1")
    text = edit(text, "heading_tolerance_deg = 0.5", "heading_tolerance_deg = 180")
    settings = load_weld_scenario(write(tmp_path, text)).settings
    assert settings.clearance_3d_period == 0.0 and settings.joint_speed_share == 1.0
    assert settings.spacing == 0.1 and settings.heading_tolerance == math.pi
    with pytest.raises(ScenarioError, match=r"inspection.clearance_3d_period = 1e-09"):
        load_weld_scenario(write(tmp_path, edit(text, "period = 0", "period = 1e-9")))


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("spacing = 0.0005", "spacing = 5e-324", r"inspection.spacing = 5e-324 is outside"),
        ("step = 0.02", "step = 1e-12", r"welds\[2\].step = 1e-12 is outside"),
        ("band_width = 0.03", "band_width = 1e300", r"welds\[2\].band_width = 1e\+300 is outside"),
        ("speed = 0.03 ", "speed = 0.0 ", r"inspection.speed = 0.0 is outside"),
        ("heading_tolerance_deg = 0.5", "heading_tolerance_deg = 0", r"heading_tolerance_deg"),
        ("joint_speed_share = 0.3", "joint_speed_share = 0.0", r"joint_speed_share must be > 0"),
        ("\nz = 0.21", "\nz = " + "7" * 400, r"welds\[0\].z = 7{10}.*7 is outside its range"),
        ("inlet = 0", "inlet = " + "7" * 400, r"welds\[1\].inlet = 7{10}.* is not an obstacle"),
        ("approach = [[-0.40, 0.45]]", "approach = [[-0.40, 4e5]]", r"approach\[0\]\[1\]"),
    ],
)
def test_weld_file_values_out_of_range_are_named(tmp_path, old, new, match):
    path = write(tmp_path, edit(WELDS, old, new))
    with pytest.raises(ScenarioError, match=match) as error:
        load_weld_scenario(path)
    assert str(path) in str(error.value)
    assert len(str(error.value)) < 600  # a 400-digit value is cut short


# -- the reproductions: scenario files ----------------------------------------------


def test_margin_of_1e_minus_18_is_refused_with_its_range(tmp_path):
    path = write(tmp_path, edit(SEED, "margin = 0.04", "margin = 1e-18"))
    with pytest.raises(ScenarioError, match=r"controller.margin = 1e-18 is outside its range"):
        load_scenario(path)
    assert load_scenario(write(tmp_path, edit(SEED, "margin = 0.04", "margin = 0.0"))).name


@pytest.mark.parametrize(
    ("old", "key"),
    [
        ("pipe_radius = 0.203", "robot.pipe_radius"),
        ("h_star = 0.08", "controller.h_star"),
        ("height_weights = 20.0", "controller.height_weights"),
        ("dt = 0.004", "controller.dt"),
        ("radius = 0.05", r"obstacles\[0\].radius"),
        ("duration = 2.0", r"script\[0\].duration"),
    ],
)
def test_an_int_of_400_digits_is_refused_with_a_range_error(tmp_path, old, key):
    key_name = old.split(" = ")[0]
    path = write(tmp_path, edit(SEED, old, f"{key_name} = " + "9" * 400))
    with pytest.raises(ScenarioError, match=rf"case\.toml: {key} = 9{{10}}.* is outside its range"):
        load_scenario(path)


def test_an_int_of_400_digits_where_an_int_is_taken(tmp_path):
    text = edit(SEED, "pipe_radius = 0.203", "pipe_radius = 0.203\ncells = " + "9" * 400)
    with pytest.raises(ScenarioError, match=r"case\.toml: robot.*cells"):
        load_scenario(write(tmp_path, text))


@pytest.mark.parametrize("loader", [load_scenario, load_weld_scenario])
@pytest.mark.parametrize(
    "nesting",
    [
        "name = " + "[" * 3000 + "]" * 3000,
        "name = " + "{a = " * 3000 + "1" + "}" * 3000,
        "name = " + "[" * 300 + "]" * 300,  # parsed: refused as a value
        "name = 1" + "0" * 5000,  # over Python's 4300-digit limit of int()
    ],
    ids=["array 3000", "table 3000", "array 300", "int 5000 digits"],
)
def test_deep_nesting_and_endless_ints_name_the_file(tmp_path, loader, nesting):
    path = write(tmp_path, nesting + "\n" + SEED)
    with pytest.raises(ScenarioError, match=r"case\.toml") as error:
        loader(path)
    assert len(str(error.value)) < 600


def test_unreadable_files_name_the_file(tmp_path):
    path = write(tmp_path, SEED, "locked.toml")
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("running as a user who reads any file")
        with pytest.raises(ScenarioError, match=r"locked\.toml: cannot be read"):
            load_scenario(path)
    finally:
        path.chmod(0o644)


@pytest.mark.parametrize("loader", [load_scenario, load_weld_scenario])
def test_a_read_error_names_the_file(tmp_path, monkeypatch, loader):
    path = write(tmp_path, SEED, "failing.toml")
    real_open = Path.open

    def failing_open(self, *args, **kwargs):
        if self == path:
            raise PermissionError(13, "Permission denied")
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", failing_open)
    with pytest.raises(ScenarioError, match=r"failing\.toml: cannot be read: Permission denied"):
        loader(path)


@pytest.mark.parametrize("loader", [load_scenario, load_weld_scenario])
def test_files_that_are_not_scenario_text_name_the_file(tmp_path, loader):
    rng = random.Random(12)
    cases = {
        "binary.toml": bytes(rng.randrange(256) for _ in range(4096)),
        "nul.toml": b"name = 1\x00\n" + SEED.encode(),
        "latin1.toml": "name = 'caf\xe9'\n".encode("latin-1") + SEED.encode(),
        "bom.toml": b"\xff\xfe" + SEED.encode("utf-16-le"),
    }
    for name, content in cases.items():
        path = write(tmp_path, content, name)
        with pytest.raises(ScenarioError, match=re.escape(name)):
            loader(path)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ScenarioError, match=r"folder\.toml.* is not a file"):
        loader(folder)
    with pytest.raises(ScenarioError, match=r"not a readable file|not a file"):
        loader(str(tmp_path / "nul\x00.toml"))
    with pytest.raises(ScenarioError, match=r"not a readable file|not a file"):
        loader(str(tmp_path / ("x" * 5000)))
    if Path("/dev/zero").exists():
        with pytest.raises(ScenarioError, match="/dev/zero"):
            loader("/dev/zero")


def test_a_file_larger_than_the_limit_is_not_read(tmp_path):
    path = tmp_path / "large.toml"
    with path.open("wb") as stream:
        stream.write(SEED.encode())
        stream.truncate(MAX_FILE_BYTES + 10)  # sparse: nothing written
    with pytest.raises(ScenarioError, match=rf"large\.toml: larger than {MAX_FILE_BYTES} bytes"):
        load_scenario(path)


def test_a_task_frame_on_the_pipe_axis_is_a_scenario_error(tmp_path):
    path = write(
        tmp_path, edit(SEED, 'mode = "developed_view"', 'mode = "developed_view"\nframe = "dh_0"')
    )
    with pytest.raises(ScenarioError, match=r"case\.toml: controller\.frame = 'dh_0'"):
        load_scenario(path)
    text = edit(SEED, 'mode = "developed_view"', 'mode = "developed_view"\nframe = "dh_0"')
    text = re.sub(r"\[\[obstacles\]\][^\[]*", "", text)  # without obstacles too
    with pytest.raises(ScenarioError, match=r"case\.toml: controller\.frame = 'dh_0'"):
        load_scenario(write(tmp_path, text))


def test_library_errors_while_building_the_controller_name_file_and_key(tmp_path):
    path = write(
        tmp_path,
        edit(SEED, 'mode = "developed_view"', 'mode = "developed_view"\nframe = "nowhere"'),
    )
    with pytest.raises(ScenarioError, match=r"case\.toml: controller\.frame: .*nowhere"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("h_star = 0.08", "h_star = 1e300", r"controller.h_star = 1e\+300 is outside its range"),
        ("feedback_gain = 10.0", "feedback_gain = 1e300", r"controller.feedback_gain = 1e\+300"),
        ("dt = 0.004", "dt = 1e-12", r"controller.dt = 1e-12 is outside its range"),
        ("duration = 2.0", "duration = 1e6", r"script\[0\].duration = 1000000.0 is outside"),
        ("xdot = [0.0, 0.0, 0.0, 0.0]", "xdot = [1e300, 0.0, 0.0, 0.0]", r"script\[0\].xdot\[0\]"),
        ('q = "home"', "q = [1e300]", r"start.q\[0\] = 1e\+300 is outside its range"),
        ("l = -0.17", "l = 1e300", r"obstacles\[0\]: inlet l = 1e\+300 is outside"),
        ("weight", "", ""),
    ],
)
def test_scenario_values_out_of_range_are_named(tmp_path, old, new, match):
    if old == "weight":
        text = edit(SEED, "radius = 0.05", "radius = 0.05\nweight = 1e300")
        match = r"obstacles\[0\]: inlet weight = 1e\+300 is outside"
    else:
        text = edit(SEED, old, new)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(write(tmp_path, text))


def test_scene_values_out_of_range_are_refused():
    with pytest.raises(ParameterError, match=r"box center\[0\] = 1e\+300 is outside"):
        Box((1e300, 0.0, 0.0), (0.1, 0.1, 0.1))
    with pytest.raises(ParameterError, match=r"box size\[2\] = 100.0 is outside"):
        Box((0.0, 0.0, 0.0), (0.1, 0.1, 100.0))
    with pytest.raises(ParameterError, match=r"box rpy\[0\]"):
        Box((0.0, 0.0, 0.0), (0.1, 0.1, 0.1), rpy=(1e300, 0.0, 0.0))
    with pytest.raises(ParameterError, match=r"box size must be"):
        Box((0.0, 0.0, 0.0), (True, "a", 0.1))
    with pytest.raises(ParameterError, match=r"cylinder axis\[0\] = 1e\+300"):
        Cylinder((0.0, 0.0, 0.0), (1e300, 0.0, 0.0), 0.1, 1.0)
    with pytest.raises(ParameterError, match=r"cylinder length = 1e\+300"):
        Cylinder((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.1, 1e300)


# -- clearance and inlet -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"inlet_height": 1e308}, r"inlet_height = 1e\+308 is outside its range \[0.001, 10\] m"),
        ({"inlet_height": 1e-9}, r"inlet_height = 1e-09 is outside its range"),
        ({"pipe_length": 1e300}, r"pipe length = 1e\+300 is outside its range"),
    ],
)
def test_environment_refuses_values_out_of_range(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Environment(R, [robin_pin.Inlet(0.1, 0.6, 0.05)], **kwargs)


def test_environment_refuses_a_pipe_radius_out_of_range():
    with pytest.raises(ParameterError, match=r"pipe radius = 1e\+300 is outside"):
        Environment(1e300)
    with pytest.raises(ParameterError, match=r"inlet height = 1e\+300 is outside"):
        Inlet(0.0, 0.5, 0.05, height=1e300)
    with pytest.raises(ParameterError, match=r"inlet z = 1e\+300 is outside"):
        Inlet(0.0, 1e300, 0.05)


def test_clearance_guard_refuses_distances_out_of_range(welds, robot):
    scenario = welds.scenario
    for kwargs, match in (
        ({"slow": 1e300}, r"slow = 1e\+300 is outside"),
        ({"stop": 5.0}, r"stop = 5.0 is outside"),
        ({"approach_tolerance": 1e300}, r"approach_tolerance = 1e\+300"),
        ({"inlet_height": 1e308}, r"inlet_height = 1e\+308"),
    ):
        with pytest.raises(ParameterError, match=match):
            ClearanceGuard.for_scenario(scenario, robot, **kwargs)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: inlet.envelope(1e300, 0.0, 0.0, 0.0, 0.1, R), r"l = 1e\+300 is outside"),
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, 0.1, R, h=1e200), r"h = 1e\+200 is outside"),
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, 0.1, 1e300), r"pipe radius = 1e\+300"),
        (lambda: inlet.envelope(0.0, 0.0, 0.0, 0.0, 1e-9, R), r"inlet radius = 1e-09"),
        (lambda: inlet.envelope([True], 0.0, 0.0, 0.0, 0.1, R), r"l must be real numbers"),
        (lambda: inlet.compare_circle(R, 0.1, samples=10**12), r"samples = 10{12}"),
        (lambda: inlet.circle_clearance(0.0, 0.0, 0.0, 0.0, 1e300, R), r"circle radius"),
    ],
)
def test_inlet_envelope_refuses_values_out_of_range(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


# -- the overlap check ---------------------------------------------------------------------


def brute_force(obstacles, radius):
    """The check as it was: every obstacle against every earlier one."""
    for i, o in enumerate(obstacles):
        for j in range(i):
            if overlap(obstacles[j], o, radius):
                return j, i
    return None


def random_obstacles(rng: random.Random, count: int, radius: float, spread: float, sizes):
    out = []
    for _ in range(count):
        out.append(
            robin_pin.Inlet(
                rng.uniform(-math.pi * radius, math.pi * radius),
                rng.uniform(-spread, spread),
                min(radius, rng.choice(sizes) * rng.uniform(1.0, 2.0)),
            )
        )
    return tuple(out)


@pytest.mark.parametrize("seed", range(40))
def test_overlap_check_agrees_with_the_brute_force(seed):
    rng = random.Random(seed)
    radius = rng.choice([0.05, 0.203, 1.0])
    count = rng.choice([2, 5, 30, 120, 300])
    spread = rng.choice([0.1, 1.0, 10.0]) * radius * count**0.5
    sizes = rng.choice([(0.01,), (0.002, 0.05), (0.001, 0.01, 0.04), (0.9 * radius, 0.002)])
    sizes = tuple(min(s, radius) for s in sizes)
    obstacles = random_obstacles(rng, count, radius, spread, sizes)
    assert first_overlap(obstacles, radius) == brute_force(obstacles, radius)


def test_overlap_check_agrees_on_crowded_and_touching_circles():
    # all at one spot (crowded cells: the bisection), touching in a row, across the seam
    same = tuple(robin_pin.Inlet(0.1, 0.3, 0.01) for _ in range(200))
    assert first_overlap(same, R) == brute_force(same, R) == (0, 1)
    row = tuple(robin_pin.Inlet(-0.6 + 0.02 * k, 0.3, 0.01) for k in range(60))
    assert first_overlap(row, R) == brute_force(row, R)
    seam = (
        robin_pin.Inlet(math.pi * R - 0.005, 0.3, 0.01),
        robin_pin.Inlet(-math.pi * R + 0.005, 0.3, 0.01),
    )
    assert first_overlap(seam, R) == brute_force(seam, R) == (0, 1)
    rng = random.Random(3)
    late = [*random_obstacles(rng, 400, R, 5.0, (0.002,))]
    late.append(dataclasses.replace(late[123], z=late[123].z + 1e-4))
    late.extend(random_obstacles(rng, 200, R, 0.05, (0.01,)))  # crowded after it
    assert first_overlap(late, R) == brute_force(late, R)


def grid_obstacles(count: int, radius: float = R):
    columns = 60
    width = 2 * math.pi * radius / columns
    return tuple(
        robin_pin.Inlet(
            -math.pi * radius + (k % columns + 0.5) * width, 3.0 + 0.025 * (k // columns), 0.01
        )
        for k in range(count)
    )


def test_overlap_check_of_10000_obstacles_is_near_linear(tmp_path):
    obstacles = grid_obstacles(10_000)
    start = time.perf_counter()
    assert first_overlap(obstacles, R) is None
    assert time.perf_counter() - start < 2.0  # the brute force: about 18 s
    # one tiny and many large, and the other way round: still fast
    mixed = (*obstacles[:5000], robin_pin.Inlet(0.0, -3.0, 0.2))
    start = time.perf_counter()
    assert first_overlap(mixed, R) is None
    assert time.perf_counter() - start < 2.0
    # the same answer as the brute force on a prefix it can afford
    moved = list(obstacles[:1500])
    moved[1400] = dataclasses.replace(moved[1400], z=moved[1399].z + 0.001)
    assert first_overlap(moved, R) == brute_force(moved, R)


def test_a_scenario_of_10000_obstacles_loads_in_seconds(tmp_path):
    lines = [SEED.split("[[obstacles]]")[0]]
    for o in grid_obstacles(10_000):
        lines.append(f"[[obstacles]]\nl = {o.l!r}\nz = {o.z!r}\nradius = {o.radius!r}\n")
    lines.append("[[script]]\nduration = 0.004\nxdot = [0.0, 0.0, 0.0, 0.0]\n")
    path = write(tmp_path, "\n".join(lines))
    load_scenario("seed")  # compiled kernels warm
    start = time.perf_counter()
    assert len(load_scenario(path).obstacles) == 10_000
    assert time.perf_counter() - start < 10.0  # 17 s with the quadratic check alone
    too_many = edit(
        path.read_text(), "[[script]]", "[[obstacles]]\nl = 0.0\nz = 9.0\nradius = 0.01\n[[script]]"
    )
    with pytest.raises(ScenarioError, match="10001 obstacles; at most 10000"):
        load_scenario(write(tmp_path, too_many, "more.toml"))


# -- fuzz over magnitudes ------------------------------------------------------------------

NUMBER = re.compile(r"(?<![\w.\-+])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")
HEADER = re.compile(r"^\s*(\[\[?)\s*([\w.]+)\s*\]\]?")


def numeric_fields(text: str):
    """(line, start, end, table, key) of every number in the TOML ``text``."""
    out, counts, table = [], {}, "top"
    for n, line in enumerate(text.splitlines()):
        header = HEADER.match(line)
        if header:
            name = header.group(2)
            if header.group(1) == "[[":
                counts[name] = counts.get(name, -1) + 1
                table = f"{name}[{counts[name]}]"
            else:
                table = name
            continue
        code = line.split("#", 1)[0]
        if "=" not in code or '"' in code:
            continue
        key, value = code.split("=", 1)
        offset = len(key) + 1
        for m in NUMBER.finditer(value):
            out.append((n, offset + m.start(), offset + m.end(), table, key.strip()))
    return out


MAGNITUDES = [s * (10**k if k >= 0 else 10.0**k) for k in range(-330, 331) for s in (1, -1)]


def literal(value: int | float) -> str:
    return str(value) if isinstance(value, int) else repr(value)


def weld_and_plans(path):
    loaded = load_weld_scenario(path)
    sc, st = loaded.scenario, loaded.settings
    for weld in loaded.welds:
        plan_path(weld, sc.pipe_radius, sc.obstacles, st.spacing, st.bypass_clearance)
    return loaded


@pytest.mark.parametrize(
    ("text", "loader", "seed"),
    [(SEED, load_scenario, 1), (WELDS, weld_and_plans, 2)],
    ids=["seed", "welds"],
)
def test_fuzz_over_magnitudes_gives_clean_errors_or_valid_objects(tmp_path, text, loader, seed):
    """Every number of a shipped file set to +-10^k (k in -330 .. 330, seeded picks): the
    outcome is a valid object or a ScenarioError naming the file and the field (its key or
    its table), never another exception, and never slow."""
    rng = random.Random(seed)
    lines = text.splitlines()
    load_scenario("seed")  # compiled kernels warm
    outcomes = {"valid": 0, "refused": 0}
    start = time.perf_counter()
    fields = numeric_fields(text)
    assert len(fields) > 20
    for n, a, b, table, key in fields:
        for value in rng.sample(MAGNITUDES, 12):
            edited = list(lines)
            edited[n] = lines[n][:a] + literal(value) + lines[n][b:]
            path = write(tmp_path, "\n".join(edited) + "\n")
            case = f"{table}.{key} = {literal(value)[:40]}"
            began = time.perf_counter()
            try:
                loader(path)
                outcomes["valid"] += 1
            except RobinError as error:
                message = str(error)
                assert str(path) in message, (case, message)
                named = (key, key.replace("_", " "), table)
                assert any(name in message for name in named), (case, message)
                assert len(message) < 1000, case
                outcomes["refused"] += 1
            assert time.perf_counter() - began < 5.0, case
    assert outcomes["valid"] and outcomes["refused"]
    assert time.perf_counter() - start < 30.0
