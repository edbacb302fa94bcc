"""The keys of a scenario file: its sections, the keys of each table and their types, the
documented physical range of every number (docs/scenario-format.md) and the size limits."""

from __future__ import annotations

import re

from robin_pin.checks import (
    ANGLE,
    DAMPING,
    FEEDBACK,
    GAIN,
    HEIGHT,
    LENGTH,
    MARGIN,
    PERIOD,
    POSITION,
    THRESHOLD,
    Range,
)
from robin_pin.model import RANGES as ROBOT_PARAMETER_RANGES
from robin_pin.scene import DIRECTION, Box, Cylinder

MODES: tuple[str, ...] = ("developed_view", "conventional", "alternative")
#: Task dimension of each controller mode.
MODE_DIMENSIONS = {"developed_view": 4, "conventional": 6, "alternative": 5}
#: Script commands of a mode may have these extra entries: developed_view's fifth, the tilt
#: rate [rad/s] (four entries: the report's command, tilt held).
MODE_EXTRA = {"developed_view": 1, "conventional": 0, "alternative": 0}
CONTROLLER_KEYS: dict[str, type | tuple[type, ...]] = {
    "mode": str,
    "frame": str,
    "h_star": float,
    "height_weights": (float, list),
    "obstacle_weights": (float, list),
    "margin": float,
    "null_space_gain": float,
    "feedback_gain": float,
    "damping_threshold": float,
    "max_damping": float,
    "dt": float,
    "joint_limit_gain": float,
}
OBSTACLE_KEYS = {
    "l": float,
    "z": float,
    "radius": float,
    "weight": float,
    "envelope": str,
    "shape": str,
    "height": float,
}
#: An obstacle's ``shape``, the older key of its ``envelope`` (still read): the report's
#: circle or the exact inlet envelope (:attr:`robin_pin.plant.Inlet.envelope`).
SHAPES = {"circle": "circle", "inlet": "exact"}
#: Most control steps a scenario's script may take (its planned steps, :attr:`Scenario.steps`;
#: a scripted run takes exactly these): 20 min at dt = 4 ms. A scripted run keeps about 2.3 kB
#: per step (the runs with and without the null-space term, the CSV and the plots: measured
#: with /usr/bin/time on ``jog_demo.py --script``; 0.3 GB without steps), so that the longest
#: run stays under about 1 GB (a script of 300,000 steps peaked at 0.97 GB).
MAX_STEPS = 300_000
#: Largest scenario file read [bytes] (10,000 obstacles take about 0.6 MB).
MAX_FILE_BYTES = 16 * 1024 * 1024
#: Most ``[[obstacles]]``, ``[[scene]]`` tables and ``[[script]]`` segments of a scenario.
MAX_OBSTACLES = 10_000
MAX_SCENE = 1_000
MAX_SEGMENTS = 100_000
#: Range of a script command's entries: linear rates [m/s] and angular rates [rad/s].
COMMAND = Range(-10.0, 10.0, "m/s or rad/s")
#: The documented physical range of every number of a scenario file (docs/scenario-format.md).
#: The robot's: those of :func:`robin_pin.load` (``cells``: 1 .. 20, checked there).
ROBOT_RANGES: dict[str, Range] = dict(ROBOT_PARAMETER_RANGES)
#: Controller ranges; ``margin`` may also be 0 (the report's terms exactly).
CONTROLLER_RANGES: dict[str, Range] = {
    "h_star": HEIGHT,
    "height_weights": GAIN,
    "obstacle_weights": GAIN,
    "margin": MARGIN,
    "null_space_gain": GAIN,
    "feedback_gain": FEEDBACK,
    "damping_threshold": THRESHOLD,
    "max_damping": DAMPING,
    "dt": PERIOD,
    "joint_limit_gain": GAIN,
}
#: Obstacle ranges (checked by :class:`robin_pin.plant.Inlet`, named ``inlet <key>``).
OBSTACLE_RANGES: dict[str, Range] = {
    "l": POSITION,
    "z": POSITION,
    "radius": LENGTH,
    "weight": GAIN,
    "height": LENGTH,
}
#: Ranges of the entries of the ``[[scene]]`` vectors and numbers, and of ``robot.base``.
SCENE_RANGES: dict[str, Range] = {
    "center": POSITION,
    "size": LENGTH,
    "rpy": ANGLE,
    "axis": DIRECTION,
    "radius": LENGTH,
    "length": LENGTH,
}
BASE_RANGES: dict[str, Range] = {"xyz": POSITION, "rpy": ANGLE}
SECTIONS = (
    "name",
    "description",
    "robot",
    "controller",
    "obstacles",
    "scene",
    "start",
    "script",
)
#: Keys of ``[robot] base``: T_0^b, the alternative chain's base dh_0 in the world frame b.
BASE_KEYS = ("xyz", "rpy")
#: Keys of a ``[[scene]]`` table of each ``type``: (required, optional); vectors are 3 floats.
SCENE_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "box": (("center", "size"), ("rpy", "name")),
    "cylinder": (("center", "axis", "radius", "length"), ("name",)),
}
SCENE_TYPES = {"box": Box, "cylinder": Cylinder}
SCENE_VECTORS = ("center", "size", "rpy", "axis")
#: Names of the 3D environment objects that are not scene obstacles (robin_pin.clearance):
#: the main pipe and the inlets of the developed-view obstacles.
RESERVED_NAME = re.compile(r"pipe|inlet_\d+")
