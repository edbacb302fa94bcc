"""The JOG controller: developed-view task, null-space objective, damping and limits.

One step (report eq. 11, footnote 2)::

    qdot = J^+ (xdot + K e) + (I - J^+ J) k0 dw/dq,      q_next = q + qdot dt

with J the stacked task Jacobian, J^+ = J^T (J J^T + lambda^2 I)^-1 its damped
pseudo-inverse (lambda = 0 away from singularities, so J^+ is the report's Penrose inverse),
e the error of the coordinates that are not being jogged (they are held where they were),
joints that would cross a position limit stopped at it and the rest re-solved, and, for the
joint velocity limits, the null-space part scaled down first and the task part (direction
kept) only when it alone is too fast. Newton corrections at the next configuration make the
task move as commanded to third order in the step.

How a step runs (issue 5, issue 13): for stacks of :class:`DevelopedViewTask` (the default
and the conventional controller) without a guard or task limits, one call of the compiled
core (:mod:`robin_pin.core`, ``src/robin_core/step.cpp``) does the whole step: Pinocchio's
kinematics, input checks, developed view and its Jacobian, objective gradient, damped solve
with the limits, the 3D safety layer, the Newton corrector and the acceleration limits.
Otherwise the general path (:mod:`robin_pin.jog.general`) runs the same step in Python
around the compiled pieces (``task.evaluate`` ... for other tasks such as
:class:`MovingFrameTask`). The paths give the same steps (to 1e-12:
``tests/test_compiled.py``).

Modules, in reading order: :mod:`~robin_pin.jog.results` (what a step returns, the guard
protocol), :mod:`~robin_pin.jog.settings` (constants and checked settings),
:mod:`~robin_pin.jog.controller` (:class:`JogController`), :mod:`~robin_pin.jog.general`
(the general path), :mod:`~robin_pin.jog.presets` (the report's other two controllers).
"""

from robin_pin.developed_view import COORDINATES
from robin_pin.jog.controller import JogController
from robin_pin.jog.presets import alternative_controller, conventional_controller
from robin_pin.jog.results import Guard, GuardReport, JogStep
from robin_pin.jog.settings import (
    COMMAND_LIMIT,
    CORRECTOR_ITERATIONS,
    LIMIT_TOLERANCE,
    RAIL_WEIGHT,
    TASK_LIMIT,
    TILT_SINGULAR,
    VELOCITY_HEADROOM,
)
from robin_pin.model import EXTREMAL_FRAMES, extremal_frames

__all__ = [
    "COMMAND_LIMIT",
    "COORDINATES",
    "CORRECTOR_ITERATIONS",
    "EXTREMAL_FRAMES",
    "LIMIT_TOLERANCE",
    "RAIL_WEIGHT",
    "TASK_LIMIT",
    "TILT_SINGULAR",
    "VELOCITY_HEADROOM",
    "Guard",
    "GuardReport",
    "JogController",
    "JogStep",
    "alternative_controller",
    "conventional_controller",
    "extremal_frames",
]
