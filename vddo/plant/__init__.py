"""The simulated robot: forward dynamics with friction, saturation, external torques and holds
(Pinocchio's, or MuJoCo's with contact: :mod:`vddo.plant.mujoco_plant`)."""

from vddo.plant.interaction import ExternalTorque, Hold
from vddo.plant.mujoco_model import MujocoOptions, Obstacle
from vddo.plant.mujoco_plant import MujocoPlant
from vddo.plant.plant import Plant

__all__ = ["ExternalTorque", "Hold", "MujocoOptions", "MujocoPlant", "Obstacle", "Plant"]
