"""What one JOG step returns (:class:`JogStep`) and the :class:`Guard` protocol that may
slow it (:class:`GuardReport`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from robin_pin.safety_report import SafetyReport


@dataclass(frozen=True)
class GuardReport:
    """What a :class:`Guard` found for one step: ``scale`` in [0, 1] applied to the whole
    joint velocity (1 = free, 0 = halted), the smallest ``clearance`` [m] and the ``closest``
    pair (e.g. ``"cell_6 - inlet_1"``) to tell the operator."""

    scale: float
    clearance: float
    closest: str


class Guard(Protocol):
    """A safety check of the planned motion from ``q`` to ``q_next`` (e.g. exact 3D
    distances, :class:`robin_pin.clearance.ClearanceGuard`)."""

    def check(self, q: np.ndarray, q_next: np.ndarray) -> GuardReport:
        """The scale to apply to the step and what limited it."""


class JogStep(NamedTuple):
    """Result of :meth:`JogController.step`.

    ``q`` (n,) next configuration [rad]; ``qdot`` (n,) = (q - q_input) / dt, the joint
    velocities [rad/s] that take the robot there; ``x`` task states at the input
    configuration (the coordinates for developed-view tasks, l unwrapped); ``error`` (m,)
    reference minus state of the held (or tracked) coordinates; ``sigma_min`` smallest
    singular value of the task Jacobian; ``damping`` lambda used (0 = the plain
    pseudo-inverse); ``velocity_scale`` <= 1, the factor applied to the task motion to
    respect the velocity limits (1 = as commanded); ``null_space_scale`` in [0, 1], the
    share of the null-space motion kept within the velocity limits (the task has
    priority); ``limited_joints`` joints stopped at a position limit; ``frame_degenerate``
    a moving frame F_f was undefined (eq. 9); ``guard`` the :class:`GuardReport` of the
    controller's guard (None without one).
    """

    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    error: np.ndarray
    sigma_min: float
    damping: float
    velocity_scale: float
    null_space_scale: float
    limited_joints: tuple[str, ...]
    frame_degenerate: bool = False
    guard: GuardReport | None = None
    safety: SafetyReport | None = None

    @property
    def guarded(self) -> bool:
        """The guard slowed or halted this step."""
        return self.guard is not None and self.guard.scale < 1.0

    @property
    def damped(self) -> bool:
        return self.damping > 0.0

    @property
    def velocity_limited(self) -> bool:
        return self.velocity_scale < 1.0

    @property
    def position_limited(self) -> bool:
        return bool(self.limited_joints)

    @property
    def acceleration_limited(self) -> bool:
        """A joint acceleration limit shortened the step (the 3D safety layer's)."""
        return self.safety is not None and self.safety.acceleration_limited

    @property
    def limited(self) -> bool:
        """A velocity, position or acceleration limit acted on the step."""
        return self.velocity_limited or self.position_limited or self.acceleration_limited
