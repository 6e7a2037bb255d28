"""vddo — make any URDF robot move on a desired orbit without a clock.

The public API: load a :class:`Robot`, state constraints (:class:`ConstraintMap` of terms), compose
a :class:`TaskController` from a constraint law and a null-space law (energy or a VDDO-family phase
law on an :class:`Orbit`), simulate it with a :class:`Plant` in a :class:`Simulator`, or load a
whole TOML scenario with :func:`load_scenario`. Layers and their import rule:
``docs/architecture.md``.

The names load on first use (PEP 562 ``__getattr__``): ``import vddo`` costs no Pinocchio or
NumPy import, so the ``vddo`` command sets up its signal handling before the heavy imports and
``vddo --version`` answers at once; ``from vddo import Robot`` imports what Robot needs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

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

if TYPE_CHECKING:  # what the lazy names are, for type checkers and readers
    from vddo.control import (
        ConstraintPD,
        Controller,
        DeployedController,
        EnergyLaw,
        JointPhaseController,
        JointPotential,
        PhaseCoordinatesLaw,
        PhaseNullSpaceLaw,
        TaskController,
        TaskCoordinatePotential,
        UserPotential,
    )
    from vddo.dynamics import Friction, ModelDynamics, rk4_step
    from vddo.model import Robot, RobotState
    from vddo.phase import (
        VDDO,
        VDDOIR,
        ZDAVDDO,
        Ellipse,
        FormulaOrbit,
        FourierOrbit,
        Gain,
        Normalisation,
        Orbit,
        PhaseCoupling,
        PhaseLaw,
        SpiricSection,
        SuperEllipse,
    )
    from vddo.plant import ExternalTorque, Hold, Plant
    from vddo.scenario import Scenario
    from vddo.scenario import load as load_scenario
    from vddo.scenario.controller import load_controller
    from vddo.scenario.rollout import rollout
    from vddo.sim import Simulator, Trajectory
    from vddo.sim.metrics import Criteria, summarize
    from vddo.sim.run_folder import load_run
    from vddo.task import (
        ConstraintMap,
        ConstraintTerm,
        FrameAxis,
        FrameOrientation,
        FramePlanarAngle,
        FramePosition,
        JointOffset,
        PhaseCoordinateMap,
        PhaseCoordinateState,
        TaskState,
        UserTerm,
    )

# public name -> (module, attribute): the imports above, run on first use
_LAZY = {
    **dict.fromkeys(
        (
            "ConstraintPD",
            "Controller",
            "DeployedController",
            "EnergyLaw",
            "JointPhaseController",
            "JointPotential",
            "PhaseCoordinatesLaw",
            "PhaseNullSpaceLaw",
            "TaskController",
            "TaskCoordinatePotential",
            "UserPotential",
        ),
        "vddo.control",
    ),
    **dict.fromkeys(("Friction", "ModelDynamics", "rk4_step"), "vddo.dynamics"),
    **dict.fromkeys(("Robot", "RobotState"), "vddo.model"),
    **dict.fromkeys(
        (
            "VDDO",
            "VDDOIR",
            "ZDAVDDO",
            "Ellipse",
            "FormulaOrbit",
            "FourierOrbit",
            "Gain",
            "Normalisation",
            "Orbit",
            "PhaseCoupling",
            "PhaseLaw",
            "SpiricSection",
            "SuperEllipse",
        ),
        "vddo.phase",
    ),
    **dict.fromkeys(("ExternalTorque", "Hold", "Plant"), "vddo.plant"),
    "Scenario": "vddo.scenario",
    "load_scenario": "vddo.scenario",
    "load_controller": "vddo.scenario.controller",
    "rollout": "vddo.scenario.rollout",
    **dict.fromkeys(("Simulator", "Trajectory"), "vddo.sim"),
    "load_run": "vddo.sim.run_folder",
    **dict.fromkeys(("Criteria", "summarize"), "vddo.sim.metrics"),
    **dict.fromkeys(
        (
            "ConstraintMap",
            "ConstraintTerm",
            "FrameAxis",
            "FrameOrientation",
            "FramePlanarAngle",
            "FramePosition",
            "JointOffset",
            "PhaseCoordinateMap",
            "PhaseCoordinateState",
            "TaskState",
            "UserTerm",
        ),
        "vddo.task",
    ),
}
_RENAMED = {"load_scenario": "load"}
_SUBPACKAGES = frozenset(
    (
        "analysis",
        "cli",
        "control",
        "core",
        "dynamics",
        "model",
        "outputs",
        "phase",
        "plant",
        "reproduce",
        "scenario",
        "sim",
        "task",
        "viz",
    )
)


if not TYPE_CHECKING:  # hidden from type checkers, which then flag a name vddo lacks

    def __getattr__(name: str) -> Any:
        """A public name (imported from its module on first use and kept) or a subpackage."""
        module = _LAZY.get(name)
        if module is not None:
            value = getattr(importlib.import_module(module), _RENAMED.get(name, name))
            globals()[name] = value
            return value
        if name in _SUBPACKAGES:
            return importlib.import_module(f"vddo.{name}")
        raise AttributeError(f"module 'vddo' has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*globals(), *__all__})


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
    "DeployedController",
    "DivergenceError",
    "Ellipse",
    "EnergyLaw",
    "ExternalTorque",
    "FormulaOrbit",
    "FourierOrbit",
    "FrameAxis",
    "FrameOrientation",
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
    "PhaseCoordinateMap",
    "PhaseCoordinateState",
    "PhaseCoordinatesLaw",
    "PhaseCoupling",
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
    "load_controller",
    "load_run",
    "load_scenario",
    "rk4_step",
    "rollout",
    "summarize",
]
