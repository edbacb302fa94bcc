"""Compiled signed distances between capsules and the plant (closed form or 1D convex search).

A capsule is a segment a-b swept by a sphere of radius rho. Its signed distance to a convex
solid with signed distance function f is min over t in [0, 1] of f(a + t (b - a)) - rho. f
is convex, so is its restriction to the segment: the minimiser is found in closed form for
the main pipe, for a cylinder whose closest axis point is inside its length (then the
distance to the side is the distance to the axis minus the radius) and between two
capsules (closest points of two segments); by golden-section search otherwise. Each distance
comes with its witness point on the segment and the unit normal n (the gradient of f there,
pointing away from the solid): the rate of the distance is n . v(witness) (envelope
theorem). Inside a solid the distance is negative: the penetration depth of the witness.

Solids are rows of an obstacle table ``(O, ROW)``, column 0 the kind:

- ``PIPE``     [0, R]: the main pipe, an infinite solid cylinder of radius R on the z axis;
- ``CYLINDER`` [1, p0 (3), u (3), length, r]: a finite solid cylinder from p0 along the
  unit axis u (a branch inlet: p0 on the pipe axis, length R + its height above the pipe);
- ``BOX``      [2, centre (3), rotation (9, row-major: box axes in frame 0 as columns),
  half sides (3)];
- ``TORUS``    [3, radius, z, tube]: the rail ring round the z axis (not convex: the best
  of nine samples of the segment, then golden section round it).

Nothing here allocates per call: the step evaluates ~200 pairs.
"""

from __future__ import annotations

import math

from robin_pin.core import core

PIPE, CYLINDER, BOX, TORUS = 0, 1, 2, 3
#: Width of an obstacle table row.
ROW = 20
_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)
#: Golden-section iterations: the bracket shrinks to 0.618^20 = 7e-5 of the segment (18 um
#: of a 0.25 m link), and the distance, flat at its minimum, is off by its square (< 1e-9 m).
SEARCH_ITERATIONS = 20


#: Signed distance [m] of the point (x, y, z) to the solid ``row``. (compiled: src/robin_core)
solid_value = core.solid_value


#: Signed distance [m] of the capsule a-b (3,), ``radius`` to the solid ``row``; writes the witness
#: point on the segment and the unit normal into ``witness`` and ``normal``. (compiled:
#: src/robin_core)
capsule_solid = core.capsule_solid
