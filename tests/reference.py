"""Independent reference computations for the tests: the report's D-H tables in plain numpy."""

from __future__ import annotations

import numpy as np

HALF_PI = np.pi / 2


def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """T_i^{i-1} of eq. (4), written out as printed in the report."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def snake_rows(lengths: list[float], tail: str) -> list[tuple[float, float, float]]:
    """(d, a, alpha) rows of 2-DoF cells with the given lengths (Table 1 / Table 2 rows 8-13)."""
    rows = []
    for k, length in enumerate(lengths):
        rows.append((0.0, 0.0, HALF_PI))
        if k < len(lengths) - 1:
            rows.append((0.0, length, -HALF_PI))
        else:
            rows.append((0.0, length, 0.0) if tail == "row" else (0.0, 0.0, 0.0))
    return rows


def cell_lengths(p: dict, cells: int) -> list[float]:
    return [p["L5"]] + [p["L6"]] * (cells - 2) + [p["L7"]] if cells > 1 else [p["L7"]]


def table_rows(variant: str, p: dict, cells: int = 3) -> list[tuple[float, float, float]]:
    """The D-H table (d, a, alpha) of a variant (Table 2 rows 1-7, Table 1 / rows 8-13)."""
    conventional = [
        (0.0, 0.0, HALF_PI),
        (p["L1"], 0.0, -HALF_PI),
        (p["L2"], 0.0, -HALF_PI),
        (0.0, 0.0, HALF_PI),
        (p["L3"], 0.0, -HALF_PI),
        (0.0, 0.0, HALF_PI),
        (p["L4"], 0.0, HALF_PI),
    ]
    if variant == "conventional":
        return conventional
    if variant == "alternative":
        return snake_rows(cell_lengths(p, cells), "row")
    return conventional + snake_rows(cell_lengths(p, cells), "ee")


def end_effector_compensation(L7: float) -> np.ndarray:
    """T_e^13 as printed in the report (Table 2)."""
    return np.array(
        [[0.0, 0.0, 1.0, L7], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    )


def dh_forward(
    variant: str, p: dict, q: np.ndarray, cells: int = 3, base: np.ndarray | None = None
) -> tuple[list[np.ndarray], np.ndarray]:
    """[T_0^0 .. T_n^0] (with T_0^b for the alternative part) and T_e^0, by a plain product."""
    T = np.eye(4) if base is None else base.copy()
    frames = [T]
    for theta, (d, a, alpha) in zip(q, table_rows(variant, p, cells), strict=True):
        T = T @ dh_matrix(theta, d, a, alpha)
        frames.append(T)
    ee = T @ end_effector_compensation(p["L7"]) if variant == "full" else T
    return frames, ee


def developed_view_reference(T: np.ndarray, R: float) -> np.ndarray:
    """eq. (19) as READING-NOTES spells it, written independently of robin_pin, and the tilt
    asin(z . e_r) of the (unit) z axis out of the surface (not in the report)."""
    ox, oy, oz = T[:3, 3]
    zx, zy, zz = T[:3, 2]
    rho = np.sqrt(ox**2 + oy**2)
    radial = np.array([ox, oy, 0.0]) / rho
    return np.array(
        [
            R * np.arctan2(oy, ox),
            oz,
            rho - R,
            np.arctan2(zz, (-oy * zx + ox * zy) / rho),
            np.arcsin(np.clip(T[:3, 2] @ radial, -1.0, 1.0)),
        ]
    )
