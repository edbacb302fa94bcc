"""The plant the robot works on: the main pipe and its perpendicular branch inlets.

Frame 0 has its z axis on the main pipe's axis. A point of the pipe surface is (l, z) in
the developed view (report eq. 19): ``l = R phi`` the arc length round the pipe [m] (phi
the angle about z_0 from x_0), ``z`` the position along the pipe [m]. A branch inlet is
one :class:`Inlet`; its ``envelope`` names which of its two developed-view models the
objective (:class:`robin_pin.objective.Objective`) uses:

- ``"circle"``: the report's circle of radius r round (l, z) (eq. 25, 27), distance d;
- ``"exact"``: the inlet's intersection curve with the main pipe,
  (z - z0)^2 + R^2 sin^2((l - l0) / R) = r^2 (:mod:`robin_pin.inlet`), d^2 replaced by s^2,
  the squared distance of a surface point from the branch axis.

In 3D (:mod:`robin_pin.clearance`, the JOG's safety layer :mod:`robin_pin.safety`) an inlet
is a solid cylinder of radius r, its axis radial at phi0 = l / R, from the pipe axis out to
``height`` above the surface, whichever its envelope; the weld paths
(:mod:`robin_pin.weld`) go round its circle.

``CircularObstacle`` and ``InletObstacle``, the names of the two envelopes before there was
one inlet type, are deprecated aliases: calling one warns and returns an :class:`Inlet`
with envelope ``"circle"`` / ``"exact"``; ``isinstance(x, CircularObstacle)`` holds for every
inlet (an InletObstacle was a CircularObstacle), ``isinstance(x, InletObstacle)`` for an
exact one.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import KW_ONLY, dataclass
from typing import TYPE_CHECKING

from robin_pin.checks import GAIN, LENGTH, POSITION, Range, real
from robin_pin.exceptions import ParameterError

#: The developed-view models of an inlet: the report's circle, the exact envelope.
ENVELOPES: tuple[str, ...] = ("circle", "exact")
#: How far a branch stands out above the main pipe surface by default [m].
DEFAULT_INLET_HEIGHT = 0.5
#: Length of the main pipe cylinder by default [m], centred on z = 0.
DEFAULT_PIPE_LENGTH = 20.0
#: Ranges: the pipe radius, inlet radii and heights are lengths (1 mm to 10 m,
#: :data:`robin_pin.checks.LENGTH`), inlet positions within 1 km (``POSITION``), weights
#: ``GAIN`` (0 to 1e6); the main pipe cylinder is 10 cm to 1 km long.
PIPE_LENGTH = Range(0.1, 1000.0, "m")


@dataclass(frozen=True)
class Pipe:
    """The main pipe: a solid cylinder of ``radius`` R [m] on the z axis of frame 0,
    ``length`` [m] centred on z = 0 (the developed view takes it endless; the 3D clearance
    models it this long).

    Ranges: ``radius`` in :data:`robin_pin.checks.LENGTH`, ``length`` in
    :data:`PIPE_LENGTH`; a ParameterError naming the value otherwise.
    """

    radius: float
    length: float = DEFAULT_PIPE_LENGTH

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", real("pipe radius", self.radius, within=LENGTH))
        object.__setattr__(self, "length", real("pipe length", self.length, within=PIPE_LENGTH))


@dataclass(frozen=True)
class Inlet:
    """A branch pipe perpendicular to the main pipe.

    ``l``, ``z`` [m]: where its axis meets the main pipe surface, in the developed view
    (eq. 19; phi0 = l / R); ``radius`` r [m]; ``weight`` w_j^* [-] of its terms in the
    objective (eq. 25, 27); ``height`` [m]: how far it stands out above the main pipe
    surface (the 3D layer; the developed view ignores it); ``envelope``: its developed-view
    model, ``"circle"`` (the report's circle of radius r, eq. 25/27: the squared distance
    d^2 of a point from (l, z)) or ``"exact"`` (d^2 replaced by s^2 = (z - z0)^2 + R^2 S(u),
    u = (l - l0) / R, S = sin^2 u where cos u >= 0 and 1 behind the branch: the squared
    distance of the surface point from the branch axis, so s - r is the exact clearance on
    the surface; a link's term uses the minimiser of s^2 on it).

    The circle lies inside the exact envelope and is close to it only when r << R
    (:mod:`robin_pin.inlet`). ``weight``, ``height`` and ``envelope`` are keywords.

    Ranges: ``l``, ``z`` in :data:`robin_pin.checks.POSITION`, ``radius`` and ``height`` in
    ``LENGTH``, ``weight`` in ``GAIN``, ``envelope`` one of :data:`ENVELOPES`; a
    ParameterError naming the value otherwise. That r is below the pipe's R is checked
    where R is known (:class:`robin_pin.objective.Objective`, ``Environment``, scenarios).
    """

    l: float
    z: float
    radius: float
    _: KW_ONLY
    weight: float = 1.0
    height: float = DEFAULT_INLET_HEIGHT
    envelope: str = "circle"

    def __post_init__(self) -> None:
        for name, within in (
            ("l", POSITION), ("z", POSITION), ("radius", LENGTH), ("weight", GAIN),
            ("height", LENGTH),
        ):  # fmt: skip
            value = real(f"inlet {name}", getattr(self, name), within=within)
            object.__setattr__(self, name, value)
        if not isinstance(self.envelope, str) or self.envelope not in ENVELOPES:
            raise ParameterError(
                f"inlet envelope {self.envelope!r} is not one of {', '.join(ENVELOPES)}"
            )

    @classmethod
    def from_obstacle(cls, obstacle: Inlet, height: float | None = None) -> Inlet:
        """Deprecated (there is one inlet type now): ``obstacle`` itself, of ``height`` [m]
        when given."""
        warnings.warn(
            "Inlet.from_obstacle is deprecated: an obstacle is an Inlet "
            "(dataclasses.replace(obstacle, height=...) changes its height)",
            DeprecationWarning,
            stacklevel=2,
        )
        return obstacle if height is None else dataclasses.replace(obstacle, height=height)


class _DeprecatedInlet(type):
    """The metaclass of the deprecated inlet names: calling one warns and returns an
    :class:`Inlet` of the name's ``envelope``, with the old positional order (l, z,
    radius, weight, height); ``isinstance`` holds for the inlets of its ``envelopes``."""

    envelope: str
    envelopes: tuple[str, ...]

    def __call__(
        cls,
        l: float,
        z: float,
        radius: float,
        weight: float = 1.0,
        height: float = DEFAULT_INLET_HEIGHT,
    ) -> Inlet:
        warnings.warn(
            f"{cls.__name__} is deprecated: use robin_pin.Inlet(l, z, radius, weight=..., "
            f"height=..., envelope={cls.envelope!r})",
            DeprecationWarning,
            stacklevel=2,
        )
        return Inlet(l, z, radius, weight=weight, height=height, envelope=cls.envelope)

    def __instancecheck__(cls, instance: object) -> bool:
        return isinstance(instance, Inlet) and instance.envelope in cls.envelopes


if TYPE_CHECKING:  # type checkers see the one type
    CircularObstacle = Inlet
    InletObstacle = Inlet
else:

    class CircularObstacle(metaclass=_DeprecatedInlet):
        """Deprecated: ``Inlet(l, z, radius, weight=..., height=...)`` (envelope "circle")."""

        envelope = "circle"
        envelopes = ENVELOPES

    class InletObstacle(metaclass=_DeprecatedInlet):
        """Deprecated: ``Inlet(l, z, radius, weight=..., height=..., envelope="exact")``."""

        envelope = "exact"
        envelopes = ("exact",)
