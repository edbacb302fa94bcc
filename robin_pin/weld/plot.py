"""The plot of one inspection (:func:`inspection_figure`, :func:`plot_inspection`).

From the top:

- the developed view (l, z) [m]: the inlets (whole circles, every copy 2 pi R apart that
  meets the picture), the planned start-up move and probe path, the achieved probe path,
  the band beside the weld coloured by its coverage (:mod:`robin_pin.weld.band`) and the
  weld line coloured by its coverage (:mod:`robin_pin.weld.coverage`);
- the coverage map of the band, unrolled along the weld: station u across, offset v from
  the weld up [mm], with the weld line, the scan line of ``ee`` and the shares of each state;
- small multiples: the arm's chain and the probe footprint at a few instants (start, the
  start of the weld, evenly over the weld, the end), each in its own panel of the same
  extent as the developed view;
- against time: the tracking errors of l, z, h [mm] and of alpha [deg] on log axes ranged
  to the data and the tolerances (exact zeros cannot be drawn on a log axis: the legend
  counts them), and the clearances [mm]: the arm's developed-view clearance to the inlet
  circles and the 3D clearance of each body group at every control step.

Every line has a legend entry; the start-up move and transit arcs are shaded in time.
Matplotlib's Agg canvas, no pyplot: no display and no global state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import BoundaryNorm, ListedColormap, to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from matplotlib.patheffects import Normal, Stroke

from robin_pin.developed_view import point_coordinates, unwrap_l
from robin_pin.output import printable
from robin_pin.plots import OBSTACLE_EDGE, OBSTACLE_FILL, save_figure
from robin_pin.safety_report import CONTACT_DEPTH, GroupClearance
from robin_pin.weld.band import BAND_STATES, BandCoverage
from robin_pin.weld.clearances import CHAIN_FRAMES
from robin_pin.weld.coverage import STATES
from robin_pin.weld.inspection import Inspection
from robin_pin.weld.tracking import PHASES

__all__ = ["COLOURS", "LEGEND", "chain_points", "inspection_figure", "plot_inspection", "pose_rows"]

#: Colour of each coverage state (weld line and band).
COLOURS: dict[str, str] = {
    "inspected": "#2ca02c",
    "out_of_reach": "#ff7f0e",
    "blocked_arm": "#d62728",
    "blocked_inlet": "#8c8c8c",
    "not_covered": "#e377c2",
}
#: An inlet circle within this distance [m] of the paths, the band or the arm is drawn
#: whole; the developed view has this margin [m] round all that.
NEAR, MARGIN = 0.1, 0.04
#: The band in the developed view: its state colours lightened by this much white.
BAND_LIGHT = 0.45
PLANNED, ACHIEVED, ARM, SEAM = "#1f77b4", "black", "#c45a00", "#9a9a9a"
STARTUP_SHADE, TRANSIT_SHADE = "#e6e6e6", "#e8dcf2"
ERROR_COLOURS = {"l": "#1f77b4", "z": "#ff7f0e", "h": "#2ca02c", "alpha": "#d62728"}
GROUP_COLOURS = ("#c45a00", "#8c564b", "#1f77b4", "#17becf")
#: The weld line is outlined, so that it stands out on a band of the same colours.
OUTLINE = [Stroke(linewidth=6, foreground="black"), Normal()]
#: Where the legends go: beside their axes, outside them.
LEGEND: dict[str, Any] = {
    "loc": "upper left",
    "bbox_to_anchor": (1.01, 1.0),
    "fontsize": 7,
    "frameon": False,
}


def chain_points(model: pin.Model, q: np.ndarray, radius: float, near_l: float) -> np.ndarray:
    """(l, z) [m] of the chain frames (:data:`CHAIN_FRAMES`) at ``q``, l unwrapped link by
    link from the probe end, whose l is unwrapped next to ``near_l`` [m]."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    points = np.array(
        [
            point_coordinates(data.oMf[model.getFrameId(f)].translation, radius)[:2]
            for f in CHAIN_FRAMES
            if model.existFrame(f)
        ]
    )
    previous = near_l
    for i in range(len(points) - 1, -1, -1):
        points[i, 0] = float(unwrap_l(points[i, 0], previous, radius))
        previous = points[i, 0]
    return points


def pose_rows(phase: np.ndarray, count: int = 6) -> np.ndarray:
    """Rows of the small multiples: the first, the first on the weld, evenly over the weld
    and the last (``count`` in all, fewer when the rows are fewer)."""
    n = len(phase)
    on = np.flatnonzero(phase != PHASES.index("startup"))
    if not on.size:
        return np.unique(np.linspace(0, n - 1, count).round().astype(int))
    rows = np.concatenate([[0], np.linspace(on[0], n - 1, max(count - 1, 1))])
    return np.unique(rows.round().astype(int))


def _title_name(name: str, width: int = 60) -> str:
    """A weld's name for a plot title: one line, shortened, ``$`` not read as math."""
    name = printable(name)
    name = name if len(name) <= width else name[: width - 3] + "..."
    return name.replace("$", r"\$")


def _mm(value: float) -> str:
    """``value`` [m] in mm to 0.1 mm, without a sign on 0."""
    return f"{round(1e3 * value, 1) + 0.0:.1f}"


def _spans(mask: np.ndarray, times: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals [s] where ``mask`` holds (a row holds until the next one)."""
    out, edges = [], np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        out.append((float(times[a]), float(times[min(int(b), len(times) - 1)])))
    return out


def _shade(ax: Axes, inspection: Inspection, label: bool) -> None:
    """Shade the start-up move and the transit arcs of ``ax`` (a time axis)."""
    tr = inspection.tracking
    for phase, colour, text in (
        ("startup", STARTUP_SHADE, "start-up move (not inspecting)"),
        ("transit", TRANSIT_SHADE, "transit round an inlet (not inspecting)"),
    ):
        for k, (a, b) in enumerate(_spans(tr.phase == PHASES.index(phase), tr.times)):
            ax.axvspan(a, b, color=colour, lw=0, zorder=0, label=text if label and not k else None)


def _log_limits(curves: Sequence[np.ndarray], tolerance: float) -> tuple[float, float]:
    """Decades [lo, hi] that hold every positive value of ``curves`` and the tolerance."""
    values = np.concatenate([np.asarray(c, dtype=float).ravel() for c in curves] + [[tolerance]])
    positive = values[np.isfinite(values) & (values > 0.0)]
    lo = 10.0 ** math.floor(math.log10(float(positive.min())))
    hi = 10.0 ** math.ceil(math.log10(float(positive.max())) + 1e-9)
    return lo, max(hi, 10.0 * lo)


def _error_panel(
    ax: Axes, inspection: Inspection, curves: dict[str, np.ndarray], tolerance: float, what: str
) -> None:
    """``curves`` (name: values (T,)) against time on a log axis, with the tolerance."""
    times = inspection.tracking.times
    for name, values in curves.items():
        zeros = int(np.sum(values == 0.0))
        note = f" ({zeros} sample{'s' * (zeros != 1)} exactly 0, not drawn)" if zeros else ""
        ax.plot(
            times,
            np.where(values > 0.0, values, np.nan),
            lw=0.8,
            color=ERROR_COLOURS[name.split("_")[-1]],
            label=f"|e_{name}|{note}",
        )
    ax.axhline(tolerance, color="black", ls="--", lw=0.9, label=f"tolerance {tolerance:g} {what}")
    ax.set_yscale("log")
    ax.set_ylim(*_log_limits(list(curves.values()), tolerance))
    _shade(ax, inspection, label=True)
    _legend(ax)


def _inlet_copies(inspection: Inspection, box: np.ndarray) -> list[tuple[int, float, float, float]]:
    """(index, l, z, radius) of every copy (2 pi R apart) of every inlet whose circle meets
    ``box`` [[l_lo, z_lo], [l_hi, z_hi]] [m]."""
    period = 2.0 * math.pi * inspection.pipe_radius
    (lo, zlo), (hi, zhi) = box
    out = []
    for j, o in enumerate(inspection.obstacles):
        if not zlo - o.radius < o.z < zhi + o.radius:
            continue
        first = math.floor((lo - o.radius - o.l) / period)
        for k in range(first, math.ceil((hi + o.radius - o.l) / period) + 1):
            centre = o.l + k * period
            if lo - o.radius < centre < hi + o.radius:
                out.append((j, centre, o.z, o.radius))
    return out


def _extent(inspection: Inspection, chains: Sequence[np.ndarray]) -> np.ndarray:
    """[[l_lo, z_lo], [l_hi, z_hi]] [m] of the developed view: the paths, the band, the
    chains and every inlet circle that comes within :data:`NEAR` of them (or of a circle
    so taken), whole, plus a margin of :data:`MARGIN`: every circle that meets the picture
    is in it whole."""
    tr = inspection.tracking
    parts = [tr.achieved[:, :2], inspection.path.x[:, :2], inspection.startup.x[:, :2], *chains]
    if inspection.band is not None:
        band = inspection.band.band
        parts.append(np.column_stack([band.l.ravel(), band.z.ravel()]))
    points = np.concatenate(parts)
    box = np.array([points.min(axis=0), points.max(axis=0)])
    grow = np.array([[-1.0, -1.0], [1.0, 1.0]])
    for _ in range(len(inspection.obstacles) + 2):  # until no circle is added
        before = box.copy()
        for _, l, z, r in _inlet_copies(inspection, box + NEAR * grow):
            box[0] = np.minimum(box[0], [l - r, z - r])
            box[1] = np.maximum(box[1], [l + r, z + r])
        if np.array_equal(box, before):
            break
    return box + MARGIN * grow


def _legend(ax: Axes, handles: Sequence[Artist] | None = None, **options: Any) -> None:
    """The legend of ``ax`` beside it (:data:`LEGEND`), one entry per label."""
    if handles is None:
        handles = ax.get_legend_handles_labels()[0]
    unique: dict[str, Artist] = {}
    for handle in handles:
        unique.setdefault(str(handle.get_label()), handle)
    ax.legend(handles=list(unique.values()), **{**LEGEND, **options})


def _sheet(ax: Axes, inspection: Inspection, box: np.ndarray, names: bool) -> None:
    """The inlets (``names``: their names written in them), the seams at l = +-pi R (+
    turns) and the limits of a developed view."""
    for j, l, z, r in _inlet_copies(inspection, box):
        ax.add_patch(
            Circle(
                (l, z),
                r,
                facecolor=OBSTACLE_FILL,
                edgecolor=OBSTACLE_EDGE,
                lw=1.0,
                zorder=1,
                label="inlet circle (branch)",
            )
        )
        if names:
            ax.text(l, z, f"inlet {j}", ha="center", va="center", fontsize=8, zorder=6)
    period = 2.0 * math.pi * inspection.pipe_radius
    for k in range(math.floor(box[0, 0] / period), math.ceil(box[1, 0] / period) + 1):
        seam = (k + 0.5) * period
        if box[0, 0] < seam < box[1, 0]:
            ax.axvline(
                seam,
                color=SEAM,
                lw=0.8,
                ls=":",
                zorder=0,
                label="seam l = ±πR (+ turns)",
            )
    ax.set_xlim(box[0, 0], box[1, 0])
    ax.set_ylim(box[0, 1], box[1, 1])
    ax.set_aspect("equal", adjustable="box")


def _band_corners(band: BandCoverage, inspection: Inspection) -> tuple[np.ndarray, np.ndarray]:
    """(l, z) (U + 1, V + 1) [m] of the band's cell corners."""
    b = band.band
    line = inspection.centreline()
    u = np.linspace(0.0, b.length, len(b.u) + 1)
    v = np.linspace(b.v_min, b.v_max, len(b.v) + 1)
    l0, z0, t = line.at(u)
    return (
        l0[:, None] + v[None, :] * np.sin(t)[:, None],
        z0[:, None] - v[None, :] * np.cos(t)[:, None],
    )


def _state_map(light: float = 0.0) -> tuple[ListedColormap, BoundaryNorm]:
    """The band states' colours, mixed with ``light`` (0 .. 1) of white, and their norm."""
    colours = [(1.0 - light) * np.array(to_rgb(COLOURS[s])) + light for s in BAND_STATES]
    cmap = ListedColormap(colours)
    return cmap, BoundaryNorm(np.arange(len(BAND_STATES) + 1) - 0.5, len(BAND_STATES))


def _weld_line(ax: Axes, inspection: Inspection, u_axis: bool) -> None:
    """The weld line coloured by its coverage: in (l, z), or at v = 0 in (u [mm], v [mm])."""
    cov = inspection.coverage
    if u_axis:
        x, y = 1e3 * cov.edges, np.zeros_like(cov.edges)
    else:
        x, y, _ = inspection.centreline().at(cov.edges)
    segments = np.stack([np.column_stack([x[:-1], y[:-1]]), np.column_stack([x[1:], y[1:]])], 1)
    colours = [COLOURS[STATES[s]] for s in cov.state]
    # matplotlib's stubs take a sequence of segments, not an (N, 2, 2) array (which it accepts)
    lines = LineCollection(segments, colors=colours, linewidths=4, zorder=3)  # type: ignore[arg-type]
    lines.set_path_effects(OUTLINE)
    ax.add_collection(lines)


def _developed_view(ax: Axes, inspection: Inspection, box: np.ndarray) -> None:
    tr = inspection.tracking
    _sheet(ax, inspection, box, names=True)
    band = inspection.band
    cmap, norm = _state_map(BAND_LIGHT)
    if band is not None:
        l, z = _band_corners(band, inspection)
        ax.pcolormesh(
            l,
            z,
            band.state,
            cmap=cmap,
            norm=norm,
            zorder=2,
            rasterized=True,
            shading="flat",
            antialiased=False,
            linewidth=0,
        )
    startup = tr.phase == PHASES.index("startup")
    ax.plot(
        *inspection.startup.x[:, :2].T,
        "--",
        color=PLANNED,
        lw=1.0,
        zorder=4,
        label="start-up move (planned)",
    )
    ax.plot(
        *inspection.path.x[:, :2].T,
        "-",
        color=PLANNED,
        lw=1.0,
        zorder=4,
        label="probe path of ee (planned)",
    )
    ax.plot(
        *tr.achieved[startup, :2].T,
        ":",
        color=ACHIEVED,
        lw=0.8,
        zorder=5,
        label="start-up move (achieved)",
    )
    ax.plot(
        *tr.achieved[~startup, :2].T,
        "-",
        color=ACHIEVED,
        lw=0.6,
        zorder=5,
        label="probe path of ee (achieved)",
    )
    _weld_line(ax, inspection, u_axis=False)
    handles, _ = ax.get_legend_handles_labels()
    fractions = inspection.coverage.fractions()
    handles += [
        Line2D(
            [],
            [],
            color=COLOURS[s],
            lw=4,
            label=f"weld line: {s} {fractions[s]:.1%}",
            path_effects=OUTLINE,
        )
        for s in STATES
    ]
    if band is not None:
        handles.append(Patch(color=cmap(0), label="band beside the weld (colours: the map below)"))
    _legend(ax, handles)
    ax.set_xlabel("l = R atan2(y, x) [m] (unwrapped)")
    ax.set_ylabel("z [m]")


def _coverage_map(ax: Axes, inspection: Inspection) -> None:
    """The band in (u, v) [mm], the weld line at v = 0 and the scan line of ee."""
    band = inspection.band
    assert band is not None
    b, weld = band.band, inspection.weld
    cmap, norm = _state_map()
    u = 1e3 * np.linspace(0.0, b.length, len(b.u) + 1)
    v = 1e3 * np.linspace(b.v_min, b.v_max, len(b.v) + 1)
    ax.pcolormesh(
        u, v, band.state.T, cmap=cmap, norm=norm, rasterized=True, shading="flat", linewidth=0
    )
    fractions = band.fractions()
    handles: list[Line2D | Patch] = [
        Patch(color=COLOURS[s], label=f"band: {s} {fractions[s]:.1%}") for s in BAND_STATES
    ]
    width = b.v_max - b.v_min
    lo, hi = b.v_min, b.v_max
    if min(abs(b.v_min), abs(b.v_max)) <= 3.0 * width or b.v_min <= 0.0 <= b.v_max:
        _weld_line(ax, inspection, u_axis=True)
        handles.append(
            Line2D(
                [],
                [],
                color=COLOURS["inspected"],
                lw=4,
                label="weld line (v = 0), its coverage colours",
                path_effects=OUTLINE,
            )
        )
        lo, hi = min(lo, 0.0), max(hi, 0.0)
    scan = 1e3 * weld.standoff
    label = "scan line of ee (v = standoff)"
    if weld.pattern.kind == "raster":
        label = "raster centre line of ee (v = standoff)"
    ax.axhline(scan, color=PLANNED, ls="--", lw=0.9, label=label)
    handles.append(Line2D([], [], color=PLANNED, ls="--", lw=0.9, label=label))
    pad = 0.08 * (hi - lo)
    ax.set_xlim(u[0], u[-1])
    ax.set_ylim(1e3 * (lo - pad), 1e3 * (hi + pad))
    f = band.footprint
    du, dv = (1e3 * c for c in b.resolution)
    ax.set_title(
        f"coverage of the band v = {_mm(b.v_min)} .. {_mm(b.v_max)} mm by the probe "
        f"footprint ({1e3 * (f.far - f.near):.0f} mm along the heading x "
        f"{2e3 * f.half_width:.0f} mm; cells {du:.2f} x {dv:.2f} mm)",
        fontsize=9,
    )
    _legend(ax, handles)
    ax.set_xlabel("u: station along the weld [mm]")
    ax.set_ylabel("v: offset from the weld\nto the stand-off side [mm]")


def _pose_panel(
    ax: Axes, inspection: Inspection, model: pin.Model, row: int, box: np.ndarray, legend: bool
) -> None:
    tr, radius = inspection.tracking, inspection.pipe_radius
    _sheet(ax, inspection, box, names=False)
    ax.plot(
        *inspection.path.x[:, :2].T,
        "-",
        color=PLANNED,
        lw=0.6,
        alpha=0.5,
        zorder=2,
        label="probe path (planned)",
    )
    chain = chain_points(model, tr.q[row], radius, tr.achieved[row, 0])
    ax.plot(*chain.T, "-o", color=ARM, lw=1.4, ms=2.5, zorder=4, label="arm (chain frames)")
    band = inspection.band
    if band is not None:
        corners = band.footprint.corners(*tr.achieved[row, [0, 1, 3]])[0]
        ax.add_patch(
            Polygon(
                corners,
                closed=True,
                facecolor=PLANNED,
                edgecolor="black",
                lw=0.5,
                zorder=5,
                label="probe footprint",
            )
        )
    phase = PHASES[int(tr.phase[row])]
    ax.set_title(f"t = {tr.times[row]:.1f} s ({phase})", fontsize=8)
    ax.tick_params(labelsize=6)
    if legend:
        _legend(ax, fontsize=6)


def _clearance_panel(ax: Axes, inspection: Inspection) -> None:
    tr = inspection.tracking
    ax.plot(
        tr.times,
        1e3 * inspection.clearances.minimum,
        color=OBSTACLE_EDGE,
        lw=0.9,
        label="arm to the inlet circles (developed view)",
    )
    if np.all(np.isfinite(tr.clearance)):
        names = {
            "arm": "arm",
            "holder": "probe holder",
            "probe": "probe (not the pipe)",
            "contact": "probe face to the main pipe",
        }
        for k, (field, colour) in enumerate(
            zip(GroupClearance._fields, GROUP_COLOURS, strict=True)
        ):
            ax.plot(
                tr.times,
                1e3 * tr.clearance[:, k],
                color=colour,
                lw=0.7,
                label=f"3D, every step: {names[field]}",
            )
        ax.axhline(
            -1e3 * CONTACT_DEPTH,
            color="black",
            ls=":",
            lw=0.8,
            label=f"deepest allowed probe contact (-{1e3 * CONTACT_DEPTH:g} mm)",
        )
    ax.axhline(0.0, color="black", lw=0.8, label="touching (0)")
    _shade(ax, inspection, label=False)
    # linear to 10 mm, where the small clearances that matter are, logarithmic beyond
    ax.set_yscale("symlog", linthresh=10.0)
    low = [inspection.clearances.minimum.min()]
    if np.all(np.isfinite(tr.clearance)):
        low.append(tr.clearance.min())
    ax.set_ylim(bottom=min(1e3 * min(low), -1e3 * CONTACT_DEPTH) - 1.0)
    ax.set_ylabel("clearance [mm]\n(linear below 10 mm)")
    _legend(ax)


def inspection_figure(
    inspection: Inspection, model: pin.Model, *, poses: int = 6, width: float = 12.0, dpi: int = 120
) -> Figure:
    """The figure of ``inspection`` (module doc) for the robot ``model``: ``poses`` small
    multiples of the arm (3 a row), ``width`` [in]."""
    tr = inspection.tracking
    rows = pose_rows(tr.phase, poses)
    chains = [chain_points(model, tr.q[i], inspection.pipe_radius, tr.achieved[i, 0]) for i in rows]
    box = _extent(inspection, chains)
    aspect = float((box[1, 1] - box[0, 1]) / (box[1, 0] - box[0, 0]))
    columns = 3 if aspect < 0.6 else 6  # tall panels in one row
    lines = math.ceil(len(rows) / columns)
    view_h = min(max(0.66 * width * aspect, 2.5), 6.0)
    pose_h = min(max(0.9 * width / columns * aspect, 1.2), 4.0)
    mapped = int(inspection.band is not None)  # the coverage map's row
    heights = [view_h, *[2.0] * mapped, *[pose_h] * lines, 2.0, 1.6, 2.0]
    fig = Figure(figsize=(width, sum(heights) + 0.6), dpi=dpi, layout="constrained")
    grid = fig.add_gridspec(len(heights), columns, height_ratios=heights)
    ax = fig.add_subplot(grid[0, :])
    _developed_view(ax, inspection, box)
    report_e = np.abs(tr.error[tr.phase == PHASES.index("inspect")])
    e_max = report_e.max(axis=0) if len(report_e) else np.zeros(4)
    weld = inspection.weld
    ax.set_title(
        f"{_title_name(weld.name)}: {weld.kind}, {weld.pattern.kind}, heading "
        f"{math.degrees(weld.heading):g} deg from the weld, stand-off {1e3 * weld.standoff:g} mm"
        f"\nwhile inspecting: max error {1e3 * e_max[:3].max():.3g} mm, "
        f"{math.degrees(e_max[3]):.3g} deg; min arm clearance (developed view) "
        f"{1e3 * inspection.clearances.minimum.min():.1f} mm",
        fontsize=10,
    )
    if inspection.band is not None:
        _coverage_map(fig.add_subplot(grid[1, :]), inspection)
    for k, row in enumerate(rows):
        panel = fig.add_subplot(grid[1 + mapped + k // columns, k % columns])
        _pose_panel(panel, inspection, model, int(row), box, legend=k == columns - 1)
    e = np.abs(tr.error)
    axe = fig.add_subplot(grid[1 + mapped + lines, :])
    _error_panel(
        axe,
        inspection,
        {n: 1e3 * e[:, i] for i, n in enumerate("lzh")},
        1e3 * inspection.settings.position_tolerance,
        "mm",
    )
    axe.set_ylabel("position error [mm]")
    axa = fig.add_subplot(grid[2 + mapped + lines, :], sharex=axe)
    _error_panel(
        axa,
        inspection,
        {"alpha": np.degrees(e[:, 3])},
        math.degrees(inspection.settings.heading_tolerance),
        "deg",
    )
    axa.set_ylabel("heading error [deg]")
    axc = fig.add_subplot(grid[3 + mapped + lines, :], sharex=axe)
    _clearance_panel(axc, inspection)
    axc.set_xlabel("time [s]")
    return fig


def plot_inspection(inspection: Inspection, model: pin.Model, stem: str | Path) -> list[Path]:
    """The plot of an inspection as ``stem``.png and ``stem``.svg (written atomically, the
    suffixes added to the stem: a weld's name may hold a dot); returns the two paths."""
    png, svg = save_figure(inspection_figure(inspection, model), stem)
    return [png, svg]
