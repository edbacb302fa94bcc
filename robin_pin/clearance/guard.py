"""The JOG guard on the exact 3D clearances (:class:`ClearanceGuard`): it slows a step that
approaches the plant and halts it before contact, never holding back a step that moves
away."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from robin_pin.checks import DISTANCE, real
from robin_pin.clearance.environment import PIPE, Environment
from robin_pin.clearance.model import DEFAULT_EXCLUDE, ClearanceModel
from robin_pin.exceptions import ParameterError
from robin_pin.jog import GuardReport

#: The guard's default exclusions: :data:`DEFAULT_EXCLUDE`, and the probe (``ee``) and its
#: holder link (``ee_link``) against the main pipe: they work at its surface, where the
#: JOG's 3D safety layer keeps them (the probe's face touching at most, the holder at d_s).
GUARD_EXCLUDE: tuple[tuple[str, str], ...] = (*DEFAULT_EXCLUDE, ("ee", PIPE), ("ee_link", PIPE))
#: Clearance [m] below which :class:`ClearanceGuard` slows an approaching step (MoveIt Servo's
#: 2 cm) and the clearance [m] at which it halts it, before contact.
DEFAULT_SLOW = 0.02
DEFAULT_STOP = 0.002
#: Approach [m] per step below which :class:`ClearanceGuard` does not slow (coal's jitter).
APPROACH_TOLERANCE = 2e-6
#: Ranges: the guard's ``slow``, ``stop`` and ``approach_tolerance`` distances of 0 to 1 m
#: (``DISTANCE``, ``slow`` > 0); the plant's (pipe, inlets): :mod:`robin_pin.plant`.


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
