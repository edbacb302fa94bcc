"""Exact 3D distances (coal through Pinocchio) between a robot's collision geometry and an
:class:`~robin_pin.clearance.environment.Environment`: :class:`ClearanceModel`, its pairs
and their default exclusions, a failed coal query recomputed."""

from __future__ import annotations

import math
import types
from collections.abc import Iterable, Sequence

import coal
import numpy as np
import pinocchio as pin

from robin_pin.bodies import ON_PIPE_LINKS
from robin_pin.clearance.environment import PIPE, Environment
from robin_pin.clearance.results import Clearance, ClearanceTrace
from robin_pin.exceptions import ParameterError
from robin_pin.kinematics import check_vector

#: (link, environment object) pairs excluded by default: the rail ring and the links whose
#: distance to the pipe no joint changes (:data:`robin_pin.bodies.ON_PIPE_LINKS`: the
#: carriage and the radial post of joint 2). Links the robot does not have are skipped.
DEFAULT_EXCLUDE: tuple[tuple[str, str], ...] = (
    ("dh_0", PIPE),
    *((link, PIPE) for link in ON_PIPE_LINKS),
)
#: A coal distance at or beyond this [m] (or non-finite) is a failed query, recomputed.
ABSURD_DISTANCE = 1e6


def _link_of(model: pin.Model, geometry: pin.GeometryObject) -> str:
    return model.frames[geometry.parentFrame].name


class ClearanceModel:
    """Exact 3D distances between ``robot`` (a ``pin.RobotWrapper`` with a collision model)
    and an :class:`Environment`.

    ``exclude``: pairs that are not computed, each a link name (that link against every
    object) or a ``(link, object)`` pair; ``None`` (default) is :data:`DEFAULT_EXCLUDE` for
    the links the robot has. Link names are those of the collision geometries' parent frames.
    """

    def __init__(
        self,
        robot: pin.RobotWrapper,
        environment: Environment,
        exclude: Iterable[str | tuple[str, str]] | None = None,
    ) -> None:
        if not isinstance(robot, pin.RobotWrapper) or not isinstance(
            getattr(robot, "collision_model", None), pin.GeometryModel
        ):
            raise ParameterError(
                f"robot must be a pin.RobotWrapper with a collision model, got {robot!r}"
            )
        if not isinstance(environment, Environment):
            raise ParameterError(f"environment must be an Environment, got {environment!r}")
        # its own copies of the robot (later changes to the caller's do not reach it; copies
        # and pickles are built anew from them, :meth:`__reduce__`)
        self.model = pin.Model(robot.model)
        self.data = self.model.createData()
        self.environment = environment
        robot_geometry = robot.collision_model.clone()
        self._robot_geometry = robot_geometry
        if robot_geometry.ngeoms == 0:
            raise ParameterError(f"robot {self.model.name!r} has no collision geometry")
        links = {g.name: _link_of(self.model, g) for g in robot_geometry.geometryObjects}
        self.links = tuple(dict.fromkeys(links.values()))
        clash = sorted(set(links) & set(environment.names))
        if clash:
            raise ParameterError(f"robot geometry named like environment objects: {clash}")
        excluded = self._exclusions(exclude)
        self.excluded: frozenset[tuple[str, str]] = frozenset(excluded)
        # ``exclude`` as given, checked (None: the default for the links the robot has)
        self._exclude = None if exclude is None else sorted(excluded)

        geometry = robot_geometry.clone()
        geometry.removeAllCollisionPairs()
        robot_ids = list(range(geometry.ngeoms))
        env_ids = [
            geometry.addGeometryObject(pin.GeometryObject(o.name, 0, 0, o.placement, o.geometry))
            for o in environment.objects
        ]
        self.pairs: list[tuple[str, str]] = []
        for i in robot_ids:
            name = geometry.geometryObjects[i].name
            for obj, j in zip(environment.objects, env_ids, strict=True):
                if (links[name], obj.name) in excluded:
                    continue
                geometry.addCollisionPair(pin.CollisionPair(i, j))
                self.pairs.append((name, obj.name))
        if not self.pairs:
            raise ParameterError("every (link, object) pair is excluded: nothing to compute")
        self.geometry_model = geometry
        self.geometry_data = geometry.createData()
        self._geometry_links = types.MappingProxyType(links)
        self._pair_links = [links[g] for g, _ in self.pairs]
        self._pair_objects = [o for _, o in self.pairs]
        self._link_index = {name: k for k, name in enumerate(self.links)}
        self._object_index = {name: k for k, name in enumerate(environment.names)}

    def __reduce__(self) -> tuple:
        """Copies and pickles are built anew from the model's own robot model, collision
        model (cloned: a copy shares no shapes), environment and exclusions, and given its
        coal state (the warm starts of every pair): they compute the same distances, bit
        for bit (a ``pin.GeometryData`` does not pickle, its serialised text does)."""
        return (
            _rebuild_clearance_model,
            (
                pin.Model(self.model),
                self._robot_geometry.clone(),
                self.environment,
                self._exclude,
                self.geometry_data.saveToString(),
            ),
        )

    def _exclusions(self, exclude) -> set[tuple[str, str]]:
        objects = self.environment.names
        if exclude is None:  # the rail ring marks a robot on its rail round the pipe
            return set(DEFAULT_EXCLUDE) if "dh_0" in self.links else set()
        if isinstance(exclude, str):
            raise ParameterError(
                f"exclude must be a sequence of link names or (link, object) pairs, got "
                f"{exclude!r} (did you mean [{exclude!r}]?)"
            )
        out: set[tuple[str, str]] = set()
        for item in exclude:
            if isinstance(item, str):
                link, names = item, objects
            elif (
                isinstance(item, Sequence)
                and len(item) == 2
                and all(isinstance(x, str) for x in item)
            ):
                link, names = item[0], (item[1],)
                if item[1] not in objects:
                    raise ParameterError(
                        f"exclude: unknown environment object {item[1]!r}; objects: "
                        f"{', '.join(objects)}"
                    )
            else:
                raise ParameterError(
                    f"exclude items must be a link name or a (link, object) pair, got {item!r}"
                )
            if link not in self.links:
                raise ParameterError(
                    f"exclude: link {link!r} has no collision geometry; links: "
                    f"{', '.join(self.links)}"
                )
            out.update((link, name) for name in names)
        return out

    def _compute(self, q: object) -> np.ndarray:
        q = check_vector(q, self.model.nq, "q")
        pin.computeDistances(self.model, self.data, self.geometry_model, self.geometry_data, q)
        values = np.array([r.min_distance for r in self.geometry_data.distanceResults])
        for k in np.flatnonzero(~(np.abs(values) < ABSURD_DISTANCE)):
            values[k] = self._recompute(int(k))
        return values

    def _recompute(self, k: int) -> float:
        """Pair k from scratch with coal (no warm start); -inf if it still fails while the
        two solids collide (in contact, depth unknown)."""
        pair = self.geometry_model.collisionPairs[k]
        objects = self.geometry_model.geometryObjects
        poses = [self.geometry_data.oMg[i] for i in (pair.first, pair.second)]
        shapes = [objects[i].geometry for i in (pair.first, pair.second)]
        transforms = [coal.Transform3s(m.rotation, m.translation) for m in poses]
        result = coal.DistanceResult()
        value = coal.distance(
            shapes[0], transforms[0], shapes[1], transforms[1], coal.DistanceRequest(), result
        )
        if abs(value) < ABSURD_DISTANCE:
            return float(value)
        collision = coal.CollisionResult()
        coal.collide(
            shapes[0], transforms[0], shapes[1], transforms[1], coal.CollisionRequest(), collision
        )
        if collision.isCollision():
            return -math.inf
        unsigned = coal.DistanceRequest()
        unsigned.enable_signed_distance = False
        return float(
            coal.distance(
                shapes[0], transforms[0], shapes[1], transforms[1], unsigned, coal.DistanceResult()
            )
        )

    def distances(self, q: object) -> Clearance:
        """The 3D clearance at configuration ``q`` (n,) [rad]."""
        values = self._compute(q)
        best = int(np.argmin(values))
        result = self.geometry_data.distanceResults[best]
        per_link: dict[str, float] = {}
        per_object: dict[str, float] = {}
        for d, link, obj in zip(values, self._pair_links, self._pair_objects, strict=True):
            per_link[link] = min(per_link.get(link, math.inf), float(d))
            per_object[obj] = min(per_object.get(obj, math.inf), float(d))
        geometry, obstacle = self.pairs[best]
        # pair (robot geometry, object): point 1 on the robot, point 2 on the object
        return Clearance(
            distance=float(values[best]),
            link=self._geometry_links[geometry],
            geometry=geometry,
            obstacle=obstacle,
            robot_point=np.array(result.getNearestPoint1()),
            obstacle_point=np.array(result.getNearestPoint2()),
            per_link=types.MappingProxyType(per_link),
            per_obstacle=types.MappingProxyType(per_object),
            per_pair=types.MappingProxyType(
                {pair: float(d) for pair, d in zip(self.pairs, values, strict=True)}
            ),
            _links=self._geometry_links,
        )

    def distance(self, q: object) -> float:
        """The smallest 3D clearance [m] at ``q`` (the cheap call)."""
        return float(self._compute(q).min())

    def pair_distances(self, q: object) -> np.ndarray:
        """The signed distance [m] of every pair at ``q``, shape ``(len(pairs),)`` in the
        order of :attr:`pairs` (one coal query, as :meth:`distance`)."""
        return self._compute(q)

    def along(self, qs: object) -> ClearanceTrace:
        """The clearances along configurations ``qs`` (T, n)."""
        qs = np.asarray(qs, dtype=float)
        if qs.ndim != 2 or qs.shape[1] != self.model.nq:
            raise ParameterError(f"qs must have shape (T, {self.model.nq}), got {qs.shape}")
        objects = self.environment.names
        T = len(qs)
        per_object = np.full((T, len(objects)), math.inf)
        per_link = np.full((T, len(self.links)), math.inf)
        link_cols = np.array([self._link_index[n] for n in self._pair_links])
        obj_cols = np.array([self._object_index[n] for n in self._pair_objects])
        best_link, best_obj = [], []
        for t, q in enumerate(qs):
            values = self._compute(q)
            np.minimum.at(per_object[t], obj_cols, values)
            np.minimum.at(per_link[t], link_cols, values)
            best = int(np.argmin(values))
            best_link.append(self._pair_links[best])
            best_obj.append(self._pair_objects[best])
        return ClearanceTrace(
            distance=per_object.min(axis=1),
            link=tuple(best_link),
            obstacle=tuple(best_obj),
            obstacles=objects,
            per_obstacle=per_object,
            links=self.links,
            per_link=per_link,
        )


def _rebuild_clearance_model(
    model: pin.Model,
    collision: pin.GeometryModel,
    environment: Environment,
    exclude: list[tuple[str, str]] | None,
    state: str,
) -> ClearanceModel:
    """A :class:`ClearanceModel` built from the parts of another
    (:meth:`ClearanceModel.__reduce__`), with its coal state ``state``."""
    clearance = ClearanceModel(pin.RobotWrapper(model, collision, None), environment, exclude)
    clearance.geometry_data.loadFromString(state)
    return clearance
