"""The JOG's 3D safety layer: every robot body stays out of the pipe, the inlets and the scene.

The developed view is the operator's language; the robot's 3D bodies
(:mod:`robin_pin.bodies`: capsules enclosing the URDF's collision geometry) are the safety
model. Every step, at the configuration q:

1. the signed distance d of every checked pair (:mod:`robin_pin.distances`): each body
   against the main pipe (except the rail carriage, which runs on it), against every branch
   inlet (a solid cylinder from the pipe axis to ``height`` above the surface) and every scene
   obstacle, and the SRDF's body pairs (self-collision, the rail ring included);
2. a safety distance d_s per pair: the allowance of the body's group
   (:attr:`SafetySettings.clearance`), for the main pipe plus the as-built allowance
   ``pipe_tolerance`` R + ``weld_cap`` (the probe against the pipe: ``contact``, 0: its face
   may touch),
   plus the stopping distance at the body's current approach speed v: v (T / 2 + dt), T the
   time the joints need to stop within their acceleration limits;
3. velocity dampers for the pairs within ``influence`` of d_s:
   d_dot = n . v(witness) = A qdot >= -xi max(d - d_s, 0) / influence (xi =
   ``approach_speed``): a body slows down as it nears d_s and stops there; a pair already
   inside d_s may not get closer, and motion that increases a clearance is never held back;
4. the planned qdot (from the weighted least-norm JOG solve) is kept if it satisfies them;
   else it is changed in the null space of the task (the probe moves exactly as before)
   with the least weighted norm; only if the null space cannot, the commanded task motion
   is slowed (the largest share s in [0, 1] that the null space can make safe), down to a
   halt (s = 0), and the step's :class:`SafetyReport` names the pair that forced it
   (``"cell_11 - pipe 2.0 mm"``).

Finally the joint acceleration limits: the step's change of qdot is shortened to them (a new
start, whose velocity is unknown, is not limited). d_s contains the stopping distance, so
a step shortened this way still stops before contact.

Modules: :mod:`~robin_pin.safety.settings` (:class:`SafetySettings`),
:mod:`~robin_pin.safety.layer` (:class:`SafetyLayer`), :mod:`~robin_pin.safety.resolution`
(steps 3-4); the report is :mod:`robin_pin.safety_report`.
"""

from robin_pin.safety.layer import SafetyLayer
from robin_pin.safety.resolution import _null_projector
from robin_pin.safety.settings import (
    BISECTION_TOLERANCE,
    DEFAULT_CLEARANCE,
    FAR,
    RATE_TOLERANCE,
    SafetySettings,
)

__all__ = [
    "BISECTION_TOLERANCE",
    "DEFAULT_CLEARANCE",
    "FAR",
    "RATE_TOLERANCE",
    "SafetyLayer",
    "SafetySettings",
    "_null_projector",
]
