"""Whether a scenario's obstacle circles overlap on the pipe: :func:`overlap` of two, and
:func:`first_overlap` of many, near-linear (a grid per size class)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from robin_pin.plant import Inlet


def overlap(a: Inlet, b: Inlet, pipe_radius: float) -> bool:
    """The two circles overlap on the pipe of radius ``pipe_radius`` [m] (l the short way
    round; touching is not overlapping)."""
    R = pipe_radius
    dl = (b.l - a.l + math.pi * R) % (2 * math.pi * R) - math.pi * R
    return math.hypot(dl, b.z - a.z) < b.radius + a.radius


#: More circles of a size class than this in one cell of its grid must overlap (their
#: areas, pi r^2 >= pi (r_c / 2)^2 each, would not fit in the cell grown by r_c: 24 r_c^2).
_CROWD = 40


class _Grid:
    """Circles of radius in (r_c / 2, r_c] hashed into cells of 2 r_c (a little more) in z
    and at least that in l (a whole number of columns round the pipe)."""

    def __init__(self, reach: float, circumference: float) -> None:
        self.size = 2.0 * reach * (1.0 + 1e-6)
        self.reach = reach
        self.columns = max(1, int(circumference // self.size))
        self.width = circumference / self.columns
        self.cells: dict[tuple[int, int], list[int]] = {}

    def column(self, shifted_l: float) -> int:
        return math.floor(shifted_l / self.width) % self.columns

    def add(self, index: int, shifted_l: float, z: float) -> bool:
        """Insert; False when the cell is now too crowded for disjoint circles."""
        cell = self.cells.setdefault((self.column(shifted_l), math.floor(z / self.size)), [])
        cell.append(index)
        return len(cell) <= _CROWD

    def near(self, shifted_l: float, z: float, radius: float):
        """Indices of the circles of this grid that a circle of ``radius`` at (l, z) may
        overlap (a superset)."""
        rho = (radius + self.reach) * (1.0 + 1e-6) + 1e-12
        c0 = math.floor((shifted_l - rho) / self.width)
        c1 = math.floor((shifted_l + rho) / self.width)
        columns = (
            range(self.columns)
            if c1 - c0 + 1 >= self.columns
            else [c % self.columns for c in range(c0, c1 + 1)]
        )
        rows = range(math.floor((z - rho) / self.size), math.floor((z + rho) / self.size) + 1)
        for c in columns:
            for r in rows:
                yield from self.cells.get((c, r), ())


def _overlapping_pairs(obstacles: Sequence[Inlet], R: float) -> list[tuple[int, int]] | None:
    """Every overlapping pair (j, i), j < i, of circles no wider than the pipe, or None when
    some grid cell is too crowded for the circles to be disjoint (so some pair overlaps).
    Each circle looks for partners among the circles of its own size class and the larger
    ones only, in a few cells: near-linear when no pair overlaps."""
    if not obstacles:
        return []
    largest = max(o.radius for o in obstacles)
    circumference = 2.0 * math.pi * R
    grids: dict[int, _Grid] = {}
    classes = []
    for i, o in enumerate(obstacles):
        k = max(0, math.floor(math.log2(largest / o.radius)))
        while largest / 2.0 ** (k + 1) >= o.radius and k < 1100:  # rounding of log2
            k += 1
        while k > 0 and largest / 2.0**k < o.radius:
            k -= 1
        classes.append(k)
        grid = grids.get(k)
        if grid is None:
            grid = grids[k] = _Grid(largest / 2.0**k, circumference)
        if not grid.add(i, o.l + math.pi * R, o.z):
            return None
    pairs = []
    for i, o in enumerate(obstacles):
        for k, grid in grids.items():
            if k > classes[i]:  # a smaller class: its circles look for this one
                continue
            for j in grid.near(o.l + math.pi * R, o.z, o.radius):
                if (k < classes[i] or j < i) and overlap(obstacles[j], o, R):
                    pairs.append((min(i, j), max(i, j)))
    return pairs


def first_overlap(obstacles: Sequence[Inlet], pipe_radius: float) -> tuple[int, int] | None:
    """The first pair (j, i) of overlapping circles (:func:`overlap`) in the order of a check
    of each obstacle i against the earlier ones j = 0 .. i - 1: the smallest i, then the
    smallest j; None if no two overlap. The circles must be no wider than the pipe.

    Near-linear: the circles are hashed into a grid per size class (a factor 2 in radius),
    each looks only at its neighbours of its own or a larger class. When the circles are so
    crowded that some pair must overlap, the first one is found by bisecting on the number
    of obstacles checked (n log n)."""
    R = float(pipe_radius)
    pairs = _overlapping_pairs(obstacles, R)
    if pairs is not None:
        return min(pairs, key=lambda p: (p[1], p[0])) if pairs else None
    lo, hi = 1, len(obstacles)  # obstacles[:hi] has an overlap, obstacles[:lo] has none
    while hi - lo > 1:
        mid = (lo + hi) // 2
        found = _overlapping_pairs(obstacles[:mid], R)
        if found is None or found:
            hi = mid
        else:
            lo = mid
    i = hi - 1
    j = next(j for j in range(i) if overlap(obstacles[j], obstacles[i], R))
    return j, i
