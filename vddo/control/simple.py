"""Small building-block controllers: zero torque and constant torque (tests, benchmarks)."""

from __future__ import annotations

import numpy as np

from vddo.control.base import Controller
from vddo.model import Robot


class ZeroTorque(Controller):
    """τ = 0: the passive robot."""

    def __init__(self, robot: Robot, sampled: bool = True):
        self.sampled = sampled
        self._tau = np.zeros(robot.nv)

    def compute(self, t, q, v):
        return self._tau


class ConstantTorque(Controller):
    """τ = const ∈ R^n [N·m]."""

    def __init__(self, tau, sampled: bool = True):
        self.sampled = sampled
        self._tau = np.asarray(tau, float)

    def compute(self, t, q, v):
        return self._tau
