"""One weld inspected (:func:`inspect_weld`): its settings, the start-up move and the weld
tracked, the clearances and the coverage."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.checks import (
    DISTANCE,
    DURATION,
    SPEED,
    Range,
    real,
)
from robin_pin.developed_view import unwrap_l
from robin_pin.exceptions import ParameterError, ScenarioError
from robin_pin.jog import JogController
from robin_pin.plant import Inlet
from robin_pin.safety_report import CONTACT_DEPTH
from robin_pin.scenario import show
from robin_pin.weld.band import BandCoverage, band_coverage, probe_footprint, weld_band
from robin_pin.weld.bounds import (
    ANGULAR_SPEED,
    HEADING_TOLERANCE,
    MAX_PLANNED_STEPS,
    MAX_TRACKED_STEPS,
    PATH_ACCELERATION,
    SHARE,
    SPACING,
    _set,
)
from robin_pin.weld.clearances import Clearances, _clearance_3d, chain_clearances
from robin_pin.weld.coverage import Coverage, coverage
from robin_pin.weld.geometry import Centreline, Weld
from robin_pin.weld.path import WeldPath, plan_path, startup_path
from robin_pin.weld.timing import TimeLaw, time_law
from robin_pin.weld.tracking import Tracking, _concat, follow

#: The range of each inspection setting (all > 0 but ``clearance_3d_period``, which may be 0).
SETTINGS_RANGES: dict[str, Range] = {
    "speed": SPEED,
    "transit_speed": SPEED,
    "alpha_rate": ANGULAR_SPEED,
    "acceleration": PATH_ACCELERATION,
    "spacing": SPACING,
    "position_tolerance": DISTANCE,
    "heading_tolerance": HEADING_TOLERANCE,
    "bypass_clearance": DISTANCE,
    "joint_speed_share": SHARE,
    "clearance_3d_period": DURATION,
}


@dataclass(frozen=True)
class InspectionSettings:
    """How welds are inspected: probe ``speed`` [m/s] on the weld (a weld's own speed
    overrides it), ``transit_speed`` [m/s] of the start-up move, ``alpha_rate`` [rad/s],
    ``acceleration`` [m/s^2], path sample ``spacing`` [m], ``position_tolerance`` [m] on l,
    z, h and ``heading_tolerance`` [rad] on alpha for a station to count as inspected,
    ``bypass_clearance`` [m] of transit arcs round an inlet, ``joint_speed_share`` (0, 1] of
    each joint's velocity limit the planned motion may take (see :func:`follow`),
    ``clearance_3d_period`` [s] between the rows checked in 3D (0: no 3D check)."""

    speed: float = 0.03
    transit_speed: float = 0.05
    alpha_rate: float = 0.5
    acceleration: float = 0.1
    spacing: float = 5e-4
    position_tolerance: float = 1e-4
    heading_tolerance: float = math.radians(0.5)
    bypass_clearance: float = 0.04
    joint_speed_share: float = 0.3
    clearance_3d_period: float = 0.2

    def __post_init__(self) -> None:
        for name, within in SETTINGS_RANGES.items():
            value = real(name, getattr(self, name), positive=name != "clearance_3d_period")
            if name != "clearance_3d_period" or value != 0.0:  # 0: no 3D check
                value = real(name, value, within=within)
            _set(self, name, value)


@dataclass(frozen=True)
class Inspection:
    """One weld inspected: the ``weld``, its ``path`` (l and alpha as tracked), the
    ``startup`` move, the whole ``tracking`` (start-up then weld), the chain ``clearances``
    per row, the weld ``coverage``, 3D clearances ``clearance_3d`` (a dict), the
    ``settings``, joint names and limits of the robot, ``pipe_radius`` [m], ``obstacles``,
    ``l_offset`` [m] the whole turns 2 pi R by which the weld was moved (l unwrapped),
    ``band`` the coverage of the band beside the weld by the probe's footprint (None for a
    robot without a probe cylinder in its collision model)."""

    weld: Weld
    path: WeldPath
    startup: WeldPath
    tracking: Tracking
    clearances: Clearances
    coverage: Coverage
    clearance_3d: dict[str, Any]
    settings: InspectionSettings
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    pipe_radius: float
    obstacles: tuple[Inlet, ...]
    l_offset: float = 0.0
    band: BandCoverage | None = None

    def centreline(self) -> Centreline:
        """The weld centreline, moved by whole turns to where it was inspected."""
        line = self.weld.geometry.centreline(self.pipe_radius, self.settings.spacing)
        return replace(line, l=line.l + self.l_offset)


def inspect_weld(
    scenario,
    weld: Weld,
    robot: pin.RobotWrapper | None = None,
    settings: InspectionSettings | None = None,
    q: np.ndarray | None = None,
    controller: JogController | None = None,
) -> Inspection:
    """Inspect ``weld`` with the robot and controller of ``scenario`` (a
    :class:`robin_pin.Scenario`, developed-view mode), from configuration ``q`` (default the
    scenario's start): the start-up move to the start of the path, then the path; the
    obstacle avoidance of the controller is on throughout. Each of the two is cut off if it
    is not done after :data:`MAX_STRETCH` times its planned duration, and the inspection
    after :data:`MAX_TRACKED_STEPS` control steps in all (reported); a plan of more than
    :data:`MAX_PLANNED_STEPS` control steps is refused (ParameterError, not naming the weld:
    the caller does)."""
    settings = settings or InspectionSettings()
    if not isinstance(weld, Weld):
        raise ParameterError(f"weld must be a Weld, got {show(weld)}")
    if not isinstance(settings, InspectionSettings):
        raise ParameterError(f"settings must be InspectionSettings, got {show(settings)}")
    if scenario.mode != "developed_view":
        raise ScenarioError(
            f"{scenario.source}: weld inspection needs controller.mode 'developed_view'"
        )
    robot = robot or scenario.load_robot()
    controller = controller or scenario.controller(robot)
    q = scenario.start_configuration(robot) if q is None else np.asarray(q, dtype=float)
    radius, obstacles, dt = scenario.pipe_radius, tuple(scenario.obstacles), scenario.dt
    law = TimeLaw(weld.speed or settings.speed, settings.alpha_rate, settings.acceleration)
    transit = TimeLaw(settings.transit_speed, settings.alpha_rate, settings.acceleration)
    path = plan_path(weld, radius, obstacles, settings.spacing, settings.bypass_clearance)
    x0 = controller.task_coordinates(q)
    # the whole path shifted by turns: its start nearest to where the start-up move ends
    last = x0[0]
    for point in weld.approach:
        last = float(unwrap_l(point[0], last, radius))
    l_offset = float(unwrap_l(path.x[0, 0], last, radius) - path.x[0, 0])
    path = path.shifted(l_offset)
    startup = startup_path(
        x0,
        path.x[0],
        radius,
        weld.approach,
        obstacles,
        settings.spacing,
        settings.bypass_clearance,
        settings.transit_speed / settings.alpha_rate,
    )
    path = path.shifted(0.0, float(startup.x[-1, 3] - path.x[0, 3]))
    startup_times, weld_times = time_law(startup, transit), time_law(path, law)
    planned = float(startup_times[-1] + weld_times[-1])
    if not planned / dt <= MAX_PLANNED_STEPS:
        raise ParameterError(  # the caller names the weld
            f"the plan is {planned:.6g} s (start-up {startup.s[-1]:.4g} m at "
            f"{transit.speed!r} m/s, weld path {path.s[-1]:.4g} m at speed {law.speed!r} m/s), "
            f"{planned / dt:.3g} control steps of dt = {dt!r} s; at most {MAX_PLANNED_STEPS}"
        )
    controller.reset()
    share = settings.joint_speed_share
    first = follow(
        controller, q, startup, startup_times, dt, startup=True, joint_speed_share=share,
        max_steps=MAX_TRACKED_STEPS,
    )  # fmt: skip
    second = follow(
        controller, first.q[-1], path, weld_times, dt,
        start_time=float(first.times[-1]), joint_speed_share=share,
        max_steps=max(0, MAX_TRACKED_STEPS - (len(first.times) - 1)),
    )  # fmt: skip
    tracking = _concat(first, second)
    clearances = chain_clearances(robot.model, tracking.q, radius, obstacles)
    # blocked where a body is inside something in 3D (the safety layer's record of every
    # step), or, without the safety layer, where the developed view has the chain inside an
    # inlet circle or the pipe wall
    arm = np.minimum(clearances.minimum, clearances.lowest)
    if np.all(np.isfinite(tracking.clearance)):
        arm = np.minimum(
            tracking.clearance[:, :3].min(axis=1), tracking.clearance[:, 3] + CONTACT_DEPTH
        )
    cov = coverage(path, tracking, arm, settings.position_tolerance, settings.heading_tolerance)
    band = None
    try:
        footprint = probe_footprint(robot)
    except ParameterError:
        footprint = None
    if footprint is not None:
        line = weld.geometry.centreline(radius, settings.spacing)
        line = replace(line, l=line.l + l_offset)
        band = band_coverage(
            weld_band(weld, line, footprint),
            tracking,
            arm,
            footprint,
            obstacles,
            radius,
            settings.position_tolerance,
            settings.heading_tolerance,
        )
    if settings.clearance_3d_period > 0 and obstacles:
        every = max(1, round(settings.clearance_3d_period / dt))
        rows = np.unique(
            np.append(np.arange(0, len(tracking.q), every), np.argmin(clearances.minimum))
        )
        c3d = _clearance_3d(robot, radius, obstacles, tracking.q[rows])
    else:
        c3d = {"available": False, "reason": "not requested"}
    model = robot.model
    return Inspection(
        weld=weld,
        path=path,
        startup=startup,
        tracking=tracking,
        clearances=clearances,
        coverage=cov,
        clearance_3d=c3d,
        settings=settings,
        joint_names=tuple(model.names)[1:],
        lower=model.lowerPositionLimit.copy(),
        upper=model.upperPositionLimit.copy(),
        velocity_limit=model.velocityLimit.copy(),
        pipe_radius=radius,
        obstacles=obstacles,
        l_offset=l_offset,
        band=band,
    )
