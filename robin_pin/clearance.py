"""Exact 3D clearance between the robot's collision geometry and the plant (coal via Pinocchio).

The developed view models a branch-pipe inlet (:class:`robin_pin.plant.Inlet`) as a circle or
its exact envelope on the unrolled pipe surface. The 3D truth behind it: the main pipe
(:class:`robin_pin.plant.Pipe`) is a long solid cylinder of radius R along z_0 and every
inlet a solid cylinder of radius r perpendicular to it, its axis radial at angle
phi0 = l / R and axial position z, from the pipe axis out to ``R + height``::

    env = Environment(pipe_radius=0.203, inlets=scenario.obstacles)
    model = ClearanceModel(robot, env)
    c = model.distances(q)
    c.distance, c.link, c.obstacle, c.per_link["cell_7"]

The robot's collision geometry (primitives from the xacro, geometry names ``<link>_<k>``)
and the environment objects (``pipe``, ``inlet_0``, ``inlet_1`` ...) are put into one
``pin.GeometryModel`` with a collision pair for every (robot geometry, environment object)
that is not excluded; ``pin.computeDistances`` (coal, signed: negative = penetration depth)
does the rest. By default the links that sit on the pipe by design are excluded from the
pipe (not from the inlets): ``dh_0`` (the fixed rail ring round the pipe), ``cell_1`` (the
carriage running on it, whose box touches the pipe surface) and ``cell_2`` (the radial
post of joint 2, whose distance to the pipe no joint changes); a robot without the rail
ring (the alternative part alone) has no default exclusions.

Accuracy: coal's GJK/EPA tolerance (1e-6, its default) and its warm start from the previous
call make a distance good to a few micrometres, and two calls at the same configuration
may differ at that level. A pair whose result comes back non-finite or absurd (an EPA
failure, seen with much tighter tolerances in deep penetration) is recomputed with
``coal.distance`` from scratch.

:class:`ClearanceGuard` turns the clearance into a JOG guard (``JogController(guard=...)``):
it slows a step that approaches the plant within ``slow`` (2 cm by default, as MoveIt
Servo) and halts it before the clearance drops to ``stop`` (2 mm), never holding back a
step that moves away::

    guard = ClearanceGuard.for_scenario(scenario, robot)
    controller = scenario.controller(robot, guard=guard)
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from robin_pin.bodies import ON_PIPE_LINKS
from robin_pin.checks import DISTANCE, LENGTH, real
from robin_pin.exceptions import ParameterError
from robin_pin.jog import GuardReport
from robin_pin.kinematics import check_vector
from robin_pin.plant import DEFAULT_INLET_HEIGHT, DEFAULT_PIPE_LENGTH, PIPE_LENGTH, Inlet, Pipe

#: Name of the main pipe among the environment objects.
PIPE = "pipe"
#: (link, environment object) pairs excluded by default: the rail ring and the links whose
#: distance to the pipe no joint changes (:data:`robin_pin.bodies.ON_PIPE_LINKS`: the
#: carriage and the radial post of joint 2). Links the robot does not have are skipped.
DEFAULT_EXCLUDE: tuple[tuple[str, str], ...] = (
    ("dh_0", PIPE),
    *((link, PIPE) for link in ON_PIPE_LINKS),
)
#: The guard's default exclusions: :data:`DEFAULT_EXCLUDE`, and the probe (``ee``) and its
#: holder link (``ee_link``) against the main pipe: they work at its surface, where the
#: JOG's 3D safety layer keeps them (the probe's face touching at most, the holder at d_s).
GUARD_EXCLUDE: tuple[tuple[str, str], ...] = (*DEFAULT_EXCLUDE, ("ee", PIPE), ("ee_link", PIPE))
#: A coal distance at or beyond this [m] (or non-finite) is a failed query, recomputed.
ABSURD_DISTANCE = 1e6
#: Clearance [m] below which :class:`ClearanceGuard` slows an approaching step (MoveIt Servo's
#: 2 cm) and the clearance [m] at which it halts it, before contact.
DEFAULT_SLOW = 0.02
DEFAULT_STOP = 0.002
#: Approach [m] per step below which :class:`ClearanceGuard` does not slow (coal's jitter).
APPROACH_TOLERANCE = 2e-6
#: Ranges: the guard's ``slow``, ``stop`` and ``approach_tolerance`` distances of 0 to 1 m
#: (``DISTANCE``, ``slow`` > 0); the plant's (pipe, inlets): :mod:`robin_pin.plant`.


@dataclass(frozen=True)
class EnvironmentObject:
    """One environment solid: ``name``, coal ``geometry`` and its ``placement`` in frame 0."""

    name: str
    geometry: coal.CollisionGeometry
    placement: pin.SE3


def inlet_placement(pipe_radius: float, inlet: Inlet) -> pin.SE3:
    """Placement in frame 0 of the coal cylinder of ``inlet`` (its local z = the branch
    axis e = (cos phi0, sin phi0, 0), centred half-way from the pipe axis to R + height)."""
    phi = inlet.l / pipe_radius
    axis = np.array([math.cos(phi), math.sin(phi), 0.0])
    rotation = np.column_stack([[0.0, 0.0, 1.0], np.cross(axis, [0.0, 0.0, 1.0]), axis])
    half = 0.5 * (pipe_radius + inlet.height)
    return pin.SE3(rotation, half * axis + np.array([0.0, 0.0, inlet.z]))


class Environment:
    """The main pipe (``pipe_radius`` [m], along z_0, ``pipe_length`` [m] centred on z = 0:
    :attr:`pipe`, a :class:`robin_pin.plant.Pipe`) and the branch ``inlets``
    (:class:`robin_pin.plant.Inlet`, whichever their developed-view envelope; each of its
    own ``height``, or of ``inlet_height`` [m] when given). ``pipe_radius`` and
    ``inlet_height`` are in :data:`robin_pin.checks.LENGTH` (1 mm to 10 m), ``pipe_length``
    in :data:`robin_pin.plant.PIPE_LENGTH` (10 cm to 1 km), an inlet no wider than the pipe;
    ParameterError otherwise.

    Objects: ``pipe``, ``inlet_0``, ``inlet_1``, ... (:attr:`objects`).
    """

    def __init__(
        self,
        pipe_radius: float,
        inlets: Iterable[Inlet] = (),
        *,
        pipe_length: float = DEFAULT_PIPE_LENGTH,
        inlet_height: float | None = None,
    ) -> None:
        self.pipe = Pipe(pipe_radius, pipe_length)
        if inlet_height is not None:
            inlet_height = real("inlet_height", inlet_height, within=LENGTH)
        if isinstance(inlets, Inlet | str | bytes):
            raise ParameterError(f"inlets must be a sequence of Inlet, got {inlets!r}")
        converted = []
        for i, inlet in enumerate(inlets):
            if not isinstance(inlet, Inlet):
                raise ParameterError(f"inlets[{i}] must be an Inlet, got {inlet!r}")
            if inlet_height is not None:
                inlet = replace(inlet, height=inlet_height)
            if inlet.radius > self.pipe_radius:
                raise ParameterError(
                    f"inlets[{i}].radius = {inlet.radius!r} m exceeds the pipe radius "
                    f"{self.pipe_radius!r} m: a perpendicular branch cannot be wider than the "
                    "main pipe"
                )
            converted.append(inlet)
        self.inlets: tuple[Inlet, ...] = tuple(converted)
        pipe = EnvironmentObject(
            PIPE, coal.Cylinder(self.pipe_radius, self.pipe_length), pin.SE3.Identity()
        )
        self.objects: tuple[EnvironmentObject, ...] = (
            pipe,
            *(
                EnvironmentObject(
                    f"inlet_{i}",
                    coal.Cylinder(inlet.radius, self.pipe_radius + inlet.height),
                    inlet_placement(self.pipe_radius, inlet),
                )
                for i, inlet in enumerate(self.inlets)
            ),
        )

    @property
    def pipe_radius(self) -> float:
        """R [m] of :attr:`pipe`."""
        return self.pipe.radius

    @property
    def pipe_length(self) -> float:
        """Length [m] of :attr:`pipe`."""
        return self.pipe.length

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    @classmethod
    def from_scenario(cls, scenario, **options: Any) -> Environment:
        """The environment of a :class:`robin_pin.Scenario`: its pipe and its obstacles, the
        inlets (options: ``pipe_length``, ``inlet_height``)."""
        return cls(scenario.pipe_radius, scenario.obstacles, **options)

    def distances_to(self, geometry: coal.CollisionGeometry, placement: pin.SE3) -> np.ndarray:
        """Signed distances [m] from any coal ``geometry`` at ``placement`` (frame 0) to
        every object, shape ``(len(objects),)`` (coal directly, no robot needed)."""
        request = coal.DistanceRequest()
        out = np.empty(len(self.objects))
        other = coal.Transform3s(placement.rotation, placement.translation)
        for i, obj in enumerate(self.objects):
            result = coal.DistanceResult()
            pose = coal.Transform3s(obj.placement.rotation, obj.placement.translation)
            out[i] = coal.distance(obj.geometry, pose, geometry, other, request, result)
        return out

    def __repr__(self) -> str:
        return (
            f"Environment(pipe_radius={self.pipe_radius!r}, inlets={list(self.inlets)!r}, "
            f"pipe_length={self.pipe_length!r})"
        )


@dataclass(frozen=True)
class Clearance:
    """The 3D clearance at one configuration.

    ``distance``: smallest signed distance [m] between a robot geometry and an environment
    object (negative: penetration depth); ``link``, ``geometry``, ``obstacle``: the closest
    pair; ``robot_point``, ``obstacle_point`` (3,): its nearest points in frame 0 [m];
    ``per_link``: link -> its smallest distance to any object; ``per_obstacle``: object ->
    smallest distance from any link; ``per_pair``: (geometry, object) -> distance.
    """

    distance: float
    link: str
    geometry: str
    obstacle: str
    robot_point: np.ndarray
    obstacle_point: np.ndarray
    per_link: Mapping[str, float]
    per_obstacle: Mapping[str, float]
    per_pair: Mapping[tuple[str, str], float]

    @property
    def in_contact(self) -> bool:
        """True when some link touches or penetrates an object (distance <= 0)."""
        return self.distance <= 0.0

    @property
    def inlet_distance(self) -> float:
        """Smallest distance [m] to any inlet (inf without inlets)."""
        values = [d for name, d in self.per_obstacle.items() if name != PIPE]
        return min(values) if values else math.inf

    @property
    def pipe_distance(self) -> float:
        """Smallest distance [m] to the main pipe (inf if excluded for every link)."""
        return self.per_obstacle.get(PIPE, math.inf)

    def closest_to(self, obstacle: str) -> tuple[str, float]:
        """(link, distance) of the link closest to ``obstacle``."""
        if obstacle not in self.per_obstacle:
            raise ParameterError(
                f"no distances to {obstacle!r}; objects: {', '.join(self.per_obstacle)}"
            )
        pairs = [(d, g) for (g, o), d in self.per_pair.items() if o == obstacle]
        distance, geometry = min(pairs)
        return self._links[geometry], distance

    # geometry -> link, set by ClearanceModel (not part of the value)
    _links: Mapping[str, str] = field(default_factory=dict, repr=False, compare=False)

    def __reduce__(self) -> tuple:
        """Copies and pickles: the read-only mappings are passed as dicts."""
        values = [getattr(self, f.name) for f in fields(self)]
        return (_clearance, tuple(dict(v) if isinstance(v, Mapping) else v for v in values))


def _clearance(*values: Any) -> Clearance:
    """A :class:`Clearance` of the field values of another, its mappings read-only."""
    fields_: list[Any] = [types.MappingProxyType(v) if isinstance(v, dict) else v for v in values]
    return Clearance(*fields_)


@dataclass(frozen=True)
class ClearanceTrace:
    """3D clearances along a trajectory (T configurations).

    ``distance`` (T,) smallest distance [m]; ``link``, ``obstacle`` (T,) of the closest pair;
    ``per_obstacle`` (T, objects) smallest distance to each object, columns ``obstacles``;
    ``per_link`` (T, links), columns ``links``.
    """

    distance: np.ndarray
    link: tuple[str, ...]
    obstacle: tuple[str, ...]
    obstacles: tuple[str, ...]
    per_obstacle: np.ndarray
    links: tuple[str, ...]
    per_link: np.ndarray

    def to(self, *names: str) -> np.ndarray:
        """(T,) smallest distance to the named objects [m]."""
        unknown = [n for n in names if n not in self.obstacles]
        if unknown or not names:
            raise ParameterError(
                f"unknown object(s) {unknown!r}; objects: {', '.join(self.obstacles)}"
            )
        return self.per_obstacle[:, [self.obstacles.index(n) for n in names]].min(axis=1)

    @property
    def inlet_distance(self) -> np.ndarray:
        """(T,) smallest distance to any inlet [m] (inf without inlets)."""
        inlets = [n for n in self.obstacles if n != PIPE]
        if not inlets:
            return np.full(len(self.distance), math.inf)
        return self.to(*inlets)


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


class ClearanceGuard:
    """A JOG guard (:class:`robin_pin.jog.Guard`) on the exact 3D clearances of
    ``clearance_model`` (a :class:`ClearanceModel`).

    :meth:`check` computes the distance d1 of every pair (robot geometry, environment
    object) at the planned next configuration q_next and compares it with its distance d0
    at q. A pair that approaches (d1 < d0) to within ``slow`` [m] scales the step by
    ``clip((d1 - stop) / (slow - stop), 0, 1)``, and halts it (scale 0) when d1 <= ``stop``
    [m]; the step gets the smallest scale of its pairs. So the arm slows down from ``slow``
    before any object and stops before contact, with about ``stop`` left. A step that
    decreases no pair's distance keeps scale 1: a halted arm can always be jogged away (a
    step away from one object that brings another closer is judged by that other one).

    Why per pair, not the smallest clearance: the probe works a few millimetres above the
    main pipe, so the smallest clearance is mostly the probe's to the pipe; judged by it, a
    link heading at an inlet would keep full speed until the inlet became the closest
    object, then brake all at once. Why d1 (at q_next) in the scale and not d0: it judges
    where the step goes. Scaled by s, a pair's distance after the step is about d0 + s (d1
    - d0) >= d1 > stop (first order in the step), and a step that would end at or below
    ``stop`` is not taken at all; with d0 a long step from just above ``stop`` could still
    cross it. (The approach test d1 < d0 is what keeps motion away free.)

    ``approach_tolerance`` [m]: coal's distances jitter by about 1e-6 m from call to call
    (warm start), so above ``stop`` a pair approaching by no more than this in one step
    does not slow it (the creep it allows, tolerance / dt, is 0.5 mm/s at dt = 4 ms, and it
    still halts at ``stop``); at or below ``stop`` any approach halts.

    Cost: one coal query per step (all pairs, :meth:`ClearanceModel.pair_distances`). The
    distances at q are those computed at the previous call's q_next when the controller went
    there (an unscaled step) or at the previous q (a halted step); after a scaled step they
    are computed again (two queries).

    The report names the pair that limited the step (``"link - object"``) and its distance
    at q_next when the guard acted, else the closest pair and the smallest clearance at
    q_next. Statistics since the last :meth:`reset`: ``steps`` checked, ``slowed`` (scale <
    1), ``halted`` (scale 0), ``min_clearance`` [m] the smallest clearance at the
    configurations the steps started from, and ``min_closest`` its pair.
    """

    def __init__(
        self,
        clearance_model: ClearanceModel,
        slow: float = DEFAULT_SLOW,
        stop: float = DEFAULT_STOP,
        *,
        approach_tolerance: float = APPROACH_TOLERANCE,
    ) -> None:
        if not isinstance(clearance_model, ClearanceModel):
            raise ParameterError(
                f"clearance_model must be a ClearanceModel, got {clearance_model!r}"
            )
        slow = real("slow", slow, positive=True, within=DISTANCE)
        stop = real("stop", stop, within=DISTANCE)
        tolerance = real("approach_tolerance", approach_tolerance, within=DISTANCE)
        if not slow > stop:
            raise ParameterError(f"slow = {slow!r} m must be greater than stop = {stop!r} m")
        self.model = clearance_model
        self.slow = slow
        self.stop = stop
        self.approach_tolerance = tolerance
        self._names = [
            f"{link} - {obj}"
            for link, obj in zip(
                clearance_model._pair_links, clearance_model._pair_objects, strict=True
            )
        ]
        self.reset()

    @classmethod
    def for_scenario(
        cls,
        scenario,
        robot: pin.RobotWrapper | None = None,
        *,
        slow: float = DEFAULT_SLOW,
        stop: float = DEFAULT_STOP,
        approach_tolerance: float = APPROACH_TOLERANCE,
        exclude: Iterable[str | tuple[str, str]] | None = None,
        **environment_options: object,
    ) -> ClearanceGuard:
        """The guard of a :class:`robin_pin.Scenario`'s plant: its pipe and an inlet for each
        obstacle (:meth:`Environment.from_scenario`, options ``pipe_length``,
        ``inlet_height``), against ``robot`` (loaded from the scenario when None; pass the
        controller's robot). ``exclude`` as for :class:`ClearanceModel`; by default
        :data:`GUARD_EXCLUDE` (the probe and its holder work at the pipe surface)."""
        robot = robot if robot is not None else scenario.load_robot()
        environment = Environment.from_scenario(scenario, **environment_options)
        if exclude is None:
            links = {
                robot.model.frames[g.parentFrame].name
                for g in robot.collision_model.geometryObjects
            }
            exclude = [pair for pair in GUARD_EXCLUDE if pair[0] in links]
        return cls(
            ClearanceModel(robot, environment, exclude),
            slow=slow,
            stop=stop,
            approach_tolerance=approach_tolerance,
        )

    def reset(self) -> None:
        """Forget the cached distances and the statistics."""
        self._cache: list[tuple[np.ndarray, np.ndarray]] = []
        self.steps = 0
        self.slowed = 0
        self.halted = 0
        self.min_clearance = math.inf
        self.min_closest = ""

    def _distances(self, q: np.ndarray) -> np.ndarray:
        for cached_q, values in self._cache:
            if np.array_equal(cached_q, q):
                return values
        return self.model.pair_distances(q)

    def scales(self, d0: object, d1: object) -> np.ndarray:
        """The scale of each pair moving from distance ``d0`` to ``d1`` [m] (arrays of the
        same shape; see the class); the step gets the smallest."""
        d0 = np.asarray(d0, dtype=float)
        d1 = np.asarray(d1, dtype=float)
        with np.errstate(invalid="ignore"):  # -inf - -inf: a pair in contact, depth unknown
            approach = d0 - d1
        out = np.clip((d1 - self.stop) / (self.slow - self.stop), 0.0, 1.0)
        free = (
            ~(d1 < d0)
            | (d1 >= self.slow)
            | ((d1 > self.stop) & ~(approach > self.approach_tolerance))
        )
        return np.where(free, 1.0, out)

    def scale(self, d0: float, d1: float) -> float:
        """The scale of one pair moving from distance ``d0`` to ``d1`` [m] (see the class)."""
        return float(self.scales(d0, d1))

    def check(self, q: np.ndarray, q_next: np.ndarray) -> GuardReport:
        """The :class:`~robin_pin.jog.GuardReport` of the step from ``q`` to ``q_next``: its
        scale, and what limited it (or the closest pair) with its distance at ``q_next``."""
        q = np.array(q, dtype=float)
        q_next = np.array(q_next, dtype=float)
        d0 = self._distances(q)
        d1 = d0 if np.array_equal(q, q_next) else self.model.pair_distances(q_next)
        self._cache = [(q, d0), (q_next, d1)]
        scales = self.scales(d0, d1)
        limiting = int(np.argmin(scales))
        scale = float(scales[limiting])
        if scale < 1.0:  # the limiting pair: the closest of those with the smallest scale
            candidates = np.flatnonzero(scales == scale)
            limiting = int(candidates[np.argmin(d1[candidates])])
        else:
            limiting = int(np.argmin(d1))
        self.steps += 1
        self.slowed += scale < 1.0
        self.halted += scale == 0.0
        start = int(np.argmin(d0))
        if d0[start] < self.min_clearance:
            self.min_clearance, self.min_closest = float(d0[start]), self._names[start]
        return GuardReport(
            scale=scale, clearance=float(d1[limiting]), closest=self._names[limiting]
        )

    def summary(self, qs: object | None = None) -> str:
        """One line for the operator: the smallest 3D clearance and its pair, and how many
        steps were slowed and halted. With configurations ``qs`` (T, n) (a run's), the
        smallest clearance is recomputed along them (exact, the last one included)."""
        distance, closest = self.min_clearance, self.min_closest
        if qs is not None:
            trace = self.model.along(qs)
            if len(trace.distance):
                k = int(np.argmin(trace.distance))
                distance = float(trace.distance[k])
                closest = f"{trace.link[k]} - {trace.obstacle[k]}"
        where = f" ({closest})" if closest else ""
        return (
            f"3D guard (slow {self.slow:g} m, stop {self.stop:g} m): smallest 3D clearance "
            f"{distance:+.4f} m{where}; {self.slowed} of {self.steps} steps slowed, "
            f"{self.halted} halted"
        )

    def __repr__(self) -> str:
        return (
            f"ClearanceGuard(slow={self.slow!r}, stop={self.stop!r}, "
            f"approach_tolerance={self.approach_tolerance!r}, {self.model.environment!r})"
        )


__all__ = [
    "APPROACH_TOLERANCE",
    "DEFAULT_EXCLUDE",
    "DEFAULT_INLET_HEIGHT",
    "DEFAULT_PIPE_LENGTH",
    "DEFAULT_SLOW",
    "DEFAULT_STOP",
    "PIPE",
    "PIPE_LENGTH",
    "Clearance",
    "ClearanceGuard",
    "ClearanceModel",
    "ClearanceTrace",
    "Environment",
    "EnvironmentObject",
    "Inlet",
    "inlet_placement",
]
