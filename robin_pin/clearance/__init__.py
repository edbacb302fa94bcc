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

Read top-down, one concept per module (every public name but the report's is importable
from this package):

- :mod:`~robin_pin.clearance.environment`: :class:`Environment`, the pipe and the inlets as
  coal solids (:class:`EnvironmentObject`, :func:`inlet_placement`);
- :mod:`~robin_pin.clearance.model`: :class:`ClearanceModel`, the robot's collision
  geometry against them, pair by pair (:data:`DEFAULT_EXCLUDE`);
- :mod:`~robin_pin.clearance.results`: what it returns, :class:`Clearance` at one
  configuration and :class:`ClearanceTrace` along a trajectory;
- :mod:`~robin_pin.clearance.guard`: :class:`ClearanceGuard`, the JOG guard;
- :mod:`~robin_pin.clearance.report`: the clearance report of a scenario's run, for the
  program ``robin-pin clearance`` (not imported here: it runs scenarios).
"""

from robin_pin.clearance.environment import PIPE, Environment, EnvironmentObject, inlet_placement
from robin_pin.clearance.guard import (
    APPROACH_TOLERANCE,
    DEFAULT_SLOW,
    DEFAULT_STOP,
    ClearanceGuard,
)
from robin_pin.clearance.guard import GUARD_EXCLUDE as GUARD_EXCLUDE
from robin_pin.clearance.model import ABSURD_DISTANCE as ABSURD_DISTANCE
from robin_pin.clearance.model import DEFAULT_EXCLUDE, ClearanceModel
from robin_pin.clearance.results import Clearance, ClearanceTrace
from robin_pin.plant import DEFAULT_INLET_HEIGHT, DEFAULT_PIPE_LENGTH, PIPE_LENGTH, Inlet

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
