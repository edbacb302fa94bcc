"""robin_pin: the ROBIN pipe-inspection robot on Pinocchio, with its developed-view JOG."""

from robin_pin.developed_view import COORDINATES, REPORT_COORDINATES, developed_view
from robin_pin.exceptions import (
    ConfigurationError,
    CoreError,
    FrameError,
    OutputError,
    ParameterError,
    RobinError,
    ScenarioError,
    SingularityError,
)
from robin_pin.jog import JogController, JogStep, alternative_controller, conventional_controller
from robin_pin.model import PARAMETERS, VARIANTS, default_parameters, load, urdf_string
from robin_pin.objective import Objective
from robin_pin.plant import CircularObstacle, Inlet, InletObstacle, Pipe
from robin_pin.safety import SafetySettings
from robin_pin.safety_report import GroupClearance, SafetyReport
from robin_pin.scenario import Scenario, load_scenario
from robin_pin.scene import Box, Cylinder

__all__ = [
    "COORDINATES",
    "PARAMETERS",
    "REPORT_COORDINATES",
    "VARIANTS",
    "Box",
    "CircularObstacle",
    "ConfigurationError",
    "CoreError",
    "Cylinder",
    "FrameError",
    "GroupClearance",
    "Inlet",
    "InletObstacle",
    "JogController",
    "JogStep",
    "Objective",
    "OutputError",
    "ParameterError",
    "Pipe",
    "RobinError",
    "SafetyReport",
    "SafetySettings",
    "Scenario",
    "ScenarioError",
    "SingularityError",
    "alternative_controller",
    "conventional_controller",
    "default_parameters",
    "developed_view",
    "load",
    "load_scenario",
    "urdf_string",
]
