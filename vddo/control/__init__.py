"""Controllers and their composition: constraint-space and null-space laws (k phase coordinates
too), potentials, the task-space composition τ = Jᵀτ_x + Nᵀτ_n, and the per-joint
computed-torque phase controller."""

from vddo.control.base import Controller
from vddo.control.constraint import ConstraintPD, ConstraintSpaceLaw
from vddo.control.coordinates import PhaseCoordinatesLaw
from vddo.control.deployed import DeployedController
from vddo.control.joint_space import JointPhaseController
from vddo.control.nullspace import EnergyLaw, NullSpaceLaw, PhaseNullSpaceLaw
from vddo.control.potentials import (
    JointPotential,
    Potential,
    TaskCoordinatePotential,
    UserPotential,
)
from vddo.control.simple import ZeroTorque
from vddo.control.task_controller import TaskController

__all__ = [
    "ConstraintPD",
    "ConstraintSpaceLaw",
    "Controller",
    "DeployedController",
    "EnergyLaw",
    "JointPhaseController",
    "JointPotential",
    "NullSpaceLaw",
    "PhaseCoordinatesLaw",
    "PhaseNullSpaceLaw",
    "Potential",
    "TaskController",
    "TaskCoordinatePotential",
    "UserPotential",
    "ZeroTorque",
]
