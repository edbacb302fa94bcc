"""Automated weld inspection: weld paths in the developed view, their time law and tracking.

A weld is a curve on the pipe surface, given in the developed view (l, z) [m] (see
:mod:`robin_pin.developed_view`):

- :class:`CircumferentialWeld` ``z = const``, all the way round: l from ``l_start`` to
  ``l_start + 2 pi R``; reference direction +l. Needs the rail joint_1 to travel a full turn.
- :class:`LongitudinalWeld` ``l = const``, z from ``z_start`` to ``z_end``; reference +z.
- :class:`SaddleWeld` where a perpendicular branch of radius r at (l0, z0) meets the main
  pipe: ``(z - z0)^2 + R^2 sin^2((l - l0) / R) = r^2``; reference direction counter-clockwise
  in the (l, z) plane (l to the right, z up), starting at ``start_deg`` round the branch.

A :class:`Weld` adds the probe: the scan line is the weld offset by ``standoff`` [m] along
the right-hand normal of the reference direction (away from the branch for a saddle, -z for
a circumferential weld, +l for a longitudinal one), the probe height ``height`` [m] and the
heading ``heading`` [rad] measured from the weld tangent (reference direction) towards its
left, in the sense of alpha: ``alpha = tangent + heading``. The default +pi/2 faces the weld
from the stand-off side. The :class:`ScanPattern` is ``along`` the scan line or a ``raster``
across it: strokes along the normal over a band of ``band_width`` centred on the scan line,
``step`` apart along the weld.

:func:`plan_path` samples this into a :class:`WeldPath` (s, l, z, h, alpha, with the weld
station u of every sample); path samples inside an inlet circle are blocked and bypassed
by a transit arc round the inlet. :func:`time_law` gives the planned times from a probe
speed limit, a heading-rate limit and an acceleration limit, stopping at every corner.
:func:`follow` tracks a path with ``JogController.step(q, xdot_d, dt, target=x_d)`` (the
null-space obstacle avoidance on) and slows the time law down online wherever the arm
cannot keep up (``JogStep.velocity_scale < 1``: the path parameter advances by
``velocity_scale`` of its step). :func:`inspect_weld` chains a start-up move (straight in
the developed view, through optional approach points) and the weld, and
:func:`inspection_report` gives tracking errors, clearances, joint-limit margins, times and
the coverage of the weld: which stations were inspected, which were out of reach (tracking
error above tolerance, singular, joint at a limit), blocked by an inlet (the path point
inside an inlet circle) or blocked for the arm (a link inside an inlet circle), and
:func:`band_coverage` the coverage of the band beside the weld by the probe's footprint (a
map of cells over it).

Weld scenarios: :func:`load_weld_scenario` reads a scenario TOML file with ``[[welds]]`` and
``[inspection]`` tables (format in ``docs/weld-format.md``).

Every number is checked against a documented physical range (:data:`SPACING` and the others
here, the rest from :mod:`robin_pin.checks`), and the sizes derived from them are bounded: a
path has at most :data:`MAX_SAMPLES` samples and an inspection at most
:data:`MAX_PLANNED_STEPS` planned control steps (both refused before anything is sampled or
run, naming the values; a weld's heading turn at ``alpha_rate`` counts too), and a tracked
trajectory that is not done after :data:`MAX_STRETCH` times its planned duration, or an
inspection after :data:`MAX_TRACKED_STEPS` control steps (its memory: about 3.3 kB a step),
is cut off there, the cut reported (:attr:`Tracking.cut_off`, the report's
``time.cut_off``).

The package, one concept a module (every name here is imported from them):
:mod:`~robin_pin.weld.bounds` (the ranges, size caps and shared checks),
:mod:`~robin_pin.weld.geometry` (weld types, scan patterns, :class:`Weld`),
:mod:`~robin_pin.weld.path` (:func:`plan_path`, :func:`startup_path`),
:mod:`~robin_pin.weld.timing` (:func:`time_law`, :func:`heading_turn`),
:mod:`~robin_pin.weld.tracking` (:func:`follow`), :mod:`~robin_pin.weld.clearances`,
:mod:`~robin_pin.weld.coverage`, :mod:`~robin_pin.weld.band` (the band's coverage map),
:mod:`~robin_pin.weld.inspection` (:func:`inspect_weld`),
:mod:`~robin_pin.weld.report` (:func:`inspection_report`, :func:`format_report`) and
:mod:`~robin_pin.weld.files` (:func:`load_weld_scenario`, :func:`write_trajectory`);
:mod:`~robin_pin.weld.plot` draws an inspection (matplotlib; not imported here).
"""

from robin_pin.weld.band import (
    BAND_STATES,
    Band,
    BandCoverage,
    ProbeFootprint,
    band_coverage,
    footprint_cover,
    probe_footprint,
    weld_band,
)
from robin_pin.weld.bounds import ANGULAR_SPEED as ANGULAR_SPEED
from robin_pin.weld.bounds import HEADING_TOLERANCE as HEADING_TOLERANCE
from robin_pin.weld.bounds import HEADING_TOLERANCE_DEG as HEADING_TOLERANCE_DEG
from robin_pin.weld.bounds import MAX_APPROACH as MAX_APPROACH
from robin_pin.weld.bounds import MAX_PLANNED_STEPS as MAX_PLANNED_STEPS
from robin_pin.weld.bounds import MAX_SAMPLES as MAX_SAMPLES
from robin_pin.weld.bounds import MAX_STRETCH as MAX_STRETCH
from robin_pin.weld.bounds import MAX_TRACKED_STEPS as MAX_TRACKED_STEPS
from robin_pin.weld.bounds import PATH_ACCELERATION as PATH_ACCELERATION
from robin_pin.weld.bounds import SHARE as SHARE
from robin_pin.weld.bounds import SPACING as SPACING
from robin_pin.weld.bounds import STRETCH as STRETCH
from robin_pin.weld.bounds import check_radius as check_radius
from robin_pin.weld.clearances import (
    CHAIN_FRAMES,
    Clearances,
    chain_clearances,
)
from robin_pin.weld.clearances import PROBE_LINKS as PROBE_LINKS
from robin_pin.weld.coverage import (
    STATES,
    Coverage,
    coverage,
)
from robin_pin.weld.files import COMMON_KEYS as COMMON_KEYS
from robin_pin.weld.files import INSPECTION_KEYS as INSPECTION_KEYS
from robin_pin.weld.files import INSPECTION_RANGES as INSPECTION_RANGES
from robin_pin.weld.files import KIND_KEYS as KIND_KEYS
from robin_pin.weld.files import WELD_KEYS as WELD_KEYS
from robin_pin.weld.files import WELD_RANGES as WELD_RANGES
from robin_pin.weld.files import (
    WeldScenario,
    load_weld_scenario,
    write_trajectory,
)
from robin_pin.weld.geometry import (
    KINDS,
    PATTERNS,
    Centreline,
    CircumferentialWeld,
    LongitudinalWeld,
    SaddleWeld,
    ScanPattern,
    Weld,
)
from robin_pin.weld.geometry import Geometry as Geometry
from robin_pin.weld.inspection import SETTINGS_RANGES as SETTINGS_RANGES
from robin_pin.weld.inspection import (
    Inspection,
    InspectionSettings,
    inspect_weld,
)
from robin_pin.weld.path import (
    WeldPath,
    plan_path,
    startup_path,
)
from robin_pin.weld.report import (
    format_report,
    inspection_report,
)
from robin_pin.weld.timing import (
    TimeLaw,
    heading_turn,
    time_law,
)
from robin_pin.weld.tracking import (
    PHASES,
    Tracking,
    follow,
)
from robin_pin.weld.tracking import PREDICTION_PERIOD as PREDICTION_PERIOD

__all__ = [
    "BAND_STATES",
    "CHAIN_FRAMES",
    "KINDS",
    "PATTERNS",
    "PHASES",
    "STATES",
    "Band",
    "BandCoverage",
    "Centreline",
    "CircumferentialWeld",
    "Clearances",
    "Coverage",
    "Inspection",
    "InspectionSettings",
    "LongitudinalWeld",
    "ProbeFootprint",
    "SaddleWeld",
    "ScanPattern",
    "TimeLaw",
    "Tracking",
    "Weld",
    "WeldPath",
    "WeldScenario",
    "band_coverage",
    "chain_clearances",
    "coverage",
    "follow",
    "footprint_cover",
    "format_report",
    "heading_turn",
    "inspect_weld",
    "inspection_report",
    "load_weld_scenario",
    "plan_path",
    "probe_footprint",
    "startup_path",
    "time_law",
    "weld_band",
    "write_trajectory",
]
