"""Scenarios as data: a TOML file with the pipe, the robot, the controller, obstacles, 3D
scene obstacles, the start pose and a JOG script. The format is documented in
``docs/scenario-format.md``.

``load_scenario("seed")`` loads a shipped scenario by name; any other string or path is a
file. Every key is checked: a missing or unknown key, a wrong type, a non-finite value or one
outside its documented physical range (:data:`CONTROLLER_RANGES` and the others, from
:mod:`robin_pin.checks`) raises :class:`ScenarioError` naming the key, the value, the range
and the file; so does a file that cannot be read or parsed (too large, not UTF-8, not TOML,
nested too deeply) and any error of the library while the scenario's robot, controller and
start are built.

Read top-down, one concept per module (every public name is importable from this package):

- :mod:`~robin_pin.scenario.scenario`: :class:`Scenario`, the checked scenario, and the
  :class:`Segment` of its script;
- :mod:`~robin_pin.scenario.parse`: :func:`load_scenario` and :func:`parse_scenario`, the
  sections parsed, then checked together (script, obstacles, start pose);
- :mod:`~robin_pin.scenario.file`: :func:`read_scenario_file`, a shipped name or a file to
  its TOML tables, and :func:`shipped_scenarios`;
- :mod:`~robin_pin.scenario.sections`: the parser of each section (``[robot]``,
  ``[controller]``, ``[[obstacles]]``, ``[[scene]]``, ``[[script]]``, ``[start]``);
- :mod:`~robin_pin.scenario.overlaps`: :func:`overlap` and :func:`first_overlap` of the
  obstacle circles;
- :mod:`~robin_pin.scenario.values`: the check of one value (:func:`typed`, :func:`show`
  and the table checks), shared with the weld scenarios;
- :mod:`~robin_pin.scenario.schema`: the keys, their types and ranges, the size limits.
"""

from robin_pin.scenario.file import read_scenario_file, shipped_scenarios
from robin_pin.scenario.overlaps import first_overlap, overlap
from robin_pin.scenario.parse import load_scenario, parse_scenario
from robin_pin.scenario.scenario import Scenario, Segment
from robin_pin.scenario.schema import (
    BASE_KEYS,
    BASE_RANGES,
    COMMAND,
    CONTROLLER_KEYS,
    CONTROLLER_RANGES,
    MAX_FILE_BYTES,
    MAX_OBSTACLES,
    MAX_SCENE,
    MAX_SEGMENTS,
    MAX_STEPS,
    MODE_DIMENSIONS,
    MODE_EXTRA,
    MODES,
    OBSTACLE_KEYS,
    OBSTACLE_RANGES,
    RESERVED_NAME,
    ROBOT_RANGES,
    SCENE_KEYS,
    SCENE_RANGES,
    SCENE_TYPES,
    SCENE_VECTORS,
    SECTIONS,
    SHAPES,
)
from robin_pin.scenario.values import show, typed

__all__ = [
    "BASE_KEYS",
    "BASE_RANGES",
    "COMMAND",
    "CONTROLLER_KEYS",
    "CONTROLLER_RANGES",
    "MAX_FILE_BYTES",
    "MAX_OBSTACLES",
    "MAX_SCENE",
    "MAX_SEGMENTS",
    "MAX_STEPS",
    "MODES",
    "MODE_DIMENSIONS",
    "MODE_EXTRA",
    "OBSTACLE_KEYS",
    "OBSTACLE_RANGES",
    "RESERVED_NAME",
    "ROBOT_RANGES",
    "SCENE_KEYS",
    "SCENE_RANGES",
    "SCENE_TYPES",
    "SCENE_VECTORS",
    "SECTIONS",
    "SHAPES",
    "Scenario",
    "Segment",
    "first_overlap",
    "load_scenario",
    "overlap",
    "parse_scenario",
    "read_scenario_file",
    "shipped_scenarios",
    "show",
    "typed",
]
