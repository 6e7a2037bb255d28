"""The simulated robot: forward dynamics with friction, saturation, external torques and holds."""

from vddo.plant.interaction import ExternalTorque, Hold
from vddo.plant.plant import Plant

__all__ = ["ExternalTorque", "Hold", "Plant"]
