"""An independent 3D replay oracle: the clearance of every robot link to the plant along a
trajectory, from surface samples of the URDF's collision primitives.

It shares no distance code with robin_pin (not ``robin_pin.clearance``, ``safety`` or
``bodies``): the ``<collision>`` elements (origin xyz/rpy, ``box`` size, ``cylinder``
radius/length) are parsed here with ``xml.etree`` from the URDF string, the link
placements come from a Pinocchio model of its own built from the same string
(``pin.buildModelFromXML``, ``framesForwardKinematics``, ``data.oMf`` of each link's body
frame), and the obstacles are exact signed distance functions (SDF, negative inside)
written out here:

- the main pipe, a solid cylinder of radius R along z_0 of infinite length: |xy| - R;
- each branch inlet (l, z0, r, height): a solid cylinder of radius r whose axis is radial
  at phi0 = l / R, from the point (0, 0, z0) on the pipe axis along
  e = (cos phi0, sin phi0, 0) to distance R + height;
- scene obstacles (``robin_pin.scene.Box`` and ``Cylinder``, read as plain data).

Sampling: every box face is a grid that includes its edges and corners, every cylinder a
set of rings on its side and of concentric rings on both caps (centre and rim included),
spacing at most ``spacing`` (2 mm by default). A link's clearance to an obstacle is the
smallest SDF over its samples. The error bound: ``Replay.covering[link]`` is the covering
radius delta of the link's samples (no surface point farther than delta from a sample:
<= spacing / sqrt(2) on faces and sides, a little more on the caps; about 1.5 mm at 2 mm).
The SDFs are 1-Lipschitz, so the sampled minimum d_s and the minimum over the surface d
satisfy d <= d_s <= d + delta. For a body separated from the obstacle d is the exact
distance between the solids (what coal returns): the oracle is never below the truth and
at most delta above it, and in practice much closer (at a smooth minimum the error is
second order, about delta^2 / curvature radius). For a body that penetrates an obstacle the
surface minimum is negative but not the penetration depth.

Speed: the minimum is exact over the samples but not found by brute force. The samples of
each moving link are put in a voxel tree (voxels of ``patch`` * 1, 2, 4 ... in the link
frame); a node's representative sample is evaluated and its children are visited only if a
rigorous lower bound of the SDF over the node's samples is not above the best value found
so far. The bound is the larger of the Lipschitz bound f(rep) - radius and the convexity
bound f(rep) + min over the node's bounding box of g . (p - rep), g a subgradient at rep
(the SDF of a convex solid is convex), so pruning never changes the result: it equals the
brute-force minimum up to rounding (:meth:`Replay.brute_force` evaluates every sample).
Links fixed to the world (the rail ring ``dh_0``) are evaluated once.

Usage::

    replay = Replay.for_scenario(scenario)
    result = replay.clearances(run.q)
    result.worst()                # (step, link, obstacle, distance)
    result.min_per_link("pipe")   # {link: smallest clearance over the steps}
    result.min_per_group()        # {group: {obstacle: (distance, step, link)}}
    print(result.format())        # that table in mm
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Largest distance between neighbouring samples [m].
SPACING = 0.002
#: The spacing on a primitive is also at most this fraction of its smallest extent.
RELATIVE_SPACING = 0.1
#: Edge of the smallest voxels of the evaluation tree [m] (speed only, not the result).
PATCH = 0.003
#: Levels of voxels in the evaluation tree (the largest: PATCH * 2**(LEVELS - 1)).
LEVELS = 5
#: Name of the main pipe among the obstacles.
PIPE = "pipe"
#: Links that sit on the pipe by design (the rail ring, the carriage): not checked against
#: the pipe, but against the inlets and scene obstacles.
PIPE_EXEMPT: tuple[str, ...] = ("dh_0", "cell_1")
#: Steps evaluated at once (bounds the memory of a chunk).
_CHUNK_STEPS = 500
#: Rounding slack of the bound comparison [m].
_SLACK = 1e-12


# --------------------------------------------------------------------------- URDF parsing


@dataclass(frozen=True)
class Primitive:
    """One ``<collision>`` element: ``kind`` "box" (``size`` = full x, y, z) or "cylinder"
    (``size`` = radius, length; axis z), placed at ``placement`` (4, 4) in its link frame."""

    link: str
    kind: str
    size: tuple[float, ...]
    placement: np.ndarray


def _floats(text: str | None, count: int, default: float = 0.0) -> tuple[float, ...]:
    if text is None:
        return (default,) * count
    values = tuple(float(v) for v in text.split())
    if len(values) != count:
        raise ValueError(f"expected {count} numbers, got {text!r}")
    return values


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF), written out."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def parse_collisions(urdf: str) -> list[Primitive]:
    """Every ``<collision>`` primitive of the URDF, in document order. Raises ValueError on
    a geometry other than box and cylinder (sphere, mesh, capsule ...)."""
    root = ET.fromstring(urdf)
    out = []
    for link in root.iter("link"):
        name = link.get("name")
        for k, collision in enumerate(link.findall("collision")):
            origin = collision.find("origin")
            xyz = _floats(None if origin is None else origin.get("xyz"), 3)
            rpy = _floats(None if origin is None else origin.get("rpy"), 3)
            placement = np.eye(4)
            placement[:3, :3] = _rpy_matrix(*rpy)
            placement[:3, 3] = xyz
            geometry = collision.find("geometry")
            shapes = [] if geometry is None else list(geometry)
            if len(shapes) != 1:
                raise ValueError(f"link {name!r} collision {k}: expected one geometry element")
            shape = shapes[0]
            if shape.tag == "box":
                size = _floats(shape.get("size"), 3)
            elif shape.tag == "cylinder":
                size = (float(shape.get("radius")), float(shape.get("length")))
            else:
                raise ValueError(
                    f"link {name!r} collision {k}: geometry <{shape.tag}> is not supported "
                    "by the replay oracle (box and cylinder only)"
                )
            if min(size) <= 0:
                raise ValueError(f"link {name!r} collision {k}: size {size} must be positive")
            out.append(Primitive(name, shape.tag, size, placement))
    return out


# ------------------------------------------------------------------------------- sampling


def _grid(length: float, spacing: float) -> np.ndarray:
    return np.linspace(-length / 2, length / 2, max(2, math.ceil(length / spacing) + 1))


def sample_box(size: Sequence[float], spacing: float = SPACING) -> tuple[np.ndarray, float]:
    """Surface samples (N, 3) of a box of full ``size`` centred at the origin (a grid on each
    face, edges and corners included) and their covering radius [m]."""
    half = np.asarray(size, dtype=float) / 2
    axes = [_grid(s, spacing) for s in size]
    points, cover = [], 0.0
    for i in range(3):
        j, k = [a for a in range(3) if a != i]
        u, v = np.meshgrid(axes[j], axes[k], indexing="ij")
        face = np.empty((u.size, 3))
        face[:, j], face[:, k] = u.ravel(), v.ravel()
        for sign in (-1.0, 1.0):
            face[:, i] = sign * half[i]
            points.append(face.copy())
        cover = max(cover, 0.5 * math.hypot(np.diff(axes[j])[0], np.diff(axes[k])[0]))
    return np.concatenate(points), cover


def _ring_count(radius: float, spacing: float) -> int:
    return max(8, math.ceil(2 * math.pi * radius / spacing))


def sample_cylinder(
    radius: float, length: float, spacing: float = SPACING
) -> tuple[np.ndarray, float]:
    """Surface samples (N, 3) of a solid cylinder (axis z, centred at the origin): rings on
    the side, concentric rings on both caps (centre and rim included), and their covering
    radius [m]."""
    n = _ring_count(radius, spacing)
    theta = 2 * math.pi * np.arange(n) / n
    zs = _grid(length, spacing)
    side = np.empty((n * zs.size, 3))
    side[:, 0] = np.tile(radius * np.cos(theta), zs.size)
    side[:, 1] = np.tile(radius * np.sin(theta), zs.size)
    side[:, 2] = np.repeat(zs, n)
    # side: half a chord of the ring step and half the axial step
    cover = math.hypot(2 * radius * math.sin(math.pi / (2 * n)), (zs[1] - zs[0]) / 2)
    rings = np.linspace(0.0, radius, max(2, math.ceil(radius / spacing) + 1))
    counts = [1] + [_ring_count(r, spacing) for r in rings[1:-1]] + [n]
    cap = []
    for r, m in zip(rings, counts, strict=True):
        angles = 2 * math.pi * np.arange(m) / m
        cap.append(np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1))
    cap = np.concatenate(cap)
    # caps: a point between two rings is closest to a sample of one of them; bound it on a
    # fine radial grid of each annulus (the worst angle against a ring of m samples is pi/m)
    for i in range(len(rings) - 1):
        rho = np.linspace(rings[i], rings[i + 1], 129)
        worst = [
            np.sqrt(np.maximum(rho**2 + r**2 - 2 * rho * r * math.cos(math.pi / m), 0.0))
            for r, m in ((rings[i], counts[i]), (rings[i + 1], counts[i + 1]))
        ]
        cover = max(cover, float(np.minimum(*worst).max()))
    caps = [np.column_stack([cap, np.full(len(cap), sign * length / 2)]) for sign in (-1, 1)]
    return np.concatenate([side, *caps]), cover


def sample_primitive(
    primitive: Primitive, spacing: float = SPACING, relative: float = RELATIVE_SPACING
) -> tuple[np.ndarray, float]:
    """Surface samples (N, 3) of ``primitive`` in its link frame and their covering radius
    [m], at a spacing of at most ``spacing`` and ``relative`` times its smallest extent."""
    if primitive.kind == "box":
        smallest = min(primitive.size)
    else:
        smallest = min(2 * primitive.size[0], primitive.size[1])
    spacing = min(spacing, relative * smallest)
    if primitive.kind == "box":
        local, cover = sample_box(primitive.size, spacing)
    elif primitive.kind == "cylinder":
        local, cover = sample_cylinder(*primitive.size, spacing)
    else:
        raise ValueError(f"unsupported primitive kind {primitive.kind!r}")
    m = primitive.placement
    return local @ m[:3, :3].T + m[:3, 3], cover


# ------------------------------------------------------------------------------ obstacles


def _frame(origin, z_axis) -> np.ndarray:
    """A pose (4, 4) at ``origin`` whose z axis is the unit ``z_axis``."""
    z = np.asarray(z_axis, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    pose[:3, 3] = origin
    return pose


class _Obstacle:
    """A convex solid with an exact SDF written in its own frame (``pose``: obstacle ->
    frame 0); ``rows`` are the local coordinates the SDF needs. ``local_sdf_gradient``
    also gives a subgradient (its ``rows`` components): the SDF of a convex solid is a
    convex function, so f(p) >= f(x) + g . (p - x) for every p."""

    rows: tuple[int, ...] = (0, 1, 2)

    def __init__(self, pose: np.ndarray) -> None:
        self.pose = np.asarray(pose, dtype=float)
        self.inverse = np.linalg.inv(self.pose)

    def local_sdf(self, *coordinates: np.ndarray) -> np.ndarray:
        return self.local_sdf_gradient(*coordinates)[0]

    def local_sdf_gradient(self, *coordinates: np.ndarray):
        raise NotImplementedError

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """SDF of ``points`` (..., 3) given in frame 0."""
        local = points @ self.inverse[:3, :3].T + self.inverse[:3, 3]
        return self.local_sdf(*(local[..., r] for r in self.rows))


def _unit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rho = np.hypot(x, y)
    safe = np.where(rho > 0, rho, 1.0)
    return rho, x / safe, y / safe


class _Pipe(_Obstacle):
    """The main pipe, infinite along z_0: |xy| - R."""

    rows = (0, 1)

    def __init__(self, radius: float) -> None:
        super().__init__(np.eye(4))
        self.radius = float(radius)

    def local_sdf(self, x, y):
        return np.hypot(x, y) - self.radius

    def local_sdf_gradient(self, x, y):
        rho, ux, uy = _unit(x, y)
        return rho - self.radius, (ux, uy)


class _SolidCylinder(_Obstacle):
    """A finite solid cylinder of ``radius``, its axis the local z, z in [-half, half]."""

    def __init__(self, pose: np.ndarray, radius: float, length: float) -> None:
        super().__init__(pose)
        self.radius, self.half = float(radius), 0.5 * float(length)

    def local_sdf(self, x, y, z):
        dr = np.hypot(x, y) - self.radius
        ds = np.abs(z) - self.half
        return np.minimum(np.maximum(dr, ds), 0.0) + np.hypot(
            np.maximum(dr, 0.0), np.maximum(ds, 0.0)
        )

    def local_sdf_gradient(self, x, y, z):
        rho, ux, uy = _unit(x, y)
        dr, ds = rho - self.radius, np.abs(z) - self.half
        mr, ms = np.maximum(dr, 0.0), np.maximum(ds, 0.0)
        out = np.hypot(mr, ms)
        f = np.minimum(np.maximum(dr, ds), 0.0) + out
        safe = np.where(out > 0, out, 1.0)
        radial = np.where(out > 0, mr / safe, dr >= ds)
        axial = np.where(out > 0, ms / safe, dr < ds) * np.sign(z)
        return f, (radial * ux, radial * uy, axial)


class _Box(_Obstacle):
    """A box of full ``size`` centred at the origin of its frame."""

    def __init__(self, pose: np.ndarray, size) -> None:
        super().__init__(pose)
        self.half = np.asarray(size, dtype=float) / 2

    def local_sdf_gradient(self, x, y, z):
        q = [np.abs(c) - h for c, h in zip((x, y, z), self.half, strict=True)]
        m = [np.maximum(c, 0.0) for c in q]
        out = np.sqrt(m[0] ** 2 + m[1] ** 2 + m[2] ** 2)
        deepest = np.maximum(np.maximum(q[0], q[1]), q[2])
        f = out + np.minimum(deepest, 0.0)
        safe = np.where(out > 0, out, 1.0)
        first_x = q[0] >= deepest
        first_y = ~first_x & (q[1] >= deepest)
        inside = (first_x, first_y, ~first_x & ~first_y)
        g = tuple(
            np.where(out > 0, mk / safe, ik) * np.sign(c)
            for mk, ik, c in zip(m, inside, (x, y, z), strict=True)
        )
        return f, g


def _inlet(R: float, l: float, z: float, radius: float, height: float) -> _SolidCylinder:
    phi = l / R
    e = np.array([math.cos(phi), math.sin(phi), 0.0])
    length = R + height
    return _SolidCylinder(_frame(np.array([0.0, 0.0, z]) + 0.5 * length * e, e), radius, length)


def inlet_sdf(
    points: np.ndarray, pipe_radius: float, l: float, z: float, radius: float, height: float
) -> np.ndarray:
    """Signed distance of ``points`` (..., 3) to the inlet (l, z, radius, height) of a pipe
    of radius ``pipe_radius``: the solid cylinder from (0, 0, z) out to R + height."""
    return _inlet(pipe_radius, l, z, radius, height).sdf(np.asarray(points, dtype=float))


def pipe_sdf(points: np.ndarray, pipe_radius: float) -> np.ndarray:
    """Signed distance of ``points`` (..., 3) to the main pipe: |xy| - R."""
    return _Pipe(pipe_radius).sdf(np.asarray(points, dtype=float))


def _scene_obstacle(item) -> _Obstacle:
    """A ``robin_pin.scene.Box`` / ``Cylinder`` read by its fields (duck-typed)."""
    if hasattr(item, "size") and hasattr(item, "rpy"):
        pose = np.eye(4)
        pose[:3, :3] = _rpy_matrix(*item.rpy)
        pose[:3, 3] = item.center
        return _Box(pose, item.size)
    if hasattr(item, "axis") and hasattr(item, "radius"):
        return _SolidCylinder(_frame(item.center, item.axis), item.radius, item.length)
    raise ValueError(f"unsupported scene obstacle {item!r} (Box and Cylinder only)")


def scene_sdf(points: np.ndarray, item) -> np.ndarray:
    """Signed distance of ``points`` (..., 3) to a scene ``Box`` or ``Cylinder``."""
    return _scene_obstacle(item).sdf(np.asarray(points, dtype=float))


def inlets_of(obstacles: Iterable) -> tuple[tuple[float, float, float, float], ...]:
    """(l, z, radius, height) of each developed-view obstacle (a ``robin_pin.Inlet``, the
    same branch cylinder whichever its envelope)."""
    return tuple((float(o.l), float(o.z), float(o.radius), float(o.height)) for o in obstacles)


# --------------------------------------------------------------------------------- result


def link_groups(links: Iterable[str]) -> dict[str, str]:
    """{link: part of the robot}. With the rail ring (a link dh_0): rail (dh_0), carriage
    (cell_1), arm (cell_2 .. cell_7), snake (cell_8 ...), probe (ee_link, ee); without it
    (the alternative chain alone) every cell is snake. Other links are their own group."""
    links = list(links)
    ring = "dh_0" in links
    out = {}
    for link in links:
        match = re.fullmatch(r"cell_(\d+)", link)
        if link in ("ee", "ee_link"):
            out[link] = "probe"
        elif link == "dh_0":
            out[link] = "rail"
        elif match and ring:
            k = int(match.group(1))
            out[link] = "carriage" if k == 1 else "arm" if k <= 7 else "snake"
        elif match:
            out[link] = "snake"
        else:
            out[link] = link
    return out


@dataclass(frozen=True)
class ReplayResult:
    """Clearances along a trajectory of T configurations.

    ``clearance`` (T, links, obstacles) [m]: the smallest SDF over each link's samples
    (NaN for an excluded pair: the pipe-exempt links against the pipe); ``links`` and
    ``obstacles`` name the axes; ``covering`` (links,) the sampling bound delta [m] of
    each link (the truth is in [clearance - delta, clearance] for separated bodies).
    """

    clearance: np.ndarray
    links: tuple[str, ...]
    obstacles: tuple[str, ...]
    covering: np.ndarray

    def _obstacle(self, obstacle: str | int) -> int:
        return obstacle if isinstance(obstacle, int) else self.obstacles.index(obstacle)

    def _masked(self) -> np.ndarray:
        return np.where(np.isnan(self.clearance), np.inf, self.clearance)

    def worst(
        self, obstacle: str | int | None = None, links: Iterable[str] | None = None
    ) -> tuple[int, str, str, float]:
        """(step, link, obstacle, distance) of the smallest clearance (of one obstacle and
        of some links if given)."""
        c = self._masked()
        if obstacle is not None:
            j = self._obstacle(obstacle)
            c = np.where(np.arange(c.shape[2]) == j, c, np.inf)
        if links is not None:
            keep = np.isin(self.links, list(links))
            c = np.where(keep[None, :, None], c, np.inf)
        t, i, j = np.unravel_index(int(np.argmin(c)), c.shape)
        return int(t), self.links[i], self.obstacles[j], float(c[t, i, j])

    def min_per_link(self, obstacle: str | int) -> dict[str, float]:
        """{link: smallest clearance over the steps} to one obstacle (excluded links left
        out)."""
        j = self._obstacle(obstacle)
        column = self.clearance[:, :, j]
        return {
            link: float(column[:, i].min())
            for i, link in enumerate(self.links)
            if not np.isnan(column[:, i]).all()
        }

    def per_step(self, obstacle: str | int | None = None) -> np.ndarray:
        """(T,) smallest clearance over the links (to one obstacle, or to all)."""
        c = self._masked()
        if obstacle is not None:
            return c[:, :, self._obstacle(obstacle)].min(axis=1)
        return c.min(axis=(1, 2))

    def min_per_group(
        self, groups: Mapping[str, str] | None = None
    ) -> dict[str, dict[str, tuple[float, int, str]]]:
        """{group: {obstacle: (distance, step, link)}}, the worst of each link group (by
        :func:`link_groups` unless ``groups`` maps link -> group)."""
        c = self._masked()
        default = link_groups(self.links)
        out: dict[str, dict[str, tuple[float, int, str]]] = {}
        for i, link in enumerate(self.links):
            group = (groups or {}).get(link, default[link])
            entry = out.setdefault(group, {})
            for j, obstacle in enumerate(self.obstacles):
                if not np.isfinite(c[:, i, j]).any():
                    continue
                t = int(np.argmin(c[:, i, j]))
                value = float(c[t, i, j])
                if obstacle not in entry or value < entry[obstacle][0]:
                    entry[obstacle] = (value, t, link)
        return out

    def format(self) -> str:
        """A text table of :meth:`min_per_group` [mm]."""
        table = self.min_per_group()
        width = max(len(o) for o in self.obstacles)
        lines = []
        for group, entry in table.items():
            for obstacle in self.obstacles:
                if obstacle in entry:
                    value, step, link = entry[obstacle]
                    lines.append(
                        f"{group:>9} {obstacle:>{width}} {1e3 * value:9.2f} mm"
                        f"  (step {step}, {link})"
                    )
        return "\n".join(lines)


# --------------------------------------------------------------------------------- replay


@dataclass
class _Level:
    """Nodes of one level of the evaluation tree, coordinates in their link's frame, stored
    by component (3, N): ``rep`` the representative sample, ``offset`` from it to the
    centre of the bounding box of the node's samples, ``half`` that box's half size;
    ``radius`` (N,) the farthest sample from ``rep``; ``owner`` (N,) the link (position
    among the moving links); the children (nodes of the level below) of node k are
    ``cstart[k]`` .. ``cstart[k] + ccount[k] - 1``."""

    rep: np.ndarray
    offset: np.ndarray
    half: np.ndarray
    radius: np.ndarray
    owner: np.ndarray
    cstart: np.ndarray
    ccount: np.ndarray


def _level(points: np.ndarray, owner: np.ndarray, label: np.ndarray, below: np.ndarray) -> _Level:
    """The nodes made of the (sorted) samples ``points`` grouped by ``label`` (0 .. count-1,
    contiguous runs), whose children are the groups ``below`` (contiguous runs inside)."""
    first = np.r_[0, np.flatnonzero(np.diff(label)) + 1]
    last = np.r_[first[1:], len(label)] - 1
    n = np.diff(np.r_[first, len(label)])[:, None]
    centroid = np.add.reduceat(points, first, axis=0) / n
    distance = np.linalg.norm(points - centroid[label], axis=1)
    # the sample nearest the centroid: the first of its group in (label, distance) order
    nearest = np.lexsort((distance, label))[first]
    rep = points[nearest]
    lo = np.minimum.reduceat(points, first, axis=0)
    hi = np.maximum.reduceat(points, first, axis=0)
    radius = np.maximum.reduceat(np.linalg.norm(points - rep[label], axis=1), first)
    return _Level(
        rep=np.ascontiguousarray(rep.T),
        offset=np.ascontiguousarray((0.5 * (lo + hi) - rep).T),
        half=np.ascontiguousarray((0.5 * (hi - lo)).T),
        radius=radius,
        owner=owner[first],
        cstart=below[first],
        ccount=below[last] - below[first] + 1,
    )


@dataclass(frozen=True)
class _LinkSamples:
    name: str
    frame: int
    static: bool
    points: np.ndarray  # (N, 3) in the link frame
    covering: float


class Replay:
    """The oracle for one robot (URDF string) and one plant.

    ``pipe_radius`` R [m]; ``inlets`` (l, z, radius, height) [m] each (see
    :func:`inlets_of`); ``scene``: ``robin_pin.scene.Box`` / ``Cylinder`` objects (any
    object with their fields); ``spacing``: the largest sample spacing [m], and
    ``relative`` times a primitive's smallest extent; ``pipe_exempt``: links not checked
    against the pipe (default: :data:`PIPE_EXEMPT` on a robot with the rail ring, a link
    ``dh_0`` with geometry; none on the alternative chain alone); ``patch`` [m] and
    ``levels``: the voxels of the evaluation tree (speed only, not the result).

    Attributes: ``links`` (names, in URDF order, of the links with collision geometry),
    ``obstacle_names`` ("pipe", "inlet_0", ..., then the scene names), ``covering``
    (links,) the sampling bound delta [m], ``valid`` (links, obstacles) the checked pairs,
    ``model`` the oracle's own Pinocchio model.
    """

    def __init__(
        self,
        urdf: str,
        pipe_radius: float,
        inlets: Sequence[Sequence[float]] = (),
        scene: Sequence = (),
        *,
        spacing: float = SPACING,
        relative: float = RELATIVE_SPACING,
        pipe_exempt: Sequence[str] | None = None,
        patch: float = PATCH,
        levels: int = LEVELS,
    ) -> None:
        self.model = pin.buildModelFromXML(urdf)
        self.data = self.model.createData()
        self.pipe_radius = float(pipe_radius)
        self.spacing = float(spacing)
        # obstacles
        self.obstacle_names: tuple[str, ...] = (PIPE,)
        self._obstacles: list = [_Pipe(pipe_radius)]
        for i, inlet in enumerate(inlets):
            l, z, radius, height = (float(v) for v in inlet)
            self._obstacles.append(_inlet(self.pipe_radius, l, z, radius, height))
            self.obstacle_names += (f"inlet_{i}",)
        for k, item in enumerate(scene):
            self._obstacles.append(_scene_obstacle(item))
            name = str(getattr(item, "name", f"scene_{k}"))
            self.obstacle_names += (name if name not in self.obstacle_names else f"{name}_{k}",)
        # links and their samples
        per_link: dict[str, list[tuple[np.ndarray, float]]] = {}
        for primitive in parse_collisions(urdf):
            per_link.setdefault(primitive.link, []).append(
                sample_primitive(primitive, spacing, relative)
            )
        self._links: list[_LinkSamples] = []
        for name, samples in per_link.items():
            if not self.model.existFrame(name, pin.BODY):
                raise ValueError(f"link {name!r} has no body frame in the Pinocchio model")
            frame = self.model.getFrameId(name, pin.BODY)
            parent = self.model.frames[frame]
            joint = parent.parentJoint if hasattr(parent, "parentJoint") else parent.parent
            points = np.unique(np.concatenate([s[0] for s in samples]).round(12), axis=0)
            self._links.append(
                _LinkSamples(name, frame, joint == 0, points, max(s[1] for s in samples))
            )
        self.links: tuple[str, ...] = tuple(s.name for s in self._links)
        self.covering = np.array([s.covering for s in self._links])
        # pairs: valid[i, j] = link i is checked against obstacle j
        self.valid = np.ones((len(self.links), len(self.obstacle_names)), dtype=bool)
        if pipe_exempt is None:  # the rail ring and its carriage, on a robot that has the ring
            pipe_exempt = PIPE_EXEMPT if "dh_0" in self.links else ()
        for i, name in enumerate(self.links):
            if name in pipe_exempt:
                self.valid[i, 0] = False
        self._moving = [i for i, s in enumerate(self._links) if not s.static]
        self._static = [i for i, s in enumerate(self._links) if s.static]
        if not self._moving:
            raise ValueError("the URDF has no moving link with collision geometry")
        self._build_tree(patch, levels)
        self._static_values = self._evaluate_static()

    @classmethod
    def for_scenario(cls, scenario, scene: Sequence | None = None, **options) -> Replay:
        """The oracle of a ``robin_pin.Scenario``: its robot, pipe, inlets and (unless
        ``scene`` is given) its scene obstacles, if it has any."""
        import robin_pin

        if scene is None:
            scene = getattr(scenario, "scene", ())
        urdf = robin_pin.urdf_string(scenario.variant, **scenario.robot_parameters)
        return cls(urdf, scenario.pipe_radius, inlets_of(scenario.obstacles), scene, **options)

    @property
    def sample_count(self) -> int:
        """Surface samples of all links."""
        return int(sum(len(s.points) for s in self._links))

    # ---------------------------------------------------------------------- internals

    def _build_tree(self, patch: float, levels: int) -> None:
        """A voxel tree over the moving links' samples: level 0 the samples, level k in 1 ..
        ``levels`` the voxels of edge ``patch * 2**(k - 1)`` in each link's frame (nested:
        a voxel's integer key is its children's halved), level ``levels + 1`` one root per
        link. The samples are sorted so that every node's samples, and its children, are
        contiguous."""
        points = np.concatenate([self._links[i].points for i in self._moving])
        link = np.concatenate(
            [np.full(len(self._links[i].points), k) for k, i in enumerate(self._moving)]
        )
        key = np.floor(points / patch).astype(np.int64)
        labels = []  # per level 1 .. levels: a voxel id unique over the links
        for k in range(1, levels + 1):
            voxel = np.column_stack([link, key >> (k - 1)])
            labels.append(np.unique(voxel, axis=0, return_inverse=True)[1].ravel())
        order = np.lexsort((*labels, link))  # the last key is the primary one
        points, link = points[order], link[order]
        runs = [np.arange(len(points))]  # level 0: each sample its own node
        for label in [*(lab[order] for lab in labels), link]:
            runs.append(np.cumsum(np.r_[0, np.diff(label) != 0]))
        self._tree: list[_Level] = [
            _Level(
                rep=np.ascontiguousarray(points.T),
                offset=np.zeros((3, len(points))),
                half=np.zeros((3, len(points))),
                radius=np.zeros(len(points)),
                owner=link,
                cstart=np.zeros(len(points), dtype=np.int64),
                ccount=np.zeros(len(points), dtype=np.int64),
            )
        ]
        for k in range(1, levels + 2):
            self._tree.append(_level(points, link, runs[k], runs[k - 1]))

    def _placements(self, qs: np.ndarray, links: Sequence[int]) -> np.ndarray:
        """(T, len(links), 4, 4) placements of the links' body frames in frame 0."""
        frames = [self._links[i].frame for i in links]
        out = np.empty((len(qs), len(frames), 4, 4))
        model, data = self.model, self.data
        for t, q in enumerate(qs):
            pin.framesForwardKinematics(model, data, q)
            for k, frame in enumerate(frames):
                out[t, k] = data.oMf[frame].homogeneous
        return out

    def _evaluate_static(self) -> np.ndarray:
        """(static links, obstacles) clearances of the links fixed to the world."""
        if not self._static:
            return np.empty((0, len(self._obstacles)))
        q = pin.neutral(self.model)
        placement = self._placements(q[None], self._static)[0]
        out = np.empty((len(self._static), len(self._obstacles)))
        for k, i in enumerate(self._static):
            world = self._links[i].points @ placement[k, :3, :3].T + placement[k, :3, 3]
            for j, obstacle in enumerate(self._obstacles):
                out[k, j] = obstacle.sdf(world).min() if self.valid[i, j] else np.nan
        return out

    def _check(self, qs) -> np.ndarray:
        qs = np.asarray(qs, dtype=float)
        if qs.ndim == 1:
            qs = qs[None]
        if qs.ndim != 2 or qs.shape[1] != self.model.nq:
            raise ValueError(f"configurations must be (T, {self.model.nq}), got {qs.shape}")
        if not np.all(np.isfinite(qs)):
            raise ValueError("configurations must be finite")
        return qs

    def _chunk(self, placements: np.ndarray) -> np.ndarray:
        """(Tc, moving links, obstacles) clearances for the link placements (Tc, moving,
        4, 4) of a chunk of steps. Branch and bound down the tree from each link's root:
        a node's children are evaluated only if the node's lower bound is not above the
        best sample value found so far, and the bound is rigorous (convexity of the SDF
        over the bounding box of the node's samples, or the Lipschitz bound with its
        radius), so the result is the minimum over all samples."""
        tc, moving = placements.shape[:2]
        top = len(self._tree) - 1
        out = np.full((tc, moving, len(self._obstacles)), np.nan)
        for j, obstacle in enumerate(self._obstacles):
            active = self.valid[self._moving, j]
            if not active.any():
                continue
            nr = len(obstacle.rows)
            # the link samples straight into the obstacle frame: A = pose^-1 T_link
            A = np.matmul(obstacle.inverse[list(obstacle.rows)], placements)
            A = np.ascontiguousarray(A.transpose(2, 3, 0, 1)).reshape(nr, 4, tc * moving)
            best = np.full(tc * moving, np.inf)  # flat (step, link) index
            pair = np.flatnonzero(np.broadcast_to(active, (tc, moving)))
            k_idx = pair % moving  # the roots are the links
            for level in range(top, 0, -1):
                if not k_idx.size:
                    break
                node, below = self._tree[level], self._tree[level - 1]
                counts = node.ccount[k_idx]
                first = np.cumsum(counts) - counts
                row = np.repeat(np.arange(k_idx.size), counts)
                child = np.arange(row.size) + np.repeat(node.cstart[k_idx] - first, counts)
                Ac = np.take(A, pair[row], axis=2)  # (rows, 4, children)
                p = np.take(below.rep, child, axis=1)
                local = [
                    p[0] * Ac[r, 0] + p[1] * Ac[r, 1] + p[2] * Ac[r, 2] + Ac[r, 3]
                    for r in range(nr)
                ]
                if level == 1:  # the children are the samples
                    f = obstacle.local_sdf(*local)
                    np.minimum.at(best, pair, np.minimum.reduceat(f, first))
                    break
                f, g = obstacle.local_sdf_gradient(*local)
                np.minimum.at(best, pair, np.minimum.reduceat(f, first))
                offset = np.take(below.offset, child, axis=1)
                half = np.take(below.half, child, axis=1)
                convex = f.copy()
                for i in range(3):
                    gi = g[0] * Ac[0, i]
                    for r in range(1, nr):
                        gi += g[r] * Ac[r, i]
                    convex += gi * offset[i] - np.abs(gi) * half[i]
                bound = np.maximum(convex, f - np.take(below.radius, child))
                keep = np.flatnonzero(bound <= np.take(best, pair)[row] + _SLACK)
                pair, k_idx = pair[row[keep]], child[keep]
            best = best.reshape(tc, moving)
            best[:, ~active] = np.nan
            out[:, :, j] = best
        return out

    # --------------------------------------------------------------------------- API

    def clearances(self, qs) -> ReplayResult:
        """Clearances of every link to every obstacle at each configuration of ``qs``
        (T, nq) (or (nq,)): a :class:`ReplayResult`."""
        qs = self._check(qs)
        out = np.empty((len(qs), len(self.links), len(self._obstacles)))
        out[:, self._static] = self._static_values[None]
        for a in range(0, len(qs), _CHUNK_STEPS):
            placements = self._placements(qs[a : a + _CHUNK_STEPS], self._moving)
            out[a : a + _CHUNK_STEPS, self._moving] = self._chunk(placements)
        return ReplayResult(out, self.links, self.obstacle_names, self.covering.copy())

    def brute_force(self, q) -> np.ndarray:
        """(links, obstacles) clearances at one configuration from every sample (no
        tree); NaN for the excluded pairs."""
        q = self._check(q)[0]
        placement = self._placements(q[None], range(len(self._links)))[0]
        out = np.full((len(self.links), len(self._obstacles)), np.nan)
        for i, link in enumerate(self._links):
            world = link.points @ placement[i, :3, :3].T + placement[i, :3, 3]
            for j, obstacle in enumerate(self._obstacles):
                if self.valid[i, j]:
                    out[i, j] = obstacle.sdf(world).min()
        return out

    def closest(self, q, link: str, obstacle: str) -> tuple[np.ndarray, float]:
        """The sample of ``link`` nearest ``obstacle`` at ``q`` (frame 0) and its SDF."""
        q = self._check(q)[0]
        i, j = self.links.index(link), self.obstacle_names.index(obstacle)
        placement = self._placements(q[None], [i])[0, 0]
        world = self._links[i].points @ placement[:3, :3].T + placement[:3, 3]
        value = self._obstacles[j].sdf(world)
        k = int(np.argmin(value))
        return world[k], float(value[k])

    def link_points(self, q, link: str) -> np.ndarray:
        """The samples (N, 3) of ``link`` in frame 0 at ``q``."""
        q = self._check(q)[0]
        i = self.links.index(link)
        placement = self._placements(q[None], [i])[0, 0]
        return self._links[i].points @ placement[:3, :3].T + placement[:3, 3]
