"""Geometry of the drawn scene: colours, rigid transforms, ring meshes, link cylinders.

Plain numpy, no meshcat: lengths in metres, transforms as 4x4 homogeneous matrices.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def rgb(colour: int) -> list[float]:
    """(red, green, blue) in [0, 1] of a colour 0xRRGGBB."""
    return [((colour >> shift) & 0xFF) / 255.0 for shift in (16, 8, 0)]


def rotation_y_to(direction: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """A rotation whose y column is ``direction`` (unit) and x column ``normal`` (unit, _|_)."""
    z = np.cross(normal, direction)
    return np.column_stack([normal, direction, z])


def homogeneous(rotation: np.ndarray, translation: npt.ArrayLike) -> np.ndarray:
    """The 4x4 matrix of ``rotation`` (3x3) and ``translation`` (3) [m]."""
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = translation
    return matrix


def annulus(
    centre: tuple[float, float], inner: float, outer: float, rings: int = 1, n: int = 96
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 2) in (l, z) [m] and triangles (M, 3) of an annulus (rings radial steps)."""
    angles = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    radii = np.linspace(inner, outer, rings + 1)
    vertices = np.concatenate(
        [
            np.column_stack([centre[0] + r * np.cos(angles), centre[1] + r * np.sin(angles)])
            for r in radii
        ]
    )
    faces = []
    for k in range(rings):
        for i in range(n):
            a, b = k * n + i, k * n + (i + 1) % n
            faces += [[a, b, b + n], [a, b + n, a + n]]
    return vertices, np.array(faces, dtype=np.uint32)


def link_transforms(
    starts: np.ndarray, ends: np.ndarray, normal: np.ndarray
) -> list[tuple[np.ndarray, float]]:
    """(pose without scale, length) of unit-length y-cylinders from ``starts`` to ``ends``."""
    out = []
    for start, end in zip(starts, ends, strict=True):
        vector = end - start
        length = float(np.linalg.norm(vector))
        direction = vector / length if length > 1e-12 else np.cross([0.0, 0.0, 1.0], normal)
        rotation = rotation_y_to(direction, normal)
        out.append((homogeneous(rotation, 0.5 * (start + end)), max(length, 1e-6)))
    return out
