"""Forward dynamics of a model, RK4 on the configuration manifold, and joint friction."""

from vddo.dynamics.friction import Friction
from vddo.dynamics.rk4 import ModelDynamics, integrator, rk4_step

__all__ = ["Friction", "ModelDynamics", "integrator", "rk4_step"]
