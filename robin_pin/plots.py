"""Plots of a JOG run (matplotlib, Agg canvas, no pyplot and no display needed).

- :func:`developed_view_figure`: the unrolled pipe surface, l across (one turn, -pi R to
  pi R) and z up, with the obstacle circles, the probe's path and the arm's projection
  (the extremal points P_i and the links between them, with the probe's heading) at a few
  instants;
- :func:`terms_figure`: against time, the smallest point and link clearances to the
  obstacles, the largest height error |h_i - h*| and the objective w(q) with its parts
  (eq. 23-30), optionally next to a second run (e.g. without the null-space term).

:func:`save_run_plots` writes both as PNG and SVG. Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from robin_pin.developed_view import developed_view, point_coordinates, wrap_l
from robin_pin.exceptions import ParameterError, RobinError
from robin_pin.jog import JogController, extremal_frames
from robin_pin.output import Batch, atomic_open, check_folder
from robin_pin.plant import Inlet
from robin_pin.runs import Run

__all__ = [
    "OBSTACLE_EDGE",
    "OBSTACLE_FILL",
    "arm_projection",
    "developed_view_figure",
    "objective_history",
    "save_figure",
    "save_run_plots",
    "terms_figure",
]

# the viewer's colours, so that the plot and the browser view read alike
SHEET = "#eef6ea"
OBSTACLE_FILL = "#d3c2e3"
OBSTACLE_EDGE = "#7b3fa0"
PATH = "#0b63ce"
WARN = "#e01b1b"
ARM_COLOURS = "Oranges"


def arm_projection(
    model: pin.Model,
    q: np.ndarray,
    radius: float,
    points: Sequence[str],
    probe: str = "ee",
    data: pin.Data | None = None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """(l, z) of the extremal points (P, 2), (l, z) of the probe (2,) and its heading alpha
    [rad] (nan when undefined) at configuration ``q``; l in (-pi R, pi R]."""
    data = model.createData() if data is None else data
    pin.framesForwardKinematics(model, data, q)
    origins = np.array([data.oMf[model.getFrameId(name)].translation for name in points])
    lz = point_coordinates(origins.reshape(-1, 3), radius)[:, :2]
    placement = data.oMf[model.getFrameId(probe)]
    try:
        f = developed_view(placement, radius)
        return lz, f[:2], float(f[3])
    except RobinError:
        l, z, _ = point_coordinates(placement.translation, radius)
        return lz, np.array([l, z]), math.nan


#: A probe displacement [m] between two rows beyond which the path is cut (a reset).
JUMP = 0.05


def _segments(l: np.ndarray, z: np.ndarray, radius: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """A path (l unwrapped) wrapped into one turn, split where it crosses the seam at +-pi R
    and where it jumps (a keyboard run's reset)."""
    lw = np.asarray(wrap_l(l, radius))
    seam = np.abs(np.diff(lw)) > math.pi * radius
    jump = np.hypot(np.diff(l), np.diff(z)) > JUMP
    jumps = np.flatnonzero(seam | jump) + 1
    return list(zip(np.split(lw, jumps), np.split(z, jumps), strict=True))


def _instants(times: np.ndarray, count: int) -> np.ndarray:
    targets = np.linspace(times[0], times[-1], count)
    return np.unique(np.clip(np.searchsorted(times, targets), 0, len(times) - 1))


def developed_view_figure(
    run: Run,
    model: pin.Model | pin.RobotWrapper,
    radius: float,
    obstacles: Sequence[Inlet] = (),
    *,
    points: Sequence[str] | None = None,
    probe: str = "ee",
    instants: int = 5,
    margin: float | None = None,
    title: str | None = None,
    width: float = 10.0,
    dpi: int = 100,
) -> Figure:
    """The developed view of ``run`` (the configurations ``run.q`` of ``model``).

    ``points``: the extremal frames (default: ROBIN's, :func:`robin_pin.jog.extremal_frames`);
    ``instants``: how many arm projections, evenly in time, first and last included;
    ``margin`` [m]: also draw each circle grown by the objective's margin (dashed);
    ``width`` [in] of the figure (its height follows the picture).
    """
    model = model.model if isinstance(model, pin.RobotWrapper) else model
    if run.q.ndim != 2 or run.q.shape[1] != model.nq:
        raise ParameterError(f"run.q has shape {run.q.shape}; the model has nq = {model.nq}")
    if instants < 1:
        raise ParameterError(f"instants must be >= 1, got {instants!r}")
    points = tuple(extremal_frames(model.nq) if points is None else points)
    data = model.createData()
    half = math.pi * radius
    fig = Figure(dpi=dpi, layout="constrained")
    ax = fig.add_subplot()

    # the probe path and the arm at a few instants
    probe_lz = np.array([arm_projection(model, q, radius, (), probe, data)[1] for q in run.q])
    # unwrap l so that the path is continuous, then cut it at the seam
    l_unwrapped = np.unwrap(probe_lz[:, 0] / radius) * radius
    for i, (l, z) in enumerate(_segments(l_unwrapped, probe_lz[:, 1], radius)):
        ax.plot(l, z, color=PATH, lw=1.6, zorder=4, label="probe path" if i == 0 else None)
    ax.plot(*probe_lz[0], "o", color=PATH, ms=6, zorder=6, label="start")
    ax.plot(*probe_lz[-1], "s", color=PATH, ms=6, zorder=6, label="end")

    chosen = _instants(run.times, instants)
    cmap = colormaps[ARM_COLOURS]
    z_parts = [probe_lz[:, 1]]
    for rank, k in enumerate(chosen):
        colour = cmap(0.45 + 0.5 * rank / max(len(chosen) - 1, 1))
        lz, p_lz, alpha = arm_projection(model, run.q[k], radius, points, probe, data)
        z_parts.append(lz[:, 1])
        # each link drawn from its start, the short way round the pipe
        ends = lz[:-1] + np.column_stack([wrap_l(np.diff(lz[:, 0]), radius), np.diff(lz[:, 1])])
        for start, end in zip(lz[:-1], ends, strict=True):
            ax.plot(*np.transpose([start, end]), color=colour, lw=2.2, zorder=5)
        ax.plot(lz[:, 0], lz[:, 1], "o", color=colour, ms=5, mec="black", mew=0.5, zorder=5)
        ax.plot([], [], "-o", color=colour, ms=4, label=f"arm at t = {run.times[k]:.1f} s")
        if math.isfinite(alpha):
            ax.annotate(
                "",
                xy=(p_lz[0] + 0.06 * math.cos(alpha), p_lz[1] + 0.06 * math.sin(alpha)),
                xytext=tuple(p_lz),
                arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.5},
                zorder=6,
            )

    for j, obstacle in enumerate(obstacles):
        for shift in (-2.0 * half, 0.0, 2.0 * half):
            centre = (float(wrap_l(obstacle.l, radius)) + shift, obstacle.z)
            if abs(centre[0]) - obstacle.radius > half:
                continue
            ax.add_patch(
                Circle(
                    centre,
                    obstacle.radius,
                    facecolor=OBSTACLE_FILL,
                    edgecolor=OBSTACLE_EDGE,
                    lw=1.5,
                    zorder=2,
                    label="obstacle (branch inlet)" if j == 0 and shift == 0.0 else None,
                )
            )
            if margin:
                ax.add_patch(
                    Circle(
                        centre,
                        obstacle.radius + margin,
                        fill=False,
                        edgecolor=OBSTACLE_EDGE,
                        lw=0.8,
                        ls="--",
                        zorder=2,
                        label="obstacle + margin" if j == 0 and shift == 0.0 else None,
                    )
                )
        z_parts.append(np.array([obstacle.z - obstacle.radius, obstacle.z + obstacle.radius]))

    z_all = np.concatenate(z_parts)
    pad = 0.08
    bottom, top = float(z_all.min()) - pad, float(z_all.max()) + pad
    ax.set_xlim(-half, half)
    ax.set_ylim(bottom, top)
    # the plot 70 % of the width (the legend beside it), its height to scale
    fig.set_size_inches(width, min(max(0.7 * width * (top - bottom) / (2 * half) + 1.0, 3.5), 12))
    ax.set_facecolor(SHEET)
    for grid_l in (-0.5 * half, 0.0, 0.5 * half):
        ax.axvline(grid_l, color="#b8c4b4", lw=0.6, zorder=1)
    ax.set_aspect("equal")
    ax.set_xlabel("l: arc length round the pipe [m] (seam at ±πR)")
    ax.set_ylabel("z: along the pipe [m]")
    ax.set_title(title or "Developed view of the pipe surface")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return fig


#: The parts of w drawn by :func:`terms_figure`: key of :func:`objective_history`, colour,
#: legend.
TERM_CURVES = (
    ("w2", "#2a9d3a", "w2 (heights)"),
    ("w_obstacles", OBSTACLE_EDGE, "w1 + w3 (obstacles)"),
    ("w4", "#7a4fb3", "w4 (links' heights)"),
)


def objective_history(run: Run, controller: JogController) -> dict[str, np.ndarray]:
    """w and its parts along ``run`` for the controller's objective: ``w`` (eq. 30 plus w4),
    ``w2`` (heights, eq. 23), ``w_obstacles`` = sum of w1 and w3 (eq. 25, 27) and ``w4``
    (the links' heights), (T,) each."""
    rows = []
    for q in run.q:
        terms = controller.objective_terms(q)
        rows.append((terms.value, terms.w2, float(terms.w1.sum() + terms.w3.sum()), terms.w4))
    w, w2, obstacles, w4 = np.array(rows).T
    return {"w": w, "w2": w2, "w_obstacles": obstacles, "w4": w4}


def terms_figure(
    run: Run,
    history: dict[str, np.ndarray] | None = None,
    *,
    compare: Run | None = None,
    compare_history: dict[str, np.ndarray] | None = None,
    margin: float | None = None,
    label: str | None = None,
    title: str | None = None,
    size: tuple[float, float] = (8.0, 7.0),
    dpi: int = 100,
) -> Figure:
    """Clearances, height error and (with ``history``, see :func:`objective_history`) the
    objective terms of ``run`` against time; ``compare`` is drawn dashed beside it.
    ``label`` names ``run`` in the legends (default: null-space on / off)."""
    panels = 3 if history is not None else 2
    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    axes = fig.subplots(panels, 1, sharex=True)
    runs = [(run, history, "-", "")]
    if compare is not None:
        runs.append((compare, compare_history, "--", " (compare)"))

    def name(r: Run, suffix: str) -> str:
        if label and not suffix:
            return label
        return ("null-space on" if r.optimize else "null-space off") + suffix

    ax = axes[0]
    for r, _, style, suffix in runs:
        ax.plot(r.times, r.point_clearance, style, color=PATH, label=f"points, {name(r, suffix)}")
        ax.plot(
            r.times, r.link_clearance, style, color="#e07b00", label=f"links, {name(r, suffix)}"
        )
    ax.axhline(0.0, color=WARN, lw=1.0, label="obstacle edge")
    if margin:
        ax.axhline(margin, color=WARN, lw=0.8, ls=":", label="margin")
    ax.set_ylabel("smallest clearance [m]")
    ax.legend(fontsize=7, loc="best")

    ax = axes[1]
    for r, _, style, suffix in runs:
        ax.plot(r.times, r.height_error, style, color="#2a9d3a", label=name(r, suffix))
    ax.set_ylabel("max |h_i - h*| [m]")
    ax.legend(fontsize=7, loc="best")

    if history is not None:
        ax = axes[2]
        for r, hist, style, suffix in runs:
            if hist is None:
                continue
            ax.plot(r.times, hist["w"], style, color="black", label=f"w, {name(r, suffix)}")
            for key, color, label in TERM_CURVES:
                ax.plot(r.times, hist[key], style, color=color, lw=1.0,
                        label=None if suffix else label)  # fmt: skip
        ax.set_ylabel("objective w(q)")
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or "Clearances and objective terms")
    return fig


def save_figure(fig: Figure, stem: str | Path, *, dpi: float | None = None) -> tuple[Path, Path]:
    """Write ``fig`` as ``stem``.png and ``stem``.svg (``dpi``: the figure's by default);
    returns the two paths. The PNG is drawn last, so that the figure's transforms then give
    its pixel positions. Each file is written atomically (:func:`robin_pin.output.atomic_open`:
    a temporary file renamed over the target, a symlink there replaced, not followed); when
    one fails the other is still written, then an :class:`OutputError` names the failure."""
    stem = Path(stem)
    # the suffixes are added, not substituted: a stem may hold a dot ("weld_1.5_view")
    png, svg = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".svg")
    options: dict[str, Any] = {} if dpi is None else {"dpi": dpi}
    batch = Batch()
    for path, kind, metadata in ((svg, "svg", {"Date": None}), (png, "png", {"Software": None})):

        def write(path=path, kind=kind, metadata=metadata) -> None:
            with atomic_open(path, "wb") as stream:
                fig.savefig(stream, format=kind, metadata=metadata, **options)

        batch.save(path, write)
    batch.check()
    return png, svg


def save_run_plots(
    run: Run,
    robot: pin.RobotWrapper,
    controller: JogController,
    obstacles: Sequence[Inlet],
    folder: str | Path,
    *,
    compare: Run | None = None,
    name: str = "",
    label: str | None = None,
) -> list[Path]:
    """Write ``developed_view`` and ``terms`` (.png and .svg) of ``run`` into ``folder``.

    ``controller``: the run's developed-view controller (its objective and pipe radius);
    ``compare``: a second run drawn in the time plot; ``name`` (the scenario's) goes into the
    titles, ``label`` names the run (default: null-space on / off). Returns the paths.
    """
    folder = check_folder(folder)
    batch = Batch()
    margin = controller.objective_function.margin
    title = f" - {name}" if name else ""
    state = label or ("null-space on" if run.optimize else "null-space off")
    figure = developed_view_figure(
        run,
        robot,
        controller.radius,
        obstacles,
        margin=margin,
        title=f"Developed view{title} ({state})",
    )
    paths = [folder / "developed_view.png", folder / "developed_view.svg"]
    batch.save(paths[:2], lambda: save_figure(figure, folder / "developed_view"))
    history = objective_history(run, controller)
    compare_history = None if compare is None else objective_history(compare, controller)
    figure = terms_figure(
        run,
        history,
        compare=compare,
        compare_history=compare_history,
        margin=margin,
        label=label,
        title=f"Clearances and objective terms{title}",
    )
    paths += [folder / "terms.png", folder / "terms.svg"]
    batch.save(paths[2:], lambda: save_figure(figure, folder / "terms"))
    batch.check()
    return paths
