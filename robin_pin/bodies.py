"""The robot's collision bodies for the JOG's 3D safety layer: capsules from the URDF.

Every collision primitive of the URDF (``robot.collision_model``) becomes one capsule, a
segment a-b in the frame of its link plus a radius, that encloses it (tested on the
primitives' corners and rims, ``tests/test_bodies.py``):

- a slender cylinder (half-length b >= 2 r): the segment is its axis, the radius r (the
  caps stick out r beyond the flat ends, into the next actuator);
- a squat cylinder: its axis shortened to half-length b - r / 2 (>= 0), radius
  sqrt(r^2 + (b - a)^2), so that the rim lies on the capsule's caps;
- a box: along its longest side, c the half-diagonal of the cross-section, the same rule
  with c for r.

Bodies are named by their link and grouped (:data:`robin_pin.safety_report.GROUPS`):
``probe`` is the link ``ee`` (the probe, whose underside is its contact face), ``holder``
the link ``ee_link`` (the probe holder link from the last actuator to ``ee``), ``arm``
everything else that moves. The fixed rail ring (link ``dh_0``, 24 boxes round the pipe)
becomes one torus (:class:`Rail`), its tube enclosing the boxes' corners. The SRDF's
collision pairs (``robot.collision_model.collisionPairs``, those not disabled) say which
bodies are checked against each other and against the rail.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from robin_pin.exceptions import ParameterError
from robin_pin.safety_report import GROUPS

#: Link of the probe body and of the probe holder link.
PROBE_LINK, HOLDER_LINK, RAIL_LINK = "ee", "ee_link", "dh_0"
#: Links never checked against the main pipe: the carriage runs on the rail round it, and
#: joints 1 and 2 turn about the pipe axis and a radius, so no joint changes cell_2's distance.
ON_PIPE_LINKS: tuple[str, ...] = ("cell_1", "cell_2")


class Capsule(NamedTuple):
    """A segment ``a``-``b`` (3,) [m] in the frame of its link ``name`` (a Pinocchio frame)
    swept by a sphere of ``radius`` [m]; ``group`` its index in :data:`GROUPS`."""

    name: str
    a: np.ndarray
    b: np.ndarray
    radius: float
    group: int


class Rail(NamedTuple):
    """The fixed rail ring: a torus round the pipe axis, circle of ``radius`` [m] in the
    plane z = ``z`` of frame 0, tube of radius ``tube`` [m]."""

    radius: float
    z: float
    tube: float


class RobotBodies(NamedTuple):
    """The capsules, the rail (None without one) and the checked body pairs: ``pairs``
    (P, 2) int indices into ``capsules``, ``rail_pairs`` the capsules checked against the
    rail."""

    capsules: tuple[Capsule, ...]
    rail: Rail | None
    pairs: np.ndarray
    rail_pairs: np.ndarray


def _axis_capsule(half_length: float, radius: float) -> tuple[float, float]:
    """Half-length of the segment and radius of the capsule round a solid of revolution of
    ``half_length`` and ``radius`` along the same axis (the rules of the module doc)."""
    if half_length >= 2.0 * radius:
        return half_length, radius
    a = max(half_length - 0.5 * radius, 0.0)
    return a, math.hypot(radius, half_length - a)


def enclosing_capsule(
    geometry: coal.CollisionGeometry, placement: pin.SE3
) -> tuple[np.ndarray, np.ndarray, float]:
    """Ends a, b (3,) [m] and radius [m] of a capsule enclosing a coal ``Cylinder`` or
    ``Box`` at ``placement`` (in the frame the ends are given in)."""
    if isinstance(geometry, coal.Cylinder):
        half, axis = geometry.halfLength, 2
        a, radius = _axis_capsule(half, geometry.radius)
    elif isinstance(geometry, coal.Box):
        halves = np.asarray(geometry.halfSide, dtype=float)
        axis = int(np.argmax(halves))
        others = np.delete(halves, axis)
        a, radius = _axis_capsule(float(halves[axis]), float(np.hypot(*others)))
    else:
        raise ParameterError(
            f"collision geometry {type(geometry).__name__} is not supported for the safety "
            "bodies; use a box or a cylinder"
        )
    direction = placement.rotation[:, axis]
    centre = placement.translation
    return centre - a * direction, centre + a * direction, radius


def _group(link: str) -> int:
    if link == PROBE_LINK:
        return GROUPS.index("probe")
    if link == HOLDER_LINK:
        return GROUPS.index("holder")
    return GROUPS.index("arm")


def _rail(geometries: list[pin.GeometryObject]) -> Rail:
    """The torus that encloses the rail ring's boxes (dh_0 hangs on the universe joint, so
    their placements are in frame 0)."""
    corner_list: list[np.ndarray] = []
    centre_list: list[np.ndarray] = []
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)
    for g in geometries:
        if not isinstance(g.geometry, coal.Box):
            raise ParameterError(f"rail geometry {g.name!r} must be a box")
        corner_list += [g.placement.act(s * np.asarray(g.geometry.halfSide)) for s in signs]
        centre_list.append(g.placement.translation)
    corners, centres = np.array(corner_list), np.array(centre_list)
    radius = float(np.mean(np.hypot(centres[:, 0], centres[:, 1])))
    z = float(np.mean(centres[:, 2]))
    rho = np.hypot(corners[:, 0], corners[:, 1])
    tube = float(np.max(np.hypot(rho - radius, corners[:, 2] - z)))
    return Rail(radius, z, tube)


def robot_bodies(robot: pin.RobotWrapper) -> RobotBodies:
    """The safety bodies of ``robot`` (a ``pin.RobotWrapper`` with a collision model, e.g.
    :func:`robin_pin.load`), in the order of its collision geometries."""
    collision = getattr(robot, "collision_model", None)
    if not isinstance(collision, pin.GeometryModel) or collision.ngeoms == 0:
        raise ParameterError(
            f"robot must be a pin.RobotWrapper with collision geometry for the 3D safety "
            f"layer, got {robot!r} (or pass safety=None)"
        )
    model = robot.model
    capsules: list[Capsule] = []
    index: dict[int, int] = {}  # geometry -> capsule
    rail_geometries, rail_ids = [], set()
    for k, g in enumerate(collision.geometryObjects):
        frame = model.frames[g.parentFrame]
        if frame.name == RAIL_LINK:
            rail_geometries.append(g)
            rail_ids.add(k)
            continue
        # geometry placements are in the parent joint's frame: bring them into the link's
        in_link = pin.SE3(frame.placement).inverse() * g.placement
        a, b, radius = enclosing_capsule(g.geometry, in_link)
        index[k] = len(capsules)
        capsules.append(Capsule(frame.name, a, b, radius, _group(frame.name)))
    rail = _rail(rail_geometries) if rail_geometries else None
    pairs, rail_pairs = set(), set()
    for pair in collision.collisionPairs:
        i, j = pair.first, pair.second
        if i in rail_ids and j in index:
            rail_pairs.add(index[j])
        elif j in rail_ids and i in index:
            rail_pairs.add(index[i])
        elif i in index and j in index and capsules[index[i]].name != capsules[index[j]].name:
            pairs.add(tuple(sorted((index[i], index[j]))))
    return RobotBodies(
        tuple(capsules),
        rail,
        np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2),
        np.array(sorted(rail_pairs), dtype=np.int64),
    )
