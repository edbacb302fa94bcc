"""Compiled signed distances between capsules and the plant (closed form or 1D convex search).

A capsule is a segment a-b swept by a sphere of radius rho. Its signed distance to a convex
solid with signed distance function f is min over t in [0, 1] of f(a + t (b - a)) - rho. f
is convex, so is its restriction to the segment: the minimiser is found in closed form for
the main pipe, for a cylinder whose closest axis point is inside its length (then the
distance to the side is the distance to the axis minus the radius) and between two
capsules (closest points of two segments); by golden-section search otherwise. Each distance
comes with its witness point on the segment and the unit normal n (the gradient of f there,
pointing away from the solid): the rate of the distance is n . v(witness) (envelope
theorem). Inside a solid the distance is negative: the penetration depth of the witness.

Solids are rows of an obstacle table ``(O, ROW)``, column 0 the kind:

- ``PIPE``     [0, R]: the main pipe, an infinite solid cylinder of radius R on the z axis;
- ``CYLINDER`` [1, p0 (3), u (3), length, r]: a finite solid cylinder from p0 along the
  unit axis u (a branch inlet: p0 on the pipe axis, length R + its height above the pipe);
- ``BOX``      [2, centre (3), rotation (9, row-major: box axes in frame 0 as columns),
  half sides (3)];
- ``TORUS``    [3, radius, z, tube]: the rail ring round the z axis (not convex: the best
  of nine samples of the segment, then golden section round it).

Nothing here allocates per call: the step evaluates ~200 pairs.
"""

from __future__ import annotations

import math

import numpy as np

from robin_pin.kernel_cache import kernel

PIPE, CYLINDER, BOX, TORUS = 0, 1, 2, 3
#: Width of an obstacle table row.
ROW = 20
_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)
#: Golden-section iterations: the bracket shrinks to 0.618^20 = 7e-5 of the segment (18 um
#: of a 0.25 m link), and the distance, flat at its minimum, is off by its square (< 1e-9 m).
SEARCH_ITERATIONS = 20


@kernel
def solid_value(row, x, y, z):  # pragma: no cover - compiled
    """Signed distance [m] of the point (x, y, z) to the solid ``row``."""
    kind = int(row[0])
    if kind == PIPE:
        return math.hypot(x, y) - row[1]
    if kind == CYLINDER:
        wx, wy, wz = x - row[1], y - row[2], z - row[3]
        t = wx * row[4] + wy * row[5] + wz * row[6]
        rx, ry, rz = wx - t * row[4], wy - t * row[5], wz - t * row[6]
        dr = math.sqrt(rx * rx + ry * ry + rz * rz) - row[8]
        half = 0.5 * row[7]
        da = abs(t - half) - half
        if dr > 0.0 and da > 0.0:
            return math.hypot(dr, da)
        return max(dr, da)
    if kind == BOX:
        wx, wy, wz = x - row[1], y - row[2], z - row[3]
        outside, inside = 0.0, -np.inf
        for i in range(3):
            local = row[4 + i] * wx + row[7 + i] * wy + row[10 + i] * wz
            d = abs(local) - row[13 + i]
            outside += max(d, 0.0) ** 2
            inside = max(inside, d)
        return math.sqrt(outside) if outside > 0.0 else inside
    return math.hypot(math.hypot(x, y) - row[1], z - row[2]) - row[3]


@kernel
def solid_normal(row, x, y, z, out):  # pragma: no cover - compiled
    """Writes into ``out`` (3,) the unit gradient of :func:`solid_value` at (x, y, z)."""
    kind = int(row[0])
    out[0] = out[1] = out[2] = 0.0
    if kind in (PIPE, TORUS):
        rho = math.hypot(x, y)
        ex, ey = (x / rho, y / rho) if rho > 0.0 else (1.0, 0.0)
        if kind == PIPE:
            out[0], out[1] = ex, ey
            return
        dr, dz = rho - row[1], z - row[2]
        r = math.hypot(dr, dz)
        if r > 0.0:
            out[0], out[1], out[2] = dr * ex / r, dr * ey / r, dz / r
        else:
            out[2] = 1.0
        return
    if kind == CYLINDER:
        ux, uy, uz = row[4], row[5], row[6]
        wx, wy, wz = x - row[1], y - row[2], z - row[3]
        t = wx * ux + wy * uy + wz * uz
        rx, ry, rz = wx - t * ux, wy - t * uy, wz - t * uz
        rn = math.sqrt(rx * rx + ry * ry + rz * rz)
        if rn > 0.0:
            rx, ry, rz = rx / rn, ry / rn, rz / rn
        else:  # on the axis: any direction normal to it
            rx, ry, rz = (-uy, ux, 0.0) if abs(uz) < 0.9 else (1.0, 0.0, 0.0)
        dr = rn - row[8]
        half = 0.5 * row[7]
        da = abs(t - half) - half
        sign = 1.0 if t > half else -1.0
        if dr > 0.0 and da > 0.0:
            r = math.hypot(dr, da)
            out[0] = (dr * rx + da * sign * ux) / r
            out[1] = (dr * ry + da * sign * uy) / r
            out[2] = (dr * rz + da * sign * uz) / r
        elif dr > da:
            out[0], out[1], out[2] = rx, ry, rz
        else:
            out[0], out[1], out[2] = sign * ux, sign * uy, sign * uz
        return
    # BOX: the gradient in box axes, then turned into frame 0
    wx, wy, wz = x - row[1], y - row[2], z - row[3]
    g0 = g1 = g2 = 0.0
    outside, best, k = 0.0, -np.inf, 0
    for i in range(3):
        local = row[4 + i] * wx + row[7 + i] * wy + row[10 + i] * wz
        d = abs(local) - row[13 + i]
        grow = math.copysign(max(d, 0.0), local)
        outside += max(d, 0.0) ** 2
        if i == 0:
            g0 = grow
        elif i == 1:
            g1 = grow
        else:
            g2 = grow
        if d > best:
            best, k = d, i
    if outside > 0.0:
        outside = math.sqrt(outside)
        g0, g1, g2 = g0 / outside, g1 / outside, g2 / outside
    else:
        local = row[4 + k] * wx + row[7 + k] * wy + row[10 + k] * wz
        sign = 1.0 if local >= 0.0 else -1.0
        g0, g1, g2 = (
            (sign, 0.0, 0.0) if k == 0 else ((0.0, sign, 0.0) if k == 1 else (0.0, 0.0, sign))
        )
    for i in range(3):
        out[i] = row[4 + 3 * i] * g0 + row[5 + 3 * i] * g1 + row[6 + 3 * i] * g2


@kernel
def _along(row, a, b, t):  # pragma: no cover - compiled
    return solid_value(
        row, a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])
    )


@kernel
def _golden(row, a, b, lo, hi):  # pragma: no cover - compiled
    """The minimiser in [lo, hi] of the solid's distance along a-b (convex: golden section)."""
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1, f2 = _along(row, a, b, x1), _along(row, a, b, x2)
    for _ in range(SEARCH_ITERATIONS):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - _GOLDEN * (hi - lo)
            f1 = _along(row, a, b, x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + _GOLDEN * (hi - lo)
            f2 = _along(row, a, b, x2)
    return 0.5 * (lo + hi)


@kernel
def segment_parameters(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):  # pragma: no cover
    """The parameters (s, t) in [0, 1] of the closest points a + s (b - a) and c + t (d - c)
    of two segments (closed form, degenerate segments included)."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = dx - cx, dy - cy, dz - cz
    wx, wy, wz = ax - cx, ay - cy, az - cz
    uu, vv = ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz
    vw, uw, uv = (
        vx * wx + vy * wy + vz * wz,
        ux * wx + uy * wy + uz * wz,
        ux * vx + uy * vy + uz * vz,
    )
    tiny = 1e-18
    if uu <= tiny and vv <= tiny:
        return 0.0, 0.0
    if uu <= tiny:
        return 0.0, min(max(vw / vv, 0.0), 1.0)
    if vv <= tiny:
        return min(max(-uw / uu, 0.0), 1.0), 0.0
    denom = uu * vv - uv * uv
    s = min(max((uv * vw - uw * vv) / denom, 0.0), 1.0) if denom > tiny * uu * vv else 0.0
    t = (uv * s + vw) / vv
    if t < 0.0:
        return min(max(-uw / uu, 0.0), 1.0), 0.0
    if t > 1.0:
        return min(max((uv - uw) / uu, 0.0), 1.0), 1.0
    return s, t


@kernel
def capsule_solid(row, a, b, radius, witness, normal):  # pragma: no cover - compiled
    """Signed distance [m] of the capsule a-b (3,), ``radius`` to the solid ``row``; writes
    the witness point on the segment and the unit normal into ``witness`` and ``normal``."""
    kind = int(row[0])
    t = -1.0
    if kind == PIPE:  # |xy| is convex along the segment: its minimum in closed form
        vx, vy = b[0] - a[0], b[1] - a[1]
        v2 = vx * vx + vy * vy
        t = min(max(-(a[0] * vx + a[1] * vy) / v2, 0.0), 1.0) if v2 > 0.0 else 0.0
    elif kind == CYLINDER:  # the side is nearest when the axis point is inside the length
        length = row[7]
        ex, ey, ez = row[1] + length * row[4], row[2] + length * row[5], row[3] + length * row[6]
        s, u = segment_parameters(
            a[0], a[1], a[2], b[0], b[1], b[2], row[1], row[2], row[3], ex, ey, ez
        )
        if 0.0 < u < 1.0:
            t = s
    if t < 0.0:
        if kind == TORUS:
            best, t = np.inf, 0.0
            for k in range(9):
                value = _along(row, a, b, k / 8.0)
                if value < best:
                    best, t = value, k / 8.0
            t = _golden(row, a, b, max(t - 0.125, 0.0), min(t + 0.125, 1.0))
        else:
            t = _golden(row, a, b, 0.0, 1.0)
            best = _along(row, a, b, t)
            for end in (0.0, 1.0):  # the search brackets the interior; an end may be better
                value = _along(row, a, b, end)
                if value < best:
                    t, best = end, value
    for c in range(3):
        witness[c] = a[c] + t * (b[c] - a[c])
    solid_normal(row, witness[0], witness[1], witness[2], normal)
    return solid_value(row, witness[0], witness[1], witness[2]) - radius


@kernel
def capsule_capsule(a1, b1, r1, a2, b2, r2, w1, w2, normal):  # pragma: no cover - compiled
    """Signed distance [m] of two capsules; writes the witness points on both segments and
    the unit normal from the second to the first into ``w1``, ``w2`` and ``normal``."""
    s, t = segment_parameters(
        a1[0], a1[1], a1[2], b1[0], b1[1], b1[2], a2[0], a2[1], a2[2], b2[0], b2[1], b2[2]
    )
    gap2 = 0.0
    for c in range(3):
        w1[c] = a1[c] + s * (b1[c] - a1[c])
        w2[c] = a2[c] + t * (b2[c] - a2[c])
        normal[c] = w1[c] - w2[c]
        gap2 += normal[c] ** 2
    gap = math.sqrt(gap2)
    if gap > 0.0:
        for c in range(3):
            normal[c] /= gap
    else:
        normal[0], normal[1], normal[2] = 0.0, 0.0, 1.0
    return gap - r1 - r2


@kernel
def point_rate_row(joint_jacobians, support, point, n, out, sign):  # pragma: no cover
    """Adds ``sign`` n . v(point) per joint to ``out`` (nv,): v = v_j + omega_j x point
    for the columns of ``joint_jacobians`` (6, nv) (``data.J``) that ``support`` marks."""
    x, y, z = point[0], point[1], point[2]
    for col in range(out.size):
        if support[col]:
            v0, v1, v2 = joint_jacobians[0, col], joint_jacobians[1, col], joint_jacobians[2, col]
            w0, w1, w2 = joint_jacobians[3, col], joint_jacobians[4, col], joint_jacobians[5, col]
            vx = v0 + w1 * z - w2 * y
            vy = v1 + w2 * x - w0 * z
            vz = v2 + w0 * y - w1 * x
            out[col] += sign * (n[0] * vx + n[1] * vy + n[2] * vz)
