"""The 3D safety layer of one controller (:class:`SafetyLayer`): its bodies, solids and
pairs, the distances and their Jacobian, the step's constraint and report, the joint
acceleration limits."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robin_pin.bodies import ON_PIPE_LINKS, RobotBodies, robot_bodies
from robin_pin.distances import (
    BOX,
    CYLINDER,
    PIPE,
    ROW,
    TORUS,
)
from robin_pin.exceptions import ParameterError
from robin_pin.kinematics import placement_table, support_mask
from robin_pin.plant import Inlet
from robin_pin.safety.resolution import (
    _check,
    _limit_acceleration,
    _pair_distances,
    _rate_rows,
    _resolve,
)
from robin_pin.safety.settings import FAR, SafetySettings
from robin_pin.safety_report import CONTACT, GROUPS, GroupClearance, SafetyReport
from robin_pin.scene import Box, Cylinder


class _Pairs(NamedTuple):
    """The checked pairs of one layer (pairs,): kind (:data:`_SOLID` or :data:`_BODY`), the
    body, the solid or second body, the static d_s [m], the body group, the name."""

    kinds: np.ndarray
    first: np.ndarray
    second: np.ndarray
    allowance: np.ndarray
    groups: np.ndarray
    names: tuple[str, ...]


def _solid_rows(
    radius: float, inlets: Sequence[Inlet], scene: Sequence[Box | Cylinder], rail
) -> tuple[np.ndarray, list[str]]:
    rows, names = [np.zeros(ROW)], ["pipe"]
    rows[0][0], rows[0][1] = PIPE, radius
    for k, inlet in enumerate(inlets):
        phi = inlet.l / radius
        row = np.zeros(ROW)
        row[0] = CYLINDER
        row[1:4] = (0.0, 0.0, inlet.z)
        row[4:7] = (math.cos(phi), math.sin(phi), 0.0)
        row[7], row[8] = radius + inlet.height, inlet.radius
        rows.append(row)
        names.append(f"inlet_{k}")
    for obstacle in scene:
        row = np.zeros(ROW)
        if isinstance(obstacle, Box):
            row[0] = BOX
            row[1:4] = obstacle.center
            row[4:13] = pin.rpy.rpyToMatrix(*obstacle.rpy).ravel()
            row[13:16] = 0.5 * np.array(obstacle.size)
        elif isinstance(obstacle, Cylinder):
            axis = np.array(obstacle.axis)
            row[0] = CYLINDER
            row[1:4] = np.array(obstacle.center) - 0.5 * obstacle.length * axis
            row[4:7] = axis
            row[7], row[8] = obstacle.length, obstacle.radius
        else:
            raise ParameterError(
                f"scene obstacles must be robin_pin.scene.Box or Cylinder, got {obstacle!r}"
            )
        rows.append(row)
        names.append(obstacle.name)
    if rail is not None:
        row = np.zeros(ROW)
        row[0], row[1], row[2], row[3] = TORUS, rail.radius, rail.z, rail.tube
        rows.append(row)
        names.append("rail")
    if len(set(names)) != len(names):
        raise ParameterError(f"scene obstacle names must be unique and not pipe/inlet_k: {names}")
    return np.array(rows), names


class SafetyLayer:
    """The 3D safety model of one controller (see the module doc): bodies of ``robot``, the
    main pipe of ``radius`` [m], ``inlets`` (:class:`robin_pin.plant.Inlet`, each a branch
    of its height) and ``scene`` obstacles, with ``settings``; ``data`` is the controller's (its
    placements are read in place)."""

    def __init__(
        self,
        robot: pin.RobotWrapper,
        model: pin.Model,
        data: pin.Data,
        radius: float,
        inlets: Sequence[Inlet],
        scene: Sequence[Box | Cylinder],
        settings: SafetySettings,
    ) -> None:
        if not isinstance(settings, SafetySettings):
            raise ParameterError(f"safety must be SafetySettings or None, got {settings!r}")
        if isinstance(scene, Box | Cylinder | str) or not isinstance(scene, Sequence):
            raise ParameterError(f"scene must be a sequence of Box or Cylinder, got {scene!r}")
        self.settings = settings
        self.radius = radius
        self.bodies: RobotBodies = robot_bodies(robot)
        capsules = self.bodies.capsules
        self.body_names = tuple(c.name for c in capsules)
        self._groups = np.array([c.group for c in capsules], dtype=np.int64)
        self.solids, self.solid_names = _solid_rows(radius, inlets, scene, self.bodies.rail)
        self._pairs = self._build_pairs()
        self._frame_ids = np.array([model.getFrameId(c.name) for c in capsules])
        nv = model.nv
        if settings.joint_acceleration is not None:
            acceleration = np.array(settings.joint_acceleration, dtype=float)
            if acceleration.shape != (nv,):
                raise ParameterError(
                    f"joint_acceleration must have {nv} values, got {acceleration.size}"
                )
        else:
            acceleration = model.velocityLimit / settings.acceleration_time
        acceleration.flags.writeable = False
        self.joint_acceleration = acceleration
        self._model, self._data = model, data
        self._live = placement_table(data)  # None: the placements are copied each step
        self._copy = np.zeros((self._frame_ids.size, 12))
        self._copy_rows = np.arange(self._frame_ids.size)
        p = self._pairs
        total = p.kinds.size
        # what the compiled check reads (fixed), packed into few arrays (each argument of a
        # compiled call costs): the bodies (B, 7 + n: ends a, b, radius, levers), the solids,
        # the pairs (P, 4: kind, first, second, group), the joint supports, the settings
        # (influence, approach speed, far, the n acceleration limits)
        self._bodies = np.hstack([
            np.array([[*c.a, *c.b, c.radius] for c in capsules]).reshape(-1, 7),
            _levers(model, self._frame_ids, capsules),
        ])  # fmt: skip
        self._pair_table = np.column_stack([p.kinds, p.first, p.second, p.groups])
        self._support = support_mask(model, [int(i) for i in self._frame_ids])
        self._settings = np.concatenate(
            [[settings.influence, settings.approach_speed, FAR], acceleration]
        )
        # and writes every step: the pairs' allowance and slack (P, 2; slack -inf: evaluate),
        # their distance, witnesses and normal (P, 10), the damper rows, bounds and pairs, and
        # the state (the last q, inf at first; the group minima; the bodies' motion since)
        self._pair_state = np.column_stack([p.allowance, np.full(total, -np.inf)])
        self._work = np.zeros((total, 10))
        self._A, self._bound = np.zeros((total, nv)), np.zeros(total)
        self._active = np.zeros(total, dtype=np.int64)
        self._state = np.concatenate(
            [np.full(nv, np.inf), np.zeros(len(GroupClearance._fields)), np.zeros(len(capsules))]
        )
        # the compiled check's arguments after (q, qdot, previous qdot, dt), the same arrays
        # every step when the placements are read in place (data.J is a view as well)
        self._arguments = None
        if self._live is not None:
            self._arguments = self._check_arguments(self._live, self._frame_ids)

    def _check_arguments(self, table: np.ndarray, rows: np.ndarray) -> tuple:
        return (
            table, rows, self._data.J, self._bodies, self.solids, self._pair_table,
            self._pair_state, self._support, self._settings, self._work, self._A, self._bound,
            self._active, self._state,
        )  # fmt: skip

    def save(self) -> tuple[np.ndarray, ...]:
        """A copy of what :meth:`constrain` carries from step to step (:meth:`restore`): the
        pairs' allowances and slacks, the last q, group minima and bodies' motion (the work
        array holds one step's distances, rewritten by the next)."""
        return self._pair_state.copy(), self._state.copy()

    def restore(self, saved: tuple[np.ndarray, ...]) -> None:
        """Go back to the state :meth:`save` returned."""
        for array, values in zip((self._pair_state, self._state), saved, strict=True):
            array[:] = values

    def _build_pairs(self) -> _Pairs:
        s = self.settings
        pipe_allowance = s.pipe_tolerance * self.radius + s.weld_cap
        probe = GROUPS.index("probe")
        rail = len(self.solid_names) - 1 if self.bodies.rail is not None else -1
        rows: list[tuple[int, int, int, float, int, str]] = []  # kind, first, second, ...
        for k, capsule in enumerate(self.bodies.capsules):
            base = s.clearance[capsule.group]
            for j, solid in enumerate(self.solid_names):
                if j == rail or (j == 0 and capsule.name in ON_PIPE_LINKS):
                    continue
                group, d_s = capsule.group, base
                if j == 0 and capsule.group == probe:
                    group, d_s = CONTACT, s.clearance.contact
                elif j == 0:
                    d_s = base + pipe_allowance
                rows.append((_SOLID, k, j, d_s, group, f"{capsule.name} - {solid}"))
        for k in self.bodies.rail_pairs:
            k = int(k)
            name = f"{self.body_names[k]} - rail"
            rows.append((_SOLID, k, rail, s.self_clearance, int(self._groups[k]), name))
        for i, j in self.bodies.pairs:
            i, j = int(i), int(j)
            group = int(min(self._groups[i], self._groups[j]))
            name = f"{self.body_names[i]} - {self.body_names[j]}"
            rows.append((_BODY, i, j, s.self_clearance, group, name))
        kinds, first, second, allowance, groups, names = zip(*rows, strict=True)
        return _Pairs(
            np.array(kinds, dtype=np.int64),
            np.array(first, dtype=np.int64),
            np.array(second, dtype=np.int64),
            np.array(allowance, dtype=float),
            np.array(groups, dtype=np.int64),
            names,
        )

    @property
    def pair_names(self) -> tuple[str, ...]:
        """ "body - other" of every checked pair (a body against a solid or another body)."""
        return self._pairs.names

    def allowances(self) -> np.ndarray:
        """The static part of d_s (pairs,) [m] of every pair (no stopping distance)."""
        return self._pairs.allowance.copy()

    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """The placement table of the bodies' frames and their rows in it: ``data.oMf``
        read in place where Pinocchio's layout allows, else copied now."""
        if self._live is not None:
            return self._live, self._frame_ids
        for k, i in enumerate(self._frame_ids):
            m = self._data.oMf[int(i)]
            self._copy[k, :9], self._copy[k, 9:] = m.rotation.ravel(order="F"), m.translation
        return self._copy, self._copy_rows

    def distances(self) -> np.ndarray:
        """Signed distances (pairs,) [m] of every pair (:attr:`pair_names`), all exact, at the
        configuration of the controller's ``data`` (after a forward-kinematics pass)."""
        return self._exact()[0]

    def _exact(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every pair's distance, witness points and normal, all exact (new arrays)."""
        table, rows = self._table()
        state = self._pair_state.copy()
        state[:, 1] = -np.inf  # no pair skipped
        work = np.zeros_like(self._work)
        moved = np.zeros(self._bodies.shape[0])
        _pair_distances(table, rows, self._bodies, self.solids, self._pair_table, state, np.inf,
                        work, moved)  # fmt: skip
        return work[:, 0], work[:, 1:7], work[:, 7:10]

    def distances_and_jacobian(self) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances (pairs,) [m] of every pair, exact, and their Jacobian d/dq
        (pairs, n) at the configuration of the controller's ``data`` (after
        ``computeJointJacobians`` and ``updateFramePlacements``): the rows are n . v of the
        witness points (the damper rows of the step)."""
        distances, witness, normals = self._exact()
        jacobian = np.zeros((distances.size, self._data.J.shape[1]))
        _rate_rows(self._data.J, self._pair_table, self._support, witness, normals, jacobian)
        return distances, jacobian

    def clearance_at(self, q: np.ndarray) -> GroupClearance:
        """The exact smallest distance of each body group at ``q`` (a forward-kinematics
        pass on the controller's ``data``)."""
        pin.framesForwardKinematics(self._model, self._data, q)
        return self.group_clearance(self.distances())

    def group_clearance(self, distances: np.ndarray) -> GroupClearance:
        """The smallest of ``distances`` (pairs,) in each body group."""
        out = [math.inf] * len(GroupClearance._fields)
        for d, g in zip(distances, self._pairs.groups, strict=True):
            out[g] = min(out[g], float(d))
        return GroupClearance(*out)

    def constrain(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        previous_qdot: np.ndarray,
        dt: float,
        jac: np.ndarray,
        free: np.ndarray,
        limits: np.ndarray,
    ) -> tuple[np.ndarray, SafetyReport]:
        """The planned ``qdot`` (n,) [rad/s] made safe (module doc, steps 1-4) and the report.
        The controller's ``data`` holds the kinematics at ``q``; ``previous_qdot`` (n,) the
        velocity the robot has (a (0,) array: unknown, a new start); ``jac`` (m, n) the task
        Jacobian, ``free`` (n,) the joints the solve could move, ``limits`` the lower, upper
        and velocity limits (3, n). Returns ``qdot`` itself when it is safe as planned."""
        arguments = self._arguments
        if arguments is None:  # placements copied: the table is refilled each step
            arguments = self._check_arguments(*self._table())
        count, closest, violated = _check(q, qdot, previous_qdot, dt, *arguments)
        if not violated:
            return qdot, self._report(1.0, -1, closest)
        A, bound, active = self._A[:count], self._bound[:count], self._active
        safe, scale, binding = _resolve(qdot, jac, free, A, bound, q, limits, dt)
        return safe, self._report(scale, int(active[binding]) if scale < 1.0 else -1, closest)

    def _report(self, scale: float, binding: int, closest: int) -> SafetyReport:
        """The report of a step from the indices of the binding pair (-1: none) and of the
        closest one, with the distances and group minima of the last check."""
        n = self._model.nv
        clearance = GroupClearance(*self._state[n : n + 4].tolist())
        return self.report_of(scale, binding, closest, float(self._work[closest, 0]), clearance)

    def report_of(
        self, scale: float, binding: int, closest: int, nearest: float,
        clearance: GroupClearance, accelerated: bool = False, singular: bool = False,
    ) -> SafetyReport:  # fmt: skip
        """The report of a step: the task share ``scale`` kept, the binding pair (-1: none,
        else the reason names it and its distance), the closest pair and its distance
        ``nearest`` [m], the group minima, whether the acceleration limits shortened the
        step and the heading is near its singularity."""
        reason = ""
        if binding >= 0:
            reason = f"{self._pairs.names[binding]} {1000.0 * self._work[binding, 0]:.1f} mm"
        return SafetyReport._make((
            scale, scale == 0.0, reason, self._pairs.names[closest], nearest, clearance, (),
            accelerated, singular,
        ))  # fmt: skip

    def core_arguments(self) -> tuple:
        """What the compiled step (``JogCore.set_safety``) reads: the bodies' frames, the
        bodies, solids, pairs, supports, settings and acceleration limits, and the held
        arrays it writes in place (pair state, distances, motion)."""
        return (
            [int(i) for i in self._frame_ids], self._bodies, self.solids, self._pair_table,
            self._support, self._settings, self.joint_acceleration, self._pair_state,
            self._work, self._state,
        )  # fmt: skip

    def limit_acceleration(
        self,
        qdot: np.ndarray,
        previous_qdot: np.ndarray,
        dt: float,
        jac: np.ndarray,
        free: np.ndarray,
        vmax: np.ndarray,
    ) -> tuple[np.ndarray, bool]:
        """``qdot`` (n,) within the joint acceleration limits of ``previous_qdot`` (a (0,)
        array: unknown, no limit) over ``dt``, the task keeping priority as for the velocity
        limits: the change in the null space of ``jac`` (m, n) (over the ``free`` joints) is
        shortened first, the change of the task motion (direction kept) only if it alone is
        too large. Where that would leave the velocity limits ``vmax`` (n,) (both ends are
        within them, their split need not be), the whole change is shortened instead.
        Returns the velocity and whether it was shortened."""
        return _limit_acceleration(
            qdot, previous_qdot, dt, jac, free, vmax, self.joint_acceleration
        )


def _levers(model: pin.Model, frame_ids: np.ndarray, capsules) -> np.ndarray:
    """(B, nv): for each body and joint, a bound [m] on the distance of any point of the body
    from the joint's origin over all configurations (the chain's link lengths from the
    joint on plus the body's extent), so that a turn of the joint by dq moves the body by
    at most that times |dq| (revolute joints; a prismatic joint moves it by |dq|)."""
    out = np.zeros((len(capsules), model.nv))
    for k, (frame_id, capsule) in enumerate(zip(frame_ids, capsules, strict=True)):
        frame = model.frames[int(frame_id)]
        placement = pin.SE3(frame.placement)
        extent = capsule.radius + max(
            float(np.linalg.norm(placement.act(capsule.a))),
            float(np.linalg.norm(placement.act(capsule.b))),
        )
        chain = list(model.supports[frame.parentJoint])[1:]  # root joint first
        for position, joint in enumerate(chain):
            after = chain[position + 1 :]
            length = extent + sum(
                float(np.linalg.norm(model.jointPlacements[m].translation)) for m in after
            )
            prismatic = "P" in model.joints[joint].shortname()[-2:]
            out[k, model.joints[joint].idx_v] = 1.0 if prismatic else length
    return out


#: Pair kinds: a body against a solid, or two bodies.
_SOLID, _BODY = 0, 1
