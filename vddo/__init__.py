"""vddo — make any URDF robot move on a desired orbit without a clock."""

from vddo.exceptions import (
    ConfigError,
    DivergenceError,
    IncomputableError,
    NotSupportedError,
    RobotError,
    ScenarioError,
    SingularityError,
    VddoError,
)
from vddo.model import Robot, RobotState
from vddo.sim import Friction, Hold, Plant, Simulator, Trajectory

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DivergenceError",
    "Friction",
    "Hold",
    "IncomputableError",
    "NotSupportedError",
    "Plant",
    "Robot",
    "RobotError",
    "RobotState",
    "ScenarioError",
    "Simulator",
    "SingularityError",
    "Trajectory",
    "VddoError",
]
