"""The closed-loop simulator, its trajectory and log schema, the step checks, the metrics and
the run's verdict, and the 1-DOF phase batch."""

from vddo.sim.phase_batch import PhaseBatch, one_dof_inertia, simulate_phase_batch
from vddo.sim.simulator import MAX_RUN_BYTES, Simulator
from vddo.sim.trajectory import Trajectory

__all__ = [
    "MAX_RUN_BYTES",
    "PhaseBatch",
    "Simulator",
    "Trajectory",
    "one_dof_inertia",
    "simulate_phase_batch",
]
