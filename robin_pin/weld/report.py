"""The report of an inspection: a JSON-ready dict (:func:`inspection_report`) and its text
(:func:`format_report`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robin_pin.safety_report import CONTACT_DEPTH, GroupClearance, touches
from robin_pin.weld.band import BAND_STATES, BandCoverage
from robin_pin.weld.bounds import MAX_STRETCH
from robin_pin.weld.clearances import _num
from robin_pin.weld.coverage import STATES
from robin_pin.weld.inspection import Inspection
from robin_pin.weld.tracking import PHASES


def _errors(e: np.ndarray) -> dict[str, dict[str, float]]:
    if not len(e):
        return {}
    a = np.abs(e)
    rms = np.sqrt(np.mean(e**2, axis=0))
    return {
        "max": {
            "l_m": float(a[:, 0].max()),
            "z_m": float(a[:, 1].max()),
            "h_m": float(a[:, 2].max()),
            "alpha_deg": math.degrees(float(a[:, 3].max())),
        },
        "rms": {
            "l_m": float(rms[0]),
            "z_m": float(rms[1]),
            "h_m": float(rms[2]),
            "alpha_deg": math.degrees(float(rms[3])),
        },
    }


def _lowest(inspection: Inspection) -> dict[str, Any]:
    """Where the arm comes closest to the main pipe surface (developed view h)."""
    c, times = inspection.clearances, inspection.tracking.times
    assert c.height is not None  # an inspection's clearances (clearances()) have heights
    row, j = np.unravel_index(int(np.argmin(c.height)), c.height.shape)
    return {
        "min_height_m": float(c.height[row, j]),
        "where": f"{c.frames[j]}-{c.frames[j + 1]}",
        "time_s": float(times[row]),
        "below_steps": int(np.sum(c.lowest < 0.0)),
    }


def _band(band: BandCoverage | None) -> dict[str, Any]:
    """The band coverage (:mod:`robin_pin.weld.band`) as a JSON-ready dict."""
    if band is None:
        return {"available": False, "reason": "no probe cylinder in the collision model"}
    b, f = band.band, band.footprint
    du, dv = b.resolution
    return {
        "available": True,
        "v_min_m": b.v_min,
        "v_max_m": b.v_max,
        "area_m2": float(b.area.sum()),
        "cells": int(b.area.size),
        "cell_m": [du, dv],
        "footprint_m": {"near": f.near, "far": f.far, "width": 2.0 * f.half_width},
        **{f"{k}_fraction": v for k, v in band.fractions().items()},
    }


def inspection_report(inspection: Inspection) -> dict[str, Any]:
    """The numbers of an inspection as a JSON-ready dict (lengths [m], angles [deg] where the
    key says so, times [s])."""
    tr, weld, st = inspection.tracking, inspection.weld, inspection.settings
    phase = tr.phase
    on_weld = phase != PHASES.index("startup")
    inspecting = phase == PHASES.index("inspect")
    error = tr.error
    value, where, obstacle, row = inspection.clearances.closest()
    margins = np.minimum(tr.q - inspection.lower, inspection.upper - tr.q).min(axis=0)
    j = int(np.argmin(margins))
    at_limit = tr.position_limited
    ratio = np.abs(tr.qdot) / inspection.velocity_limit
    fractions = inspection.coverage.fractions()
    max_error = np.abs(error[inspecting]).max(axis=0) if inspecting.any() else np.zeros(4)
    within = bool(
        inspecting.any()
        and max_error[:3].max() <= st.position_tolerance
        and max_error[3] <= st.heading_tolerance
    )
    report: dict[str, Any] = {
        "weld": {
            "name": weld.name,
            "kind": weld.kind,
            "pattern": weld.pattern.kind,
            "length_m": inspection.path.length,
            "path_length_m": float(inspection.path.s[-1]),
            "standoff_m": weld.standoff,
            "height_m": weld.height,
            "heading_deg": math.degrees(weld.heading),
            "reverse": weld.reverse,
        },
        "time": {
            "startup_s": float(tr.times[on_weld][0] - tr.times[0])
            if on_weld.any()
            else tr.duration,
            "weld_s": float(tr.times[-1] - tr.times[on_weld][0]) if on_weld.any() else 0.0,
            "total_s": tr.duration,
            "planned_s": tr.planned_duration,
            "slowed_steps": int(np.sum(tr.slowdown < 1.0)),
            "min_slowdown": float(tr.slowdown.min()),
            "velocity_limited_steps": int(np.sum(tr.velocity_scale < 1.0)),
            "control_period_s": float(tr.times[1] - tr.times[0]) if len(tr.times) > 1 else 0.0,
            "steps": len(tr.times),
            "wall_s": tr.wall_time,
            "max_stretch": MAX_STRETCH,
            "cut_off": bool(tr.cut_off),
            "cut_off_reason": tr.cut_off,
        },
        "tracking_error": {
            "inspect": _errors(error[inspecting]),
            "weld_incl_transit": _errors(error[on_weld]),
            "startup": _errors(error[~on_weld]),
        },
        "tolerance": {
            "position_m": st.position_tolerance,
            "heading_deg": math.degrees(st.heading_tolerance),
            "met": within,
        },
        "clearance": {
            "developed_view": {
                "min_m": _num(value),
                "where": where,
                "obstacle": obstacle,
                "time_s": float(tr.times[row]),
                "min_point_m": _num(float(inspection.clearances.point.min())),
                "min_link_m": _num(float(inspection.clearances.link.min())),
                "frames": list(inspection.clearances.frames),
                "inside_steps": int(np.sum(inspection.clearances.minimum < 0.0)),
            },
            "pipe_surface": _lowest(inspection),
            "3d": inspection.clearance_3d,
        },
        "joint_limits": {
            "min_margin_rad": float(margins[j]),
            "joint": inspection.joint_names[j],
            "margins_rad": {
                n: float(m) for n, m in zip(inspection.joint_names, margins, strict=True)
            },
            "crossed": bool(
                np.any(tr.q < inspection.lower - 1e-12) or np.any(tr.q > inspection.upper + 1e-12)
            ),
            "steps_at_limit": int(at_limit.sum()),
            "max_velocity_ratio": float(ratio.max()),
            "rail_travel_rad": float(np.ptp(tr.q[:, 0])),
        },
        "singularity": {
            "min_sigma": float(np.nanmin(tr.sigma_min)),
            "damped_steps": int(np.sum(tr.damping > 0.0)),
        },
        "coverage": {
            **{f"{k}_fraction": v for k, v in fractions.items()},
            "intervals": [
                {"state": s, "u_start_m": a, "u_end_m": b}
                for s, a, b in inspection.coverage.intervals()
            ],
            "band": _band(inspection.band),
        },
    }
    body = tr.clearance.min(axis=0)  # every control step, per body group
    checked = bool(np.all(np.isfinite(tr.clearance)))
    report["clearance"]["3d_every_step"] = {
        "checked": checked,
        **{
            f"min_{name}_m": _num(float(v))
            for name, v in zip(GroupClearance._fields, body, strict=True)
        },
        "slowed_steps": int(np.sum(tr.safety_scale < 1.0)),
        "halted_steps": int(np.sum(tr.safety_scale == 0.0)),
        "contact_depth_allowed_m": CONTACT_DEPTH,
    }
    report["ok"] = bool(
        within
        and checked
        and not touches(GroupClearance(*body))
        and not report["joint_limits"]["crossed"]
        and fractions["inspected"] == 1.0
        and (inspection.band is None or inspection.band.fractions()["inspected"] == 1.0)
        and not tr.cut_off
    )
    return report


def _mm(value: float | str) -> str:
    return f"{1e3 * value:.2f} mm" if isinstance(value, float) else f"{value} m"


def format_report(report: dict[str, Any]) -> str:
    """The report as a few lines of text."""
    w, t, c = report["weld"], report["time"], report["clearance"]
    lines = [
        f"weld {w['name']!r}: {w['kind']}, {w['pattern']}, {w['length_m']:.4f} m of weld, "
        f"{w['path_length_m']:.4f} m of path",
        f"time: start-up {t['startup_s']:.2f} s, weld {t['weld_s']:.2f} s, total "
        f"{t['total_s']:.2f} s (planned {t['planned_s']:.2f} s; slowed {t['slowed_steps']} "
        f"steps; {t['steps']} steps computed in {t['wall_s']:.1f} s)",
    ]
    if t.get("cut_off"):
        lines.append(f"CUT OFF: {t['cut_off_reason']}")
    for phase in ("inspect", "startup"):
        e = report["tracking_error"][phase]
        if e:
            m, r = e["max"], e["rms"]
            lines.append(
                f"tracking error {phase}: max l {m['l_m'] * 1e3:.3g}, z {m['z_m'] * 1e3:.3g}, "
                f"h {m['h_m'] * 1e3:.3g} mm, alpha {m['alpha_deg']:.3g} deg; rms l "
                f"{r['l_m'] * 1e3:.3g}, z {r['z_m'] * 1e3:.3g}, h {r['h_m'] * 1e3:.3g} mm, "
                f"alpha {r['alpha_deg']:.3g} deg"
            )
    tol = report["tolerance"]
    lines.append(
        f"tolerance {tol['position_m'] * 1e3:g} mm / {tol['heading_deg']:g} deg: "
        f"{'met' if tol['met'] else 'NOT met'}"
    )
    dv = c["developed_view"]
    lines.append(
        f"clearance (developed view): min {_mm(dv['min_m'])} at {dv['where']} to inlet "
        f"{dv['obstacle']} (t = {dv['time_s']:.2f} s); {dv['inside_steps']} steps inside"
    )
    ps = c["pipe_surface"]
    lines.append(
        f"height above the pipe (developed view): min {_mm(ps['min_height_m'])} at {ps['where']} "
        f"(t = {ps['time_s']:.2f} s); {ps['below_steps']} steps below the surface"
    )
    d3 = c["3d"]
    if d3.get("available"):
        lines.append(
            f"clearance (3D, {d3['rows_checked']} poses): inlets {_mm(d3['min_inlet_m'])} "
            f"({d3['closest_link']}), main pipe {_mm(d3['min_pipe_m'])} (probe excluded)"
        )
    else:
        lines.append(f"clearance (3D): unavailable ({d3.get('reason', '')})")
    e3 = c["3d_every_step"]
    if e3["checked"]:
        lines.append(
            f"clearance (3D, every step): arm {_mm(e3['min_arm_m'])}, holder "
            f"{_mm(e3['min_holder_m'])}, probe {_mm(e3['min_probe_m'])}, probe contact with "
            f"the pipe {_mm(e3['min_contact_m'])}; {e3['slowed_steps']} steps slowed, "
            f"{e3['halted_steps']} halted by the safety layer"
        )
    else:
        lines.append("clearance (3D, every step): not checked (no safety layer)")
    jl = report["joint_limits"]
    lines.append(
        f"joint limits: min margin {jl['min_margin_rad']:.4f} rad ({jl['joint']}), "
        f"{'CROSSED' if jl['crossed'] else 'never crossed'}, {jl['steps_at_limit']} steps "
        f"stopped at a limit; max |qdot|/limit {jl['max_velocity_ratio']:.3f}; rail travel "
        f"{jl['rail_travel_rad']:.3f} rad"
    )
    sg = report["singularity"]
    lines.append(f"sigma_min {sg['min_sigma']:.4f}, damped steps {sg['damped_steps']}")
    cov = report["coverage"]
    lines.append(
        "coverage: " + ", ".join(f"{s} {cov[f'{s}_fraction'] * 100:.1f} %" for s in STATES)
    )
    for item in cov["intervals"]:
        if item["state"] != "inspected":
            lines.append(f"  {item['state']}: u {item['u_start_m']:.4f} .. {item['u_end_m']:.4f} m")
    band = cov.get("band", {})
    if band.get("available"):
        f = band["footprint_m"]
        lines.append(
            f"band coverage (probe footprint {1e3 * (f['far'] - f['near']):.0f} x "
            f"{1e3 * f['width']:.0f} mm over v = {1e3 * band['v_min_m']:.1f} .. "
            f"{1e3 * band['v_max_m']:.1f} mm from the weld): "
            + ", ".join(f"{s} {band[f'{s}_fraction'] * 100:.1f} %" for s in BAND_STATES)
        )
    lines.append("OK" if report["ok"] else "NOT OK")
    return "\n".join(lines)
