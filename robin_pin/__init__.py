"""robin_pin: the ROBIN pipe-inspection robot on Pinocchio, with its developed-view JOG."""

from robin_pin.description import PARAMETERS, VARIANTS, default_parameters, load, urdf_string
from robin_pin.exceptions import (
    ConfigurationError,
    FrameError,
    ParameterError,
    RobinError,
    ScenarioError,
    SingularityError,
)

__all__ = [
    "PARAMETERS",
    "VARIANTS",
    "ConfigurationError",
    "FrameError",
    "ParameterError",
    "RobinError",
    "ScenarioError",
    "SingularityError",
    "default_parameters",
    "load",
    "urdf_string",
]
