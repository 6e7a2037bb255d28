"""Small building-block controllers: zero torque, constant torque, gravity-compensated PD."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vddo.controllers.base import Controller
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


class JointPD(Controller):
    """τ = g(q) − K_p (q ⊖ q_d) − K_d v: gravity-compensated joint PD."""

    def __init__(self, robot: Robot, q_d, kp: float, kd: float, sampled: bool = True):
        self.robot, self.sampled = robot, sampled
        self.q_d = robot.check_q(q_d, "q_d")
        self.kp, self.kd = kp, kd

    def compute(self, t, q, v):
        m, d = self.robot.model, self.robot.state.data
        g = pin.computeGeneralizedGravity(m, d, q)
        return g - self.kp * pin.difference(m, self.q_d, q) - self.kd * v
