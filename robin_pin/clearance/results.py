"""What a :class:`~robin_pin.clearance.model.ClearanceModel` returns: the 3D clearance at one
configuration (:class:`Clearance`: the closest pair, per link, per object, per pair) and
along a trajectory (:class:`ClearanceTrace`)."""

from __future__ import annotations

import math
import types
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from robin_pin.clearance.environment import PIPE
from robin_pin.exceptions import ParameterError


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
