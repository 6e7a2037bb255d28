"""Orientation constraints on SO(3): a frame's whole orientation, or one of its axes along a
world direction.

Both use the frame's angular Jacobian J_ω ∈ R^{3×n} (LOCAL_WORLD_ALIGNED: ω = J_ω v is the world
angular velocity) and its time variation J̇_ω; J̇ is the exact time derivative of J along
q̇ = v (tests/task/test_orientation.py checks both against central differences).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from vddo.core import core as _core
from vddo.exceptions import ConfigError
from vddo.model import Robot, RobotState
from vddo.task.terms import ConstraintTerm, axis_vector

if TYPE_CHECKING:
    from typing import Any


def skew(w: np.ndarray) -> np.ndarray:
    """[w]× ∈ R^{3×3}: [w]× u = w × u."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def quaternion_matrix(xyzw: ArrayLike) -> np.ndarray:
    """The rotation matrix of a unit quaternion [x, y, z, w] (Pinocchio's and ROS's order)."""
    q = np.asarray(xyzw, float).reshape(-1)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ConfigError(f"a quaternion is 4 finite numbers [x, y, z, w], got {q.tolist()}")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-6:
        raise ConfigError(f"the quaternion {q.tolist()} is not of unit norm (|q| = {n:.6g})")
    return pin.Quaternion(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix()


SMALL_ANGLE = 1e-2
"""Below this angle [rad] Jlog₃ and its time derivative take their series. Pinocchio 4.1's
closed forms cancel there: its Jlog3 loses digits below about 1e-2 rad (the derivative of J by
central differences then disagrees by 3e-7 at 2e-3 rad), its Hlog3 returns NaN below about
1e-8 rad, i.e. exactly on target. The series' next terms are O(θ⁶) ≈ 1e-18 at 1e-2 rad."""


def _jlog3(Re: np.ndarray, x: np.ndarray, wb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Jlog₃(R_e), d/dt Jlog₃(R_e) along the body angular velocity ω_b), each 3×3. Near the
    identity, from Jlog₃ = I + ½[x]× + c(θ)[x]×² with c = 1/θ² − cot(θ/2)/(2θ) = 1/12 + θ²/720 +
    θ⁴/30240 + O(θ⁶) and ẋ = Jlog₃ ω_b: d/dt Jlog₃ = ½[ẋ]× + c([ẋ]×[x]× + [x]×[ẋ]×) + ċ[x]×²,
    ċ = (x·ẋ)(1/360 + θ²/7560)."""
    th2 = float(x @ x)
    if th2 >= SMALL_ANGLE**2:
        return pin.Jlog3(Re), pin.Hlog3(Re, wb)
    X = skew(x)
    X2 = X @ X
    Jl = np.eye(3) + 0.5 * X + (1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0) * X2
    xd = Jl @ wb
    Xd = skew(xd)
    c = 1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0
    cd = float(x @ xd) * (1.0 / 360.0 + th2 / 7560.0)
    return Jl, 0.5 * Xd + c * (Xd @ X + X @ Xd) + cd * X2


class FrameOrientation(ConstraintTerm):
    """x = log₃(R_tᵀ R(q)) ∈ R³ [rad]: the rotation vector taking the target orientation R_t to
    the frame's R (in the frame's own axes); |x| is the angle between them.

    With ω_b = Rᵀ J_ω v the body angular velocity, d/dt log₃(R_e) = Jlog₃(R_e) ω_b, so
    J = Jlog₃(R_e) J_ω^L and J̇ = Hlog₃(R_e, ω_b) J_ω^L + Jlog₃(R_e) J̇_ω^L, where
    J_ω^L = Rᵀ J_ω, J̇_ω^L = Rᵀ J̇_ω − [ω_b]× J_ω^L and Hlog₃(R, w) = d/dt Jlog₃(R exp(t w))
    (Pinocchio's). log₃ jumps at an angle of π (the rotation vector flips): a start within π of
    the target is on the target's side.
    """

    dim = 3
    unit = "rad"

    def __init__(self, robot: Robot, frame: str, target: np.ndarray) -> None:
        self.fid = robot.frame_id(frame)
        R = np.asarray(target, float)
        if R.shape == (4,):
            R = quaternion_matrix(R)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9):
            raise ConfigError("an orientation target is a unit quaternion or a rotation matrix")
        self.target = R
        self.name = f"{frame}.orientation"

    def core_spec(self) -> Any:
        if type(self) is not FrameOrientation or _core is None:
            return None
        return _core.TermSpec(
            kind=_core.TermKind.orientation, frame=int(self.fid), rotation=self.target
        )

    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        R = s.frame_rotation(self.fid)
        Re = self.target.T @ R
        x[:] = pin.log3(Re)
        Jw, Jdw = s.frame_jacobian(self.fid)[3:], s.frame_jacobian_dot(self.fid)[3:]
        JwL = R.T @ Jw
        wb = JwL @ s.v
        JdwL = R.T @ Jdw - skew(wb) @ JwL
        Jl, Hl = _jlog3(Re, x, wb)
        J[:] = Jl @ JwL
        Jd[:] = Hl @ JwL + Jl @ JdwL


class FrameAxis(ConstraintTerm):
    """x = E d ∈ R² [rad, small angles]: the two components, across a world ``direction`` u, of
    the frame axis d = R(q) b (``frame_axis`` b); E ∈ R^{2×3} an orthonormal basis of u⊥.
    x = 0 where d ∥ ±u; |x| = sin of the angle to u. The axis may spin about u freely (two rows,
    not three).

    ḋ = ω × d = −[d]× J_ω v, so J = −E[d]× J_ω and J̇ = −E[ḋ]× J_ω − E[d]× J̇_ω. Both d = u and
    d = −u zero x: the pre-run check (:attr:`aligned`) tells which one a projected start found.
    """

    dim = 2
    unit = "rad"

    def __init__(
        self,
        robot: Robot,
        frame: str,
        direction: ArrayLike = (0.0, 0.0, -1.0),
        frame_axis: str = "z",
    ) -> None:
        self.fid = robot.frame_id(frame)
        u = np.asarray(direction, float).reshape(-1)
        if u.shape != (3,) or not np.all(np.isfinite(u)) or np.linalg.norm(u) < 1e-9:
            raise ConfigError(f"an axis direction is a nonzero world 3-vector, got {u.tolist()}")
        self.direction = u / np.linalg.norm(u)
        self.b = axis_vector(frame_axis)
        a = np.eye(3)[int(np.argmin(np.abs(self.direction)))]  # the axis least along u
        e1 = np.cross(self.direction, a)
        e1 /= np.linalg.norm(e1)
        self.E = np.vstack([e1, np.cross(self.direction, e1)])
        self.name = f"{frame}.{frame_axis} along {np.round(self.direction, 3).tolist()}"

    def core_spec(self) -> Any:
        if type(self) is not FrameAxis or _core is None:
            return None
        return _core.TermSpec(
            kind=_core.TermKind.axis, frame=int(self.fid), frame_axis=self.b, across=self.E
        )

    def aligned(self, s: RobotState) -> float:
        """d·u ∈ [−1, 1] at ``s``: +1 along the direction, −1 against it."""
        return float(self.direction @ (s.frame_rotation(self.fid) @ self.b))

    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        d = s.frame_rotation(self.fid) @ self.b
        Jw, Jdw = s.frame_jacobian(self.fid)[3:], s.frame_jacobian_dot(self.fid)[3:]
        dd = np.cross(Jw @ s.v, d)
        x[:] = self.E @ d
        Ed = self.E @ skew(d)
        J[:] = -Ed @ Jw
        Jd[:] = -(self.E @ skew(dd)) @ Jw - Ed @ Jdw
