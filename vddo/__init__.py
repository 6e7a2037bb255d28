"""vddo — make any URDF robot move on a desired orbit without a clock.

The public API: load a :class:`Robot`, state constraints (:class:`ConstraintMap` of terms), compose
a :class:`TaskController` from a constraint law and a null-space law (energy or a VDDO-family phase
law on an :class:`Orbit`), simulate it with a :class:`Plant` in a :class:`Simulator`, or load a
whole TOML scenario with :func:`load_scenario`. Layers and their import rule:
``docs/architecture.md``.
"""

from vddo.control import (
    ConstraintPD,
    Controller,
    EnergyLaw,
    JointPhaseController,
    JointPotential,
    PhaseNullSpaceLaw,
    TaskController,
    TaskCoordinatePotential,
    UserPotential,
)
from vddo.dynamics import Friction, ModelDynamics, rk4_step
from vddo.exceptions import (
    ConfigError,
    DivergenceError,
    IncomputableError,
    NotSupportedError,
    OutputError,
    RobotError,
    ScenarioError,
    SingularityError,
    VddoError,
)
from vddo.model import Robot, RobotState
from vddo.phase import (
    VDDO,
    VDDOIR,
    ZDAVDDO,
    Ellipse,
    FormulaOrbit,
    Gain,
    Normalisation,
    Orbit,
    PhaseLaw,
    SpiricSection,
    SuperEllipse,
)
from vddo.plant import ExternalTorque, Hold, Plant
from vddo.scenario import Scenario
from vddo.scenario import load as load_scenario
from vddo.sim import Simulator, Trajectory
from vddo.sim.metrics import Criteria, summarize
from vddo.task import (
    ConstraintMap,
    ConstraintTerm,
    FramePlanarAngle,
    FramePosition,
    JointOffset,
    TaskState,
    UserTerm,
)

__version__ = "0.1.0"

__all__ = [
    "VDDO",
    "VDDOIR",
    "ZDAVDDO",
    "ConfigError",
    "ConstraintMap",
    "ConstraintPD",
    "ConstraintTerm",
    "Controller",
    "Criteria",
    "DivergenceError",
    "Ellipse",
    "EnergyLaw",
    "ExternalTorque",
    "FormulaOrbit",
    "FramePlanarAngle",
    "FramePosition",
    "Friction",
    "Gain",
    "Hold",
    "IncomputableError",
    "JointOffset",
    "JointPhaseController",
    "JointPotential",
    "ModelDynamics",
    "Normalisation",
    "NotSupportedError",
    "Orbit",
    "OutputError",
    "PhaseLaw",
    "PhaseNullSpaceLaw",
    "Plant",
    "Robot",
    "RobotError",
    "RobotState",
    "Scenario",
    "ScenarioError",
    "Simulator",
    "SingularityError",
    "SpiricSection",
    "SuperEllipse",
    "TaskController",
    "TaskCoordinatePotential",
    "TaskState",
    "Trajectory",
    "UserPotential",
    "UserTerm",
    "VddoError",
    "load_scenario",
    "rk4_step",
    "summarize",
]
