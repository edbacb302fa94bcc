"""The ROBIN description files (urdf/, srdf/), installed as the data package robin_description.

Paths in the style of robot_descriptions / example-robot-data: :data:`PACKAGE_PATH` (this
folder), :data:`XACRO_PATH` (the robot, ``urdf/robin.urdf.xacro``), :data:`SRDF_XACRO_PATH`
(its ``home`` posture and collision pairs, ``srdf/robin.srdf.xacro``); expand them with
``robin_pin.urdf_string`` / ``robin_pin.model.srdf_string`` or plain ``xacro``.
"""

import os

PACKAGE_PATH: str = os.path.dirname(os.path.abspath(__file__))
XACRO_PATH: str = os.path.join(PACKAGE_PATH, "urdf", "robin.urdf.xacro")
SRDF_XACRO_PATH: str = os.path.join(PACKAGE_PATH, "srdf", "robin.srdf.xacro")

__all__ = ["PACKAGE_PATH", "SRDF_XACRO_PATH", "XACRO_PATH"]
