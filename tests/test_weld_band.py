"""Issue 14, item 3: the coverage of the band beside a weld by the probe's footprint, checked
against independent computations at seeded random cases (a brute-force point-in-polygon
test, importance-sampled Monte Carlo areas, and the probe body in 3D through the D-H product
of tests/reference.py), and the plot of an inspection: every line labelled, nothing clipped,
the log axes ranged to the data and the tolerances, the arm in small multiples."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.image import imread
from matplotlib.patches import Circle
from matplotlib.path import Path as MplPath
from reference import developed_view_reference, dh_forward

import robin_pin
from robin_pin.plots import save_figure
from robin_pin.weld import (
    BAND_STATES,
    BandCoverage,
    CircumferentialWeld,
    LongitudinalWeld,
    ProbeFootprint,
    SaddleWeld,
    ScanPattern,
    Weld,
    footprint_cover,
    format_report,
    inspect_weld,
    inspection_report,
    probe_footprint,
    weld_band,
    write_trajectory,
)
from robin_pin.weld import plot as weld_plot

NOT_COVERED = BAND_STATES.index("not_covered")


# -- the footprint ----------------------------------------------------------------------------
@pytest.mark.parametrize("L7", [None, 0.14])
def test_footprint_is_the_probe_of_the_urdf(L7):
    """robin.urdf.xacro: a probe cylinder of length 0.3 L7 and diameter 0.4 L7 in front of ee."""
    robot = robin_pin.load("full") if L7 is None else robin_pin.load("full", L7=L7)
    L7 = robin_pin.default_parameters()["L7"] if L7 is None else L7
    f = probe_footprint(robot)
    assert (f.near, f.far, f.half_width) == pytest.approx((0.0, 0.3 * L7, 0.2 * L7), abs=1e-12)


def _corners(f: ProbeFootprint, l: float, z: float, alpha: float) -> np.ndarray:
    """The footprint polygon (4, 2), written out with a rotation matrix."""
    rotation = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])
    local = np.array(
        [[f.near, -f.half_width], [f.far, -f.half_width], [f.far, f.half_width],
         [f.near, f.half_width]]
    )  # fmt: skip
    return np.array([l, z]) + local @ rotation.T


def _brute_force(points, f, poses, states, radius, none=NOT_COVERED):
    """Best state of the footprints containing each point (l periodic): matplotlib's
    point-in-polygon on each footprint, the points moved by -1, 0, +1 turns."""
    period = 2.0 * math.pi * radius
    best = np.full(len(points), 10**9)
    for (l, z, alpha), state in zip(poses, states, strict=True):
        polygon = MplPath(_corners(f, l, z, alpha))
        inside = np.zeros(len(points), bool)
        for k in (-1, 0, 1):
            inside |= polygon.contains_points(points + np.array([k * period, 0.0]))
        best[inside] = np.minimum(best[inside], state)
    return np.where(best == 10**9, none, best)


def _random_footprint(rng) -> ProbeFootprint:
    near = rng.uniform(-0.02, 0.02)
    return ProbeFootprint(near, near + rng.uniform(0.005, 0.05), rng.uniform(0.003, 0.03))


@pytest.mark.parametrize("seed", range(12))
def test_footprint_cover_agrees_with_a_point_in_polygon_test(seed):
    rng = np.random.default_rng(1400 + seed)
    radius = rng.uniform(0.08, 0.5)
    f = _random_footprint(rng)
    n = int(rng.integers(1, 300))
    # a random walk of probe poses; every third case starts at the seam l = +-pi R
    start = math.pi * radius * (1.0 if seed % 3 == 0 else rng.uniform(-1, 1))
    steps = rng.normal(0.0, 0.004, size=(n, 2))
    lz = np.array([start, rng.uniform(-0.5, 0.5)]) + np.cumsum(steps, axis=0)
    alpha = rng.uniform(-math.pi, math.pi) + np.cumsum(rng.normal(0.0, 0.05, n))
    states = rng.integers(0, 4, n)
    # points round the poses, l wrapped into one turn as a band's l may be
    lo, hi = lz.min(axis=0) - 0.08, lz.max(axis=0) + 0.08
    points = rng.uniform(lo, hi, size=(4000, 2))
    points[::2, 0] = (points[::2, 0] + math.pi * radius) % (2 * math.pi * radius) - math.pi * radius
    got = footprint_cover(points[:, 0], points[:, 1], f, lz[:, 0], lz[:, 1], alpha, states, radius,
                          none=NOT_COVERED)  # fmt: skip
    expected = _brute_force(points, f, np.column_stack([lz, alpha]), states, radius)
    np.testing.assert_array_equal(got, expected)
    assert 0 < np.sum(expected < NOT_COVERED) < len(points)  # the case tests something


# -- the band --------------------------------------------------------------------------------
def _random_weld(rng, kind: str, radius: float) -> Weld:
    heading = rng.uniform(-math.pi, math.pi)
    if kind == "longitudinal":
        z0 = rng.uniform(-0.5, 0.5)
        geometry = LongitudinalWeld(rng.uniform(-0.5, 0.5), z0, z0 + rng.uniform(0.05, 0.4))
    elif kind == "circumferential":
        geometry = CircumferentialWeld(rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0))
    else:
        geometry = SaddleWeld(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                              rng.uniform(0.2, 0.7) * radius, rng.uniform(-180, 180))  # fmt: skip
    raster = rng.random() < 0.5
    pattern = ScanPattern("raster", rng.uniform(0.01, 0.06), 0.01) if raster else ScanPattern()
    return Weld("w", geometry, pattern, heading=heading, standoff=rng.uniform(-0.05, 0.05))


def _band_samples(rng, weld: Weld, radius: float, v_min: float, v_max: float, n: int):
    """n points (l, z) drawn uniformly in the band's (theta or u, v) rectangle and their
    area weights |dP/dtheta x dP/dv| (numerical), from the weld's own equations: for a saddle
    the normal is the gradient of (z - z0)^2 + R^2 sin^2((l - l0)/R) - r^2, outwards."""
    g = weld.geometry
    v = rng.uniform(v_min, v_max, n)
    if isinstance(g, LongitudinalWeld):
        u = rng.uniform(0.0, g.z_end - g.z_start, n)
        return np.column_stack([g.l + v, g.z_start + u]), np.ones(n)
    if isinstance(g, CircumferentialWeld):
        u = rng.uniform(0.0, 2 * math.pi * radius, n)
        return np.column_stack([g.l_start + u, g.z - v]), np.ones(n)
    theta = rng.uniform(0.0, 2 * math.pi, n)
    k = g.branch_radius / radius

    def point(theta, v):
        l = g.l + radius * np.arcsin(k * np.cos(theta))
        z = g.z + g.branch_radius * np.sin(theta)
        grad = np.stack([radius * np.sin(2 * (l - g.l) / radius), 2 * (z - g.z)], axis=-1)
        normal = grad / np.linalg.norm(grad, axis=-1, keepdims=True)
        return np.column_stack([l, z]) + v[:, None] * normal

    h = 1e-6
    d_theta = (point(theta + h, v) - point(theta - h, v)) / (2 * h)
    d_v = (point(theta, v + h) - point(theta, v - h)) / (2 * h)
    weight = np.abs(d_theta[:, 0] * d_v[:, 1] - d_theta[:, 1] * d_v[:, 0])
    return point(theta, v), weight


@pytest.mark.parametrize("seed", range(9))
def test_band_coverage_agrees_with_monte_carlo(seed):
    rng = np.random.default_rng(2400 + seed)
    kind = ("longitudinal", "circumferential", "saddle")[seed % 3]
    radius = rng.uniform(0.1, 0.4)
    weld = _random_weld(rng, kind, radius)
    if kind == "saddle":  # the band outside the weld, where the normal offsets do not cross
        weld = dataclasses.replace(
            weld, pattern=ScanPattern("raster", 0.02, 0.01), standoff=rng.uniform(0.012, 0.05)
        )
    line = weld.geometry.centreline(radius, 5e-4)
    width = weld.pattern.band_width or 0.03
    near = rng.uniform(-0.5, 0.5) * width
    f = ProbeFootprint(near, near + rng.uniform(0.2, 1.0) * width, rng.uniform(0.1, 0.5) * width)
    band = weld_band(weld, line, f, resolution=5e-4)
    # probe poses at random over a window of the band, some not inspecting (state 1)
    width = band.v_max - band.v_min
    span = min(line.length, 20 * width) * rng.uniform(0.3, 0.7)
    start = rng.uniform(0.0, line.length - span)
    window = (band.u >= start) & (band.u <= start + span)
    cells = np.column_stack([band.l[window].ravel(), band.z[window].ravel()])
    footprint_area = (f.far - f.near) * 2 * f.half_width
    n = int(np.clip(span * width / footprint_area * rng.uniform(0.5, 2.0), 20, 400))
    pick = cells[rng.integers(0, len(cells), n)] + rng.normal(0.0, 0.2 * width, (n, 2))
    alpha = rng.uniform(-math.pi, math.pi, n)
    states = (rng.random(n) < 0.3).astype(int)
    state = footprint_cover(band.l.ravel(), band.z.ravel(), f, pick[:, 0], pick[:, 1], alpha,
                            states, radius, none=NOT_COVERED)  # fmt: skip
    fractions = BandCoverage(band, state.reshape(band.l.shape), f).fractions()

    points, weight = _band_samples(rng, weld, radius, band.v_min, band.v_max, 60_000)
    mc = _brute_force(points, f, np.column_stack([pick, alpha]), states, radius)
    if kind == "saddle":
        area = weight.mean() * 2 * math.pi * width
        assert float(band.area.sum()) == pytest.approx(area, rel=5e-3)
    else:
        assert float(band.area.sum()) == pytest.approx(line.length * width, rel=1e-9)
    for i, name in enumerate(("inspected", "out_of_reach")):
        share = float(np.sum(weight[mc == i]) / weight.sum())
        assert fractions[name] == pytest.approx(share, abs=0.012), (name, fractions, share)
    share = float(np.sum(weight[mc == NOT_COVERED]) / weight.sum())
    assert fractions["not_covered"] == pytest.approx(share, abs=0.012)
    assert 0.02 < share < 0.98  # neither empty nor full: the case tests something


def test_band_cells_inside_an_inlet_are_blocked(welds, robot):
    """A weld whose band runs into inlet 1: its cells inside the circle are blocked_inlet
    (no pipe wall there), the rest inspected or not covered."""
    weld = Weld("into_inlet_1", LongitudinalWeld(0.10, 0.47, 0.60), heading=-math.pi / 2)
    settings = dataclasses.replace(welds.settings, clearance_3d_period=0)
    inspection = inspect_weld(welds.scenario, weld, robot, settings)
    band = inspection.band.band
    inlet = welds.scenario.obstacles[1]
    inside = np.hypot(band.l - inlet.l, band.z - inlet.z) <= inlet.radius
    assert inside.any()
    state = inspection.band.state
    assert np.all(state[inside] == BAND_STATES.index("blocked_inlet"))
    assert not np.any(state[~inside] == BAND_STATES.index("blocked_inlet"))
    report = inspection_report(inspection)
    assert report["coverage"]["band"]["blocked_inlet_fraction"] == pytest.approx(
        float(band.area[inside].sum() / band.area.sum())
    )
    assert not report["ok"]


# -- an inspection: the band against the probe body in 3D --------------------------------------
@pytest.fixture(scope="module")
def robot(welds):
    return welds.scenario.load_robot()


@pytest.fixture(scope="module")
def gappy(welds, robot):
    """The shipped seam rastered over a 50 mm band in strokes 50 mm apart: the 40 mm wide
    footprint leaves gaps between the strokes."""
    seam = welds.weld("seam")
    weld = dataclasses.replace(seam, name="gappy", pattern=ScanPattern("raster", 0.05, 0.05))
    settings = dataclasses.replace(welds.settings, clearance_3d_period=0)
    return inspect_weld(welds.scenario, weld, robot, settings)


def _csv_columns(path):
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    return {name: [row[i] for row in rows[1:]] for i, name in enumerate(rows[0])}


def test_band_coverage_of_an_inspection_agrees_with_the_probe_body_in_3d(gappy, welds, tmp_path):
    """The inspecting rows of the CSV through the D-H product: a surface point is under the
    probe when its offset from ee, in the tangent plane at ee, lies along z_e within the
    probe's 0 .. 0.3 L7 and across within 0.2 L7 (robin.urdf.xacro)."""
    write_trajectory(gappy, tmp_path / "t.csv")
    cols = _csv_columns(tmp_path / "t.csv")
    q = np.column_stack([np.array(cols[f"joint_{i}"], dtype=float) for i in range(1, 14)])
    rows = np.flatnonzero(np.array(cols["phase"]) == "inspect")
    params = {**robin_pin.default_parameters(), **welds.scenario.robot_parameters}
    R, L7 = welds.scenario.pipe_radius, params["L7"]
    origins, heads, sides = [], [], []
    for i in rows:
        ee = dh_forward("full", params, q[i])[1]
        x = developed_view_reference(ee, R)
        assert abs(x[4]) < 1e-6  # the probe flat on the surface (tilt 0)
        radial = np.array([*ee[:2, 3], 0.0]) / np.hypot(*ee[:2, 3])
        origins.append(ee[:3, 3])
        heads.append(ee[:3, 2])
        sides.append(np.cross(radial, ee[:3, 2]))
    origins, heads, sides = np.array(origins), np.array(heads), np.array(sides)
    # the band: the seam at l = -0.45, its right-hand normal +l; z from 0.2 to 0.4
    rng = np.random.default_rng(14)
    n = 40_000
    l = -0.45 + rng.uniform(-0.025, 0.025, n)
    z = rng.uniform(0.20, 0.40, n)
    surface = np.column_stack([R * np.cos(l / R), R * np.sin(l / R), z])
    order = np.argsort(z)
    covered = np.zeros(n, bool)
    reach = math.hypot(0.3 * L7, 0.2 * L7) + 1e-3
    for o, f, g in zip(origins, heads, sides, strict=True):
        a, b = np.searchsorted(z[order], [o[2] - reach, o[2] + reach])
        near = order[a:b]
        d = surface[near] - o
        along, across = d @ f, d @ g
        covered[near] |= (along >= 0.0) & (along <= 0.3 * L7) & (np.abs(across) <= 0.2 * L7)
    band = inspection_report(gappy)["coverage"]["band"]
    assert (band["v_min_m"], band["v_max_m"]) == pytest.approx((-0.025, 0.025))
    assert band["inspected_fraction"] == pytest.approx(covered.mean(), abs=0.01)
    assert 0.7 < covered.mean() < 0.95  # the gaps are there
    assert band["not_covered_fraction"] == pytest.approx(1.0 - covered.mean(), abs=0.01)


def test_report_has_the_band_and_a_gap_in_it_is_not_ok(gappy):
    report = inspection_report(gappy)
    band = report["coverage"]["band"]
    assert sum(band[f"{s}_fraction"] for s in BAND_STATES) == pytest.approx(1.0)
    assert band["footprint_m"] == pytest.approx({"near": 0.0, "far": 0.03, "width": 0.04})
    assert report["coverage"]["inspected_fraction"] == 1.0 and report["tolerance"]["met"]
    assert not report["ok"]  # the weld line is inspected, the band is not all covered
    assert "band coverage (probe footprint 30 x 40 mm over v = -25.0 .. 25.0 mm" in (
        format_report(report)
    )


# -- the plot --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def figure(gappy, robot, tmp_path_factory):
    fig = weld_plot.inspection_figure(gappy, robot.model)
    png, _ = save_figure(fig, tmp_path_factory.mktemp("plot") / "gappy")
    return fig, imread(png)


def _axes(fig, ylabel: str):
    (ax,) = [a for a in fig.axes if a.get_ylabel().startswith(ylabel)]
    return ax


def test_every_line_of_the_plot_is_in_a_legend(figure):
    fig, _ = figure
    legends = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts}
    lines = [line for ax in fig.axes for line in ax.get_lines()]
    assert len(lines) >= 20  # the paths, 6 arms, 4 errors, 5 clearances and their limits
    for line in lines:
        assert line.get_label() in legends, line.get_label()
    assert {"tolerance 0.1 mm", "tolerance 0.5 deg"} <= legends


def test_nothing_is_clipped(figure, gappy):
    fig, _ = figure
    canvas = FigureCanvasAgg(fig)  # the PNG's canvas
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    texts = [t for ax in fig.axes for t in (*ax.texts, ax.title, ax.xaxis.label, ax.yaxis.label)]
    texts += [t for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
    for text in texts:
        if not text.get_text():
            continue
        extent = text.get_window_extent(renderer)
        assert extent.x0 >= box.x0 - 1 and extent.x1 <= box.x1 + 1, text.get_text()
        assert extent.y0 >= box.y0 - 1 and extent.y1 <= box.y1 + 1, text.get_text()
    view = _axes(fig, "z [m]")
    (x0, x1), (y0, y1) = view.get_xlim(), view.get_ylim()
    circles = [p for p in view.patches if isinstance(p, Circle)]
    for c in circles:  # whole circles
        (l, z), r = c.center, c.radius
        assert x0 <= l - r and l + r <= x1 and y0 <= z - r and z + r <= y1
    # each inlet near the probe's path is drawn, with its name inside the axes
    achieved = gappy.tracking.achieved[:, :2]
    for j, inlet in enumerate(gappy.obstacles):
        if np.hypot(*(achieved - [inlet.l, inlet.z]).T).min() - inlet.radius < 0.1:
            assert any(np.allclose(c.center, (inlet.l, inlet.z)) for c in circles), j
            (name,) = [t for t in view.texts if t.get_text() == f"inlet {j}"]
            inside = view.get_window_extent(renderer)
            extent = name.get_window_extent(renderer)
            assert inside.x0 <= extent.x0 and extent.x1 <= inside.x1
            assert inside.y0 <= extent.y0 and extent.y1 <= inside.y1


def test_log_axes_are_ranged_to_the_data_and_the_tolerance(figure, gappy):
    fig, _ = figure
    e = np.abs(gappy.tracking.error)
    for label, data, tolerance in (
        ("position error", 1e3 * e[:, :3], 1e3 * gappy.settings.position_tolerance),
        ("heading error", np.degrees(e[:, 3:]), math.degrees(gappy.settings.heading_tolerance)),
    ):
        ax = _axes(fig, label)
        assert ax.get_yscale() == "log"
        lo, hi = ax.get_ylim()
        smallest = data[data > 0].min()
        largest = max(data.max(), tolerance)
        assert lo <= smallest < 10 * lo, (label, lo, smallest)
        assert largest <= hi <= 10 * largest, (label, hi, largest)
        assert lo < 1e-9  # below where the old plot clipped the errors
        drawn = np.concatenate([line.get_ydata() for line in ax.get_lines()[: data.shape[1]]])
        assert np.nanmin(drawn) == pytest.approx(smallest)


def test_the_arm_is_drawn_in_small_multiples_through_independent_kinematics(figure, gappy, welds):
    fig, _ = figure
    view = _axes(fig, "z [m]")
    assert not [line for line in view.get_lines() if "arm" in line.get_label()]
    panels = [a for a in fig.axes if a.get_title().startswith("t = ")]
    assert len(panels) == 6
    params = {**robin_pin.default_parameters(), **welds.scenario.robot_parameters}
    R, period = welds.scenario.pipe_radius, 2 * math.pi * welds.scenario.pipe_radius
    tr = gappy.tracking
    for panel, row in zip(panels, weld_plot.pose_rows(tr.phase, 6), strict=True):
        (arm,) = [line for line in panel.get_lines() if line.get_label() == "arm (chain frames)"]
        assert panel.get_title().startswith(f"t = {tr.times[row]:.1f} s")
        frames, ee = dh_forward("full", params, tr.q[row])
        points = [frames[k][:3, 3] for k in (2, 4, 6, 8, 10, 13)] + [ee[:3, 3]]
        l = np.array([R * math.atan2(p[1], p[0]) for p in points])
        z = np.array([p[2] for p in points])
        drawn_l, drawn_z = arm.get_xdata(), arm.get_ydata()
        np.testing.assert_allclose(drawn_z, z, atol=1e-9)
        dl = (drawn_l - l + 0.5 * period) % period - 0.5 * period  # the same up to turns
        np.testing.assert_allclose(dl, 0.0, atol=1e-9)
        assert abs(drawn_l[-1] - tr.achieved[row, 0]) < 1e-6  # unwrapped next to the probe


def test_the_coverage_map_shows_the_band_cells(figure, gappy):
    fig, image = figure
    ax = _axes(fig, "v: offset")
    band = gappy.band
    (mesh,) = ax.collections[:1]
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(band.state.T.shape),
                                  band.state.T)  # fmt: skip
    legend = {t.get_text() for t in ax.get_legend().texts}
    for state, share in band.fractions().items():
        assert f"band: {state} {share:.1%}" in legend
    # a not-covered cell in the middle of a gap is drawn in its colour in the PNG
    state = band.state
    gap = (state == NOT_COVERED) & np.roll(state == NOT_COVERED, 3, 0)
    gap &= np.roll(state == NOT_COVERED, -3, 0) & np.roll(state == NOT_COVERED, 3, 1)
    gap &= np.roll(state == NOT_COVERED, -3, 1)
    i, j = np.argwhere(gap)[0]
    x, y = ax.transData.transform((1e3 * band.band.u[i], 1e3 * band.band.v[j]))
    pixel = image[image.shape[0] - 1 - round(y), round(x), :3]
    np.testing.assert_allclose(pixel, to_rgb(weld_plot.COLOURS["not_covered"]), atol=0.03)


@pytest.mark.parametrize("seed", range(5))
def test_pose_rows_are_the_start_the_weld_start_evenly_over_the_weld_and_the_end(seed):
    rng = np.random.default_rng(3400 + seed)
    startup, weld = int(rng.integers(1, 500)), int(rng.integers(10, 5000))
    phase = np.array([0] * startup + [1] * weld)
    rows = weld_plot.pose_rows(phase, 6)
    assert rows[0] == 0 and rows[1] == startup and rows[-1] == len(phase) - 1
    gaps = np.diff(rows[1:])
    assert len(rows) == 6 and np.ptp(gaps) <= 1 and abs(gaps.mean() - (weld - 1) / 4) <= 0.5
    assert weld_plot.pose_rows(np.zeros(3, int), 6).tolist() == [0, 1, 2]  # few rows: all
