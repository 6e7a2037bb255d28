"""Per-joint phase orbits resolved by computed torque (the multibody form of M20).

τ = M̂ a_des + Ĉ v + ĝ + b̂(v), a_des,i = u_i from the VDDO-family law on joint i's phase plane
(θ = q_i, ω = v_i); joints without an orbit are held by a_des,j = −k_p(q_j − q_0j) − k_d v_j.
For a 1-DOF gravity-free robot this is exactly τ = Î·u + b̂(ω) (M20).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vddo.control import logs
from vddo.control.base import Controller, ensure_finite, ensure_finite_state
from vddo.core import core as _core
from vddo.dynamics.friction import Friction
from vddo.exceptions import ConfigError, IncomputableError
from vddo.model import Robot, RobotState
from vddo.phase.laws import PhaseLaw


class JointPhaseController(Controller):
    """Computed torque with one VDDO-family law per chosen joint.

    Args:
        robot: the controller's model (M̂, Ĉ, ĝ; may differ from the plant).
        laws: joint name → law (its orbit is on that joint's (q_i, v_i) plane).
        friction_compensation: b̂(v), the controller's friction model (added as −τ_f).
        hold_gains: (k_p [1/s²], k_d [1/s]) for joints without a law.
    """

    sampled = True

    def __init__(
        self,
        robot: Robot,
        laws: dict[str, PhaseLaw],
        friction_compensation: Friction | None = None,
        hold_gains: tuple[float, float] = (100.0, 20.0),
        q_hold: np.ndarray | Sequence[float] | None = None,
    ) -> None:
        self.robot = robot
        self.rs = RobotState(robot)  # its own snapshot: the robot's shared one is not touched
        self.names = list(laws)
        self.laws = [laws[n] for n in self.names]
        self.iv = np.array([robot.joint_v_index(n) for n in self.names], int)
        self.iq = np.array([robot.joint_q_index(n) for n in self.names], int)
        if any(robot.model.nqs[robot.joint_id(n)] != 1 for n in self.names):
            raise ConfigError("phase orbits need joints with nq = 1 (not continuous joints)")
        self.free = np.setdiff1d(np.arange(robot.nv), self.iv)
        self.fc = friction_compensation.bind(robot.nv) if friction_compensation else None
        self.kp, self.kd = hold_gains
        self.q_hold = robot.q_default.copy() if q_hold is None else robot.check_q(q_hold)
        self._tf = np.zeros(robot.nv)
        self._a, self._xi = np.zeros(robot.nv), np.zeros(len(self.laws))
        self.reset()

    def core_spec(self) -> Any:
        """``_core.JointControllerSpec`` where the class, every law and the friction model are
        built in, else None."""
        laws = [law.core_spec() for law in self.laws]
        fc = self.fc.core_spec() if self.fc is not None else None
        if type(self) is not JointPhaseController or not laws or any(x is None for x in laws):
            return None
        if self.fc is not None and fc is None:
            return None
        return _core.JointControllerSpec(
            model=self.robot.model,
            laws=laws,
            iq=[int(i) for i in self.iq],
            iv=[int(i) for i in self.iv],
            free=[int(i) for i in self.free],
            kp=float(self.kp),
            kd=float(self.kd),
            q_hold=np.asarray(self.q_hold, float),
            compensation=fc,
        )

    def reset(self) -> None:
        self.u_prev = [law.initial_input() if law.has_memory else None for law in self.laws]
        self._u = list(self.u_prev)

    def commit(self) -> None:
        for i, law in enumerate(self.laws):
            if law.has_memory:
                self.u_prev[i] = self._u[i]

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        s = self.rs.update(q, v, with_dJ=False)
        a, xi = self._a, self._xi
        if self.free.size:
            dq = pin.difference(self.robot.model, self.q_hold, q)
            a[self.free] = -self.kp * dq[self.free] - self.kd * v[self.free]
        for i, law in enumerate(self.laws):
            th, om = q[self.iq[i]], v[self.iv[i]]
            try:
                u = law.u(th, om, self.u_prev[i])
            except IncomputableError as e:
                ensure_finite_state(q, v, "joint-space phase controller")
                e.joint = self.names[i]
                raise
            self._u[i] = u
            a[self.iv[i]] = u
            xi[i] = law.orbit.xi(th, om)
        tau = s.M @ a + s.h
        if self.fc is not None and self.fc.active:
            tau -= self.fc.torque(v, self._tf)
        return ensure_finite(tau, q, v, "joint-space phase controller")

    def log(self) -> dict[str, float | np.ndarray]:
        return {
            logs.XI: self._xi.copy(),
            logs.U: np.array(self._u, float),
            logs.S: self.rs.q[self.iq],  # fancy indexing copies
            logs.S_DOT: self.rs.v[self.iv],
        }
