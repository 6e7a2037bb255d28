"""The dynamic terms of a robot at one state (q, v), in buffers allocated once."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from vddo.exceptions import RobotError

if TYPE_CHECKING:  # the Robot owns its state; the state only reads the robot's model
    from vddo.model.robot import Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RobotState:
    """Dynamic terms at one state (q, v), valid until the next :meth:`update`.

    After ``update(q, v)``:
        M ∈ R^{n×n} symmetric mass matrix [kg·m²] (``pin.crba``),
        C ∈ R^{n×n} Coriolis matrix (``pin.computeCoriolisMatrix``; Ṁ − 2C skew),
        g ∈ R^n gravity torque [N·m], h = C v + g ∈ R^n [N·m] (formed on first access),
        frame placements ``data.oMf``, joint Jacobians and (``with_dJ``) their time variation.

    M, C and g may be live views of ``data.M``, ``data.C``, ``data.g`` (where eigenpy provides
    them; checked once at construction): ``data`` belongs to this snapshot, and a Pinocchio
    algorithm run on it by other code would change them too.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        m = robot.model
        self.model = m
        self.data = m.createData()
        n = m.nv
        self.q = np.zeros(m.nq)
        self.v = np.zeros(n)
        self.M = np.zeros((n, n))
        self.C = np.zeros((n, n))
        self.g = np.zeros(n)
        self._h = np.zeros(n)
        self._h_current = False
        self._has_dJ = False
        self._J: dict = {}
        self._Jd: dict = {}
        # crba fills only the upper triangle in Pinocchio < 4; find out once
        M0 = pin.crba(m, self.data, pin.neutral(m))
        self._upper_only = n > 1 and not np.any(np.tril(M0, -1)) and np.any(np.triu(M0, 1))
        # Where eigenpy hands out data.M, data.C, data.g as live views of Pinocchio's storage,
        # M, C, g are those views (no copy per update); otherwise copies.
        self._views = not self._upper_only and _live_views(m, self.data)
        if self._views:
            self.M, self.C, self.g = self.data.M, self.data.C, self.data.g

    def update(self, q: np.ndarray, v: np.ndarray, with_dJ: bool = True) -> RobotState:
        m, d = self.model, self.data
        np.copyto(self.q, q)
        np.copyto(self.v, v)
        # One kinematic pass gives oMi, joint velocities, J and (optionally) dJ; crba, C and g
        # reuse nothing of each other in Pinocchio's API, so these are the minimal four calls.
        if with_dJ:
            pin.computeJointJacobiansTimeVariation(m, d, self.q, self.v)
        else:
            pin.computeJointJacobians(m, d, self.q)
        pin.updateFramePlacements(m, d)
        pin.crba(m, d, self.q)
        pin.computeCoriolisMatrix(m, d, self.q, self.v)
        pin.computeGeneralizedGravity(m, d, self.q)
        if not self._views:
            if self._upper_only:
                np.copyto(self.M, np.triu(d.M))
                self.M += np.triu(d.M, 1).T
            else:
                np.copyto(self.M, d.M)
            np.copyto(self.C, d.C)
            np.copyto(self.g, d.g)
        self._h_current = False
        self._has_dJ = with_dJ
        self._J.clear()
        self._Jd.clear()
        return self

    def adopt(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """Take (q, v) as this snapshot's state for a pass that the compiled core runs on
        ``data`` itself (the same calls as :meth:`update` with ``with_dJ``)."""
        np.copyto(self.q, q)
        np.copyto(self.v, v)
        self._h_current = False
        self._has_dJ = True
        self._J.clear()
        self._Jd.clear()
        return self

    @property
    def h(self) -> np.ndarray:
        """h = C v + g ∈ R^n [N·m] (Pinocchio's nonlinear effects), read-only use."""
        if not self._h_current:
            np.matmul(self.C, self.v, out=self._h)
            self._h += self.g
            self._h_current = True
        return self._h

    def frame_position(self, frame_id: int) -> np.ndarray:
        """World position of a frame [m] ∈ R^3 (a view into Pinocchio data)."""
        return self.data.oMf[frame_id].translation

    def frame_rotation(self, frame_id: int) -> np.ndarray:
        return self.data.oMf[frame_id].rotation

    def frame_jacobian(self, frame_id: int, ref: pin.ReferenceFrame = LWA) -> np.ndarray:
        """Frame Jacobian ∈ R^{6×n} (linear rows first) in ``ref`` (default LOCAL_WORLD_ALIGNED).
        Computed once per update and frame (constraint terms on one frame share it); read-only."""
        key = (frame_id, ref)
        J = self._J.get(key)
        if J is None:
            J = self._J[key] = pin.getFrameJacobian(self.model, self.data, frame_id, ref)
        return J

    def frame_jacobian_dot(self, frame_id: int, ref: pin.ReferenceFrame = LWA) -> np.ndarray:
        """dJ/dt ∈ R^{6×n}; J̇v is the classical frame acceleration at zero q̈ (LWA). Cached
        like :meth:`frame_jacobian`."""
        if not self._has_dJ:
            raise RobotError("frame_jacobian_dot needs update(..., with_dJ=True)")
        key = (frame_id, ref)
        Jd = self._Jd.get(key)
        if Jd is None:
            Jd = self._Jd[key] = pin.getFrameJacobianTimeVariation(
                self.model, self.data, frame_id, ref
            )
        return Jd


# ---------------------------------------------------------------------- helpers
def _live_views(model: pin.Model, data: pin.Data) -> bool:
    """Whether data.M, data.C and data.g are views that later Pinocchio calls update."""
    if model.nv == 0:
        return False
    M, C, g = data.M, data.C, data.g
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = np.ones(model.nv)
    M_ref = pin.crba(model, data, q).copy()
    C_ref = pin.computeCoriolisMatrix(model, data, q, v).copy()
    g_ref = pin.computeGeneralizedGravity(model, data, q).copy()
    return bool(
        np.shares_memory(M, data.M)
        and np.array_equal(M, M_ref)
        and np.array_equal(C, C_ref)
        and np.array_equal(g, g_ref)
    )
