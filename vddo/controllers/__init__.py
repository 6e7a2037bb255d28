"""Controllers: the abstract base, the VDDO family, constraint/energy laws and composition."""

from vddo.controllers.base import Controller
from vddo.controllers.vddo import VDDO, VDDOIR, ZDAVDDO, Gain, PhaseLaw

__all__ = ["VDDO", "VDDOIR", "ZDAVDDO", "Controller", "Gain", "PhaseLaw"]
