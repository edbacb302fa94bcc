"""Coverage of the scanned band by the probe's footprint (:func:`band_coverage`).

The weld-line coverage (:mod:`robin_pin.weld.coverage`) says which weld stations the probe
inspected. This module says which part of the *band* of pipe surface beside the weld was
under the probe while it inspected: a map over the band, computed from geometry.

- The **footprint** (:class:`ProbeFootprint`, :func:`probe_footprint`) is the probe body's
  shadow on the surface in the developed view: a rectangle in front of ``ee`` along the
  heading alpha, from ``near`` to ``far`` [m], ``half_width`` [m] either side, taken from the
  URDF's collision cylinder of link ``ee`` (30 mm x 40 mm for the default L7 = 0.1 m). It
  is drawn flat on the developed view at the achieved (l, z, alpha) of each row, i.e. the
  body projected on the tangent plane at the foot of ``ee`` (its tilt is held at 0).
- The **band** (:class:`Band`, :func:`weld_band`) is the surface between two offsets v
  [m] from the weld centreline along its right-hand normal (the side ``standoff`` goes to),
  over the whole weld, u from 0 to its length: for a raster ``standoff +- band_width / 2``
  (the band the file names); for a scan along the weld the strip the nominal footprint
  sweeps at the scan line, ``standoff - d sin(heading) - s cos(heading)`` over the footprint's
  d in [near, far] and s in [-half_width, half_width]. It is cut into cells of about
  ``resolution`` [m] in u and v, each with its area on the developed view [m^2]
  (``|1 + v dtangent/du| du dv``: cells of a curved weld are wider on its outer side).
- A cell is ``inspected`` when its centre lies in the footprint of an inspecting row whose
  state (:func:`robin_pin.weld.coverage._row_states`) is inspected; else the best state of
  the rows whose footprint covered it (``out_of_reach``, ``blocked_arm``); ``blocked_inlet``
  when its centre is inside an inlet circle (there is no pipe wall there); ``not_covered``
  when no footprint of an inspecting row covered it. l is periodic: distances are taken the
  short way round the pipe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from robin_pin.checks import real
from robin_pin.developed_view import wrap_l
from robin_pin.exceptions import ParameterError
from robin_pin.plant import Inlet
from robin_pin.weld.bounds import SPACING
from robin_pin.weld.coverage import STATES, _row_states
from robin_pin.weld.geometry import Centreline, Weld
from robin_pin.weld.path import _inside
from robin_pin.weld.tracking import PHASES, Tracking

#: States of a band cell, best first: the weld-line states, then never under the probe.
BAND_STATES: tuple[str, ...] = (*STATES, "not_covered")
#: Most cells of a band map: a larger band gets coarser cells (the report names the size).
MAX_CELLS = 250_000
#: Rows whose footprints are tested against the cells together (memory: rows x cells).
BLOCK = 64


@dataclass(frozen=True)
class ProbeFootprint:
    """The probe's footprint in the developed view: from ``near`` to ``far`` [m] in front of
    ``ee`` along the heading, ``half_width`` [m] either side of the heading line."""

    near: float
    far: float
    half_width: float

    def __post_init__(self) -> None:
        for name in ("near", "far"):
            object.__setattr__(self, name, real(f"footprint {name}", getattr(self, name)))
        object.__setattr__(
            self, "half_width", real("footprint half_width", self.half_width, positive=True)
        )
        if not self.far > self.near:
            raise ParameterError(
                f"footprint far = {self.far!r} m must exceed near = {self.near!r} m"
            )

    @property
    def reach(self) -> float:
        """Largest distance [m] of a footprint point from ``ee``."""
        return math.hypot(max(abs(self.near), abs(self.far)), self.half_width)

    def corners(self, l: np.ndarray, z: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """The four corners (N, 4, 2) [m] of the footprints at probe poses (l, z, alpha) (N,),
        counter-clockwise from near-right."""
        l, z, alpha = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (l, z, alpha))
        f = np.stack([np.cos(alpha), np.sin(alpha)], axis=-1)
        g = np.stack([-np.sin(alpha), np.cos(alpha)], axis=-1)
        d = np.array([self.near, self.far, self.far, self.near])
        s = np.array([-1.0, -1.0, 1.0, 1.0]) * self.half_width
        origin = np.stack([l, z], axis=-1)
        return origin[:, None] + d[None, :, None] * f[:, None] + s[None, :, None] * g[:, None]


def probe_footprint(robot: pin.RobotWrapper, link: str = "ee") -> ProbeFootprint:
    """The footprint of the probe cylinder of ``link`` in ``robot.collision_model`` (its
    axis along the link frame's z, the heading): ParameterError without one."""
    model, collision = robot.model, getattr(robot, "collision_model", None)
    if not isinstance(collision, pin.GeometryModel) or not model.existFrame(link):
        raise ParameterError(f"no collision geometry for the probe link {link!r}")
    frame_id = model.getFrameId(link)
    frame = model.frames[frame_id]
    for g in collision.geometryObjects:
        if g.parentFrame != frame_id or not isinstance(g.geometry, coal.Cylinder):
            continue
        placement = frame.placement.inverse() * g.placement  # in the link frame
        axis = placement.rotation[:, 2]
        if abs(abs(axis[2]) - 1.0) > 1e-9:
            raise ParameterError(f"the probe cylinder {g.name!r} is not along z of {link!r}")
        centre = float(placement.translation[2])
        half = float(g.geometry.halfLength)
        return ProbeFootprint(centre - half, centre + half, float(g.geometry.radius))
    raise ParameterError(f"no collision cylinder on the probe link {link!r}")


@dataclass(frozen=True)
class Band:
    """Cells over the band beside a weld: centres ``u`` (U,) [m] along the weld and ``v``
    (V,) [m] along its right-hand normal, their developed-view positions ``l``, ``z``
    (U, V) [m] (l as the centreline's, unwrapped), ``area`` (U, V) [m^2]; the band spans
    ``v_min`` .. ``v_max`` [m] over u in 0 .. ``length`` [m]."""

    u: np.ndarray
    v: np.ndarray
    l: np.ndarray
    z: np.ndarray
    area: np.ndarray
    v_min: float
    v_max: float
    length: float

    @property
    def resolution(self) -> tuple[float, float]:
        """Cell size [m] in u and in v."""
        return self.length / len(self.u), (self.v_max - self.v_min) / len(self.v)

    def outline(self, line: Centreline, v: float, count: int = 400) -> np.ndarray:
        """(count, 2) points (l, z) [m] of the offset curve at ``v`` [m] of ``line``."""
        u = np.linspace(0.0, self.length, count)
        l, z, t = line.at(u)
        return np.column_stack([l + v * np.sin(t), z - v * np.cos(t)])


def band_span(weld: Weld, footprint: ProbeFootprint) -> tuple[float, float]:
    """The band's offsets (v_min, v_max) [m] from the weld centreline (module doc)."""
    if weld.pattern.kind == "raster":
        half = 0.5 * weld.pattern.band_width
        return weld.standoff - half, weld.standoff + half
    d = np.array([footprint.near, footprint.far])[:, None]
    s = np.array([-footprint.half_width, footprint.half_width])[None, :]
    v = weld.standoff - d * math.sin(weld.heading) - s * math.cos(weld.heading)
    return float(v.min()), float(v.max())


def weld_band(
    weld: Weld, line: Centreline, footprint: ProbeFootprint, resolution: float = 1e-3
) -> Band:
    """The cells of the band of ``weld`` along its centreline ``line`` (moved to where it is
    inspected): about ``resolution`` [m] square (at least 8 across the band), coarser when
    they would be more than :data:`MAX_CELLS`."""
    resolution = real("band resolution", resolution, within=SPACING)
    v_min, v_max = band_span(weld, footprint)
    width, length = v_max - v_min, line.length
    cell = max(resolution, math.sqrt(length * width / MAX_CELLS))
    nv = max(8, math.ceil(width / cell - 1e-9))
    nu = max(1, min(math.ceil(length / cell - 1e-9), MAX_CELLS // nv))
    u = (np.arange(nu) + 0.5) * (length / nu)
    v = v_min + (np.arange(nv) + 0.5) * (width / nv)
    l0, z0, t = line.at(u)
    l = l0[:, None] + v[None, :] * np.sin(t)[:, None]
    z = z0[:, None] - v[None, :] * np.cos(t)[:, None]
    turn = np.gradient(np.unwrap(line.tangent), line.u)  # dtangent/du [rad/m]
    rate = np.interp(u, line.u, turn)
    area = np.abs(1.0 + v[None, :] * rate[:, None]) * (length / nu) * (width / nv)
    return Band(u, v, l, z, area, v_min, v_max, length)


def footprint_cover(
    cell_l: np.ndarray,
    cell_z: np.ndarray,
    footprint: ProbeFootprint,
    l: np.ndarray,
    z: np.ndarray,
    alpha: np.ndarray,
    state: np.ndarray,
    radius: float,
    none: int = -1,
) -> np.ndarray:
    """For each point (``cell_l``, ``cell_z``) (C,) [m]: the smallest ``state`` (N,) of the
    footprints at the probe poses (``l``, ``z``, ``alpha``) (N,) that contain it (on their
    edge counts), ``none`` where none does. l is periodic with 2 pi ``radius``."""
    cell_l, cell_z = np.asarray(cell_l, dtype=float), np.asarray(cell_z, dtype=float)
    l, z, alpha = (np.asarray(a, dtype=float) for a in (l, z, alpha))
    state = np.asarray(state, dtype=int)
    best = np.full(cell_l.shape, np.iinfo(np.int64).max, dtype=np.int64)
    if len(l) and cell_l.size:
        period = 2.0 * math.pi * radius
        wrapped = np.asarray(wrap_l(cell_l, radius))
        order = np.argsort(wrapped)
        sorted_l = wrapped[order]
        reach, eps = footprint.reach, 1e-12
        for start in range(0, len(l), BLOCK):
            lb, zb = l[start : start + BLOCK], z[start : start + BLOCK]
            ab, sb = alpha[start : start + BLOCK], state[start : start + BLOCK]
            centre = float(lb[0])
            extent = float(np.abs(wrap_l(lb - centre, radius)).max()) + reach + eps
            if 2.0 * extent >= period:
                candidates = order
            else:
                lo = float(wrap_l(centre - extent, radius))
                hi = lo + 2.0 * extent
                a, b = np.searchsorted(sorted_l, [lo, min(hi, 0.5 * period)])
                candidates = order[a:b]
                if hi > 0.5 * period:  # across the seam at +-pi R
                    candidates = np.concatenate(
                        [candidates, order[: np.searchsorted(sorted_l, hi - period)]]
                    )
            z_lo, z_hi = float(zb.min()) - reach - eps, float(zb.max()) + reach + eps
            cz = cell_z[candidates]
            near = (cz >= z_lo) & (cz <= z_hi)
            candidates, cz = candidates[near], cz[near]
            if not candidates.size:
                continue
            dl = np.asarray(wrap_l(cell_l[candidates][None, :] - lb[:, None], radius))
            dz = cz[None, :] - zb[:, None]
            c, s = np.cos(ab)[:, None], np.sin(ab)[:, None]
            along, across = dl * c + dz * s, dz * c - dl * s
            inside = (
                (along >= footprint.near - eps)
                & (along <= footprint.far + eps)
                & (np.abs(across) <= footprint.half_width + eps)
            )
            hit = np.where(inside, sb[:, None], np.iinfo(np.int64).max).min(axis=0)
            best[candidates] = np.minimum(best[candidates], hit)
    return np.where(best == np.iinfo(np.int64).max, none, best).astype(int)


@dataclass(frozen=True)
class BandCoverage:
    """The band's cells (:class:`Band`) with their ``state`` (U, V), an index into
    :data:`BAND_STATES`, and the probe ``footprint``."""

    band: Band
    state: np.ndarray
    footprint: ProbeFootprint

    def fractions(self) -> dict[str, float]:
        """Share of the band's area in each state."""
        area = self.band.area
        total = float(area.sum()) or 1.0
        return {
            name: float(area[self.state == i].sum() / total) for i, name in enumerate(BAND_STATES)
        }


def band_coverage(
    band: Band,
    tracking: Tracking,
    clearance: np.ndarray,
    footprint: ProbeFootprint,
    obstacles: tuple[Inlet, ...],
    radius: float,
    tolerance: float = 1e-4,
    heading_tolerance: float = math.radians(0.5),
) -> BandCoverage:
    """The band coverage by the footprints of the inspecting rows of ``tracking`` (with the
    arm's ``clearance`` (T,) [m] per row, as for :func:`robin_pin.weld.coverage`), at the
    achieved probe poses; ``tolerance`` [m] and ``heading_tolerance`` [rad] on the tracking
    error for a row to inspect (module doc)."""
    rows = np.flatnonzero(tracking.phase == PHASES.index("inspect"))
    row_state = _row_states(tracking, clearance, tolerance, heading_tolerance)[rows]
    achieved = tracking.achieved[rows]
    not_covered = BAND_STATES.index("not_covered")
    state = footprint_cover(
        band.l.ravel(),
        band.z.ravel(),
        footprint,
        achieved[:, 0],
        achieved[:, 1],
        achieved[:, 3],
        row_state,
        radius,
        none=not_covered,
    )
    inlet = _inside(band.l.ravel(), band.z.ravel(), obstacles, radius) >= 0
    state[inlet] = BAND_STATES.index("blocked_inlet")
    return BandCoverage(band, state.reshape(band.l.shape), footprint)
