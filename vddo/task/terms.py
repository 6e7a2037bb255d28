"""Constraint primitives that stack into the constraint map x(q) ∈ R^m (G5).

Each term fills its rows of x, J = ∂x/∂q ∈ R^{m×n} (w.r.t. the tangent space, n = nv) and
J̇ ∈ R^{m×n} from a current :class:`~vddo.model.RobotState` (J̇ v is the classical
time-derivative term of ẍ = J q̈ + J̇ v).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from vddo.core import core as _core
from vddo.exceptions import ConfigError, RobotError, SingularityError
from vddo.model import Robot, RobotState

AXES = {"x": 0, "y": 1, "z": 2}

# 1 − (a·d)² below which a planar angle counts as undefined (d ∥ a); the compiled core
# (vddo/core/snapshot.hpp) uses the same
RHO_MIN = 1e-12


def axis_vector(axis: str | int) -> np.ndarray:
    """Unit world axis from 'x', 'y', 'z', '-x', '-y', '-z' (or 0, 1, 2)."""
    if isinstance(axis, str) and axis.startswith("-"):
        return -np.eye(3)[axis_index(axis[1:])]
    return np.eye(3)[axis_index(axis)]


def axis_index(axis: str | int) -> int:
    if isinstance(axis, str) and axis in AXES:
        return AXES[axis]
    if axis in (0, 1, 2) and not isinstance(axis, bool):
        return int(axis)
    raise ConfigError(
        f"unknown axis {axis!r}; choices: 'x', 'y', 'z' (and '-x', '-y', '-z' "
        "for an angle's zero or frame axis)"
    )


def _minus(target: float) -> str:
    """ "− target" as a term's name writes it: "- 0.5", "+ 1.2" for a target of −1.2."""
    return f"+ {-target:g}" if target < 0 else f"- {target + 0.0:g}"  # + 0.0: no "-0"


class ConstraintTerm(ABC):
    """A block of rows of x(q)."""

    dim: int = 1
    name: str = "term"
    unit: str = ""
    """Unit of the rows ("m", "rad", or "" when the term does not say)."""

    @abstractmethod
    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        """Write x ∈ R^dim, J ∈ R^{dim×n}, J̇ ∈ R^{dim×n} at the state of ``s``."""

    def core_spec(self) -> Any:
        """The term as the compiled core takes it (``_core.TermSpec``, row 0; evaluated by
        ``Snapshot::fill`` in ``vddo/core/snapshot.hpp``), or None: the term's :meth:`fill`
        then runs in Python. Only the built-in classes themselves answer; a subclass (which
        may change :meth:`fill`) runs in Python."""
        return None


class JointOffset(ConstraintTerm):
    """x = q_i ⊖ q_d [rad] of a 1-DOF joint (revolute, prismatic or continuous; for a
    continuous joint the difference is wrapped to (−π, π])."""

    def __init__(self, robot: Robot, joint: str, target: float = 0.0) -> None:
        j = robot.joint_id(joint)
        if robot.model.nvs[j] != 1:
            raise RobotError(f"joint offset needs a 1-DOF joint; {joint!r} has nv > 1")
        self.iv = robot.model.idx_vs[j]
        self.iq = robot.model.idx_qs[j]
        self.continuous = robot.model.nqs[j] == 2
        self.unit = (
            "m" if "P" in robot.model.joints[j].shortname().replace("JointModel", "") else "rad"
        )
        self.target = float(target)
        self.name = f"joint {joint} {_minus(self.target)}"
        self._c, self._s = np.cos(self.target), np.sin(self.target)

    def core_spec(self) -> Any:
        if type(self) is not JointOffset or _core is None:
            return None
        return _core.TermSpec(
            kind=_core.TermKind.joint,
            iq=int(self.iq),
            iv=int(self.iv),
            continuous=bool(self.continuous),
            target=self.target,
            cos=float(self._c),
            sin=float(self._s),
        )

    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        q = s.q
        if self.continuous:
            c, sn = q[self.iq], q[self.iq + 1]
            x[0] = np.arctan2(sn * self._c - c * self._s, c * self._c + sn * self._s)
        else:
            x[0] = q[self.iq] - self.target
        J[0].fill(0.0)
        J[0, self.iv] = 1.0
        Jd[0].fill(0.0)


class FramePosition(ConstraintTerm):
    """x = p_axis(q) − target [m]: one world-axis component of a frame's origin."""

    unit = "m"

    def __init__(self, robot: Robot, frame: str, axis: str | int, target: float = 0.0) -> None:
        self.fid = robot.frame_id(frame)
        self.k = axis_index(axis)
        self.target = float(target)
        self.name = f"{frame}.{'xyz'[self.k]} {_minus(self.target)}"

    def core_spec(self) -> Any:
        if type(self) is not FramePosition or _core is None:
            return None
        return _core.TermSpec(
            kind=_core.TermKind.position, frame=int(self.fid), axis=self.k, target=self.target
        )

    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        x[0] = s.frame_position(self.fid)[self.k] - self.target
        J[0] = s.frame_jacobian(self.fid)[self.k]
        Jd[0] = s.frame_jacobian_dot(self.fid)[self.k]


class FramePlanarAngle(ConstraintTerm):
    """x = φ(q) − target [rad]: planar angle of a frame axis about a world axis.

    φ = atan2(((r × d)·a), d·r) with d = R(q)·b the frame's ``frame_axis`` b in world, r the world
    ``zero`` axis and a the world rotation ``axis``: φ is measured from r, positive by the right
    hand about a (``zero`` and ``frame_axis`` may be negated, e.g. '-z'). On ``planar_3dof``
    (defaults a = +y, r = +z, b = +z) φ = q₁ + q₂ + q₃: 0 is the tool pointing up, π/2 along +x.
    The value is wrapped to (−π, π] around the target; keep targets within (−π, π).

    With ḋ = ω × d and α = a·d, φ̇ = ω·w with w = (a − α d)/(1 − α²) (the rate of d's projection
    on the plane ⊥ a), so J = wᵀ J_ω and J̇ = ẇᵀ J_ω + wᵀ J̇_ω (J_ω: the frame's angular rows,
    LOCAL_WORLD_ALIGNED). Undefined where d ∥ a.
    """

    unit = "rad"

    def __init__(
        self,
        robot: Robot,
        frame: str,
        target: float = 0.0,
        axis: str | int = "y",
        zero: str | int = "z",
        frame_axis: str | int = "z",
    ) -> None:
        self.fid = robot.frame_id(frame)
        ia, r, b = axis_index(axis), axis_vector(zero), axis_vector(frame_axis)
        ir = int(np.abs(r).argmax())
        if ir == ia:
            raise ConfigError("planar angle: 'axis' and 'zero' must be different world axes")
        j = 3 - ia - ir
        # (r × d)·a = s_r·ε(a, r, j)·d_j for unit axes a = e_ia, r = s_r e_ir
        eps = 1.0 if (ia, ir, j) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
        self._ia, self._ir, self._j = ia, ir, j
        self._sr, self._ssin = float(r[ir]), float(r[ir]) * eps
        self._ib = int(np.abs(b).argmax())
        self._sb = float(b[self._ib])
        self.target = float(target)
        self.name = f"{robot.frame_names[self.fid]}.angle - {target:g}"

    def core_spec(self) -> Any:
        if type(self) is not FramePlanarAngle or _core is None:
            return None
        return _core.TermSpec(
            kind=_core.TermKind.planar_angle,
            frame=int(self.fid),
            target=self.target,
            ia=self._ia,
            ir=self._ir,
            j=self._j,
            ib=self._ib,
            s_r=self._sr,
            s_sin=self._ssin,
            s_b=self._sb,
        )

    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        # 3-vector algebra in Python floats: numpy's per-call cost dwarfs 3-element arithmetic
        d0, d1, d2 = (self._sb * s.frame_rotation(self.fid)[:, self._ib]).tolist()
        d = (d0, d1, d2)
        ia = self._ia
        al = d[ia]
        rho = 1.0 - al * al
        if rho <= RHO_MIN:  # (NaN, from a non-finite state, is left to the finiteness checks)
            raise SingularityError(
                f"constraint {self.name!r}: the planar angle is undefined at q = "
                f"{np.round(s.q, 6)}, the frame axis is parallel to the rotation axis "
                f"(1 − (a·d)² = {rho:.1e})"
            )
        Ja = s.frame_jacobian(self.fid)[3:]
        Jda = s.frame_jacobian_dot(self.fid)[3:]
        o0, o1, o2 = (Ja @ s.v).tolist()
        dd = (o1 * d2 - o2 * d1, o2 * d0 - o0 * d2, o0 * d1 - o1 * d0)  # ḋ = ω × d
        ald = dd[ia]
        k = 2.0 * al * ald / rho
        w = [-al * di / rho for di in d]
        w[ia] += 1.0 / rho
        wd = [(-ald * d[i] - al * dd[i]) / rho + w[i] * k for i in range(3)]
        phi = math.atan2(self._ssin * d[self._j], self._sr * d[self._ir]) - self.target
        x[0] = (phi + math.pi) % (2 * math.pi) - math.pi
        W = np.array([w, wd])
        WJ = W @ Ja
        J[0] = WJ[0]
        Jd[0] = WJ[1] + W[0] @ Jda


class UserTerm(ConstraintTerm):
    """User-defined rows: callables x(q) ∈ R^dim, J(q) ∈ R^{dim×n} and either J̇(q, v) ∈
    R^{dim×n} or J̇v(q, v) ∈ R^dim. With only J̇v, the stored J̇ is the rank-one matrix
    (J̇v) vᵀ/|v|² — exact wherever it multiplies v, which is all the controllers need.
    Check the callables with :func:`check_user_term`.
    """

    def __init__(
        self,
        dim: int,
        x: Callable[[np.ndarray], ArrayLike],
        J: Callable[[np.ndarray], ArrayLike],
        Jdot: Callable[[np.ndarray, np.ndarray], ArrayLike] | None = None,
        Jdot_v: Callable[[np.ndarray, np.ndarray], ArrayLike] | None = None,
        name: str = "user",
    ) -> None:
        if (Jdot is None) == (Jdot_v is None):
            raise ConfigError("UserTerm needs exactly one of Jdot or Jdot_v")
        self.dim, self.x_fn, self.J_fn = int(dim), x, J
        self.Jdot_fn, self.Jdot_v_fn, self.name = Jdot, Jdot_v, name

    def fill(self, s: RobotState, x: np.ndarray, J: np.ndarray, Jd: np.ndarray) -> None:
        x[:] = np.asarray(self.x_fn(s.q), float).reshape(self.dim)
        J[:] = np.asarray(self.J_fn(s.q), float).reshape(J.shape)
        if self.Jdot_fn is not None:
            Jd[:] = np.asarray(self.Jdot_fn(s.q, s.v), float).reshape(Jd.shape)
        else:
            jv = np.asarray(self.Jdot_v_fn(s.q, s.v), float).reshape(self.dim)  # type: ignore[misc]
            vv = float(s.v @ s.v)
            Jd[:] = np.outer(jv, s.v) / vv if vv > 0 else 0.0


def check_user_term(
    robot: Robot, term: ConstraintTerm, samples: int = 5, seed: int = 0, eps: float = 1e-6
) -> float:
    """Largest relative error of J and J̇v against central finite differences at random states
    (x along ``pin.integrate``, J̇v as d(J v)/dt along q̇ = v). Raise ConfigError if > 1e-4."""
    rng = np.random.default_rng(seed)
    n, m = robot.nv, term.dim
    worst = 0.0
    st = robot.model.createData()

    def rows(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = _Scratch(robot, q, v, st)
        x, J, Jd = np.zeros(m), np.zeros((m, n)), np.zeros((m, n))
        term.fill(s, x, J, Jd)  # type: ignore[arg-type]  # a RobotState-like scratch
        return x, J, Jd

    for _ in range(samples):
        q, v = robot.random_state(rng)
        _, J, Jd = rows(q, v)
        Jfd = np.zeros((m, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = eps
            xp = rows(pin.integrate(robot.model, q, e), v)[0]
            xm = rows(pin.integrate(robot.model, q, -e), v)[0]
            Jfd[:, i] = (xp - xm) / (2 * eps)
        Jv_p = rows(pin.integrate(robot.model, q, eps * v), v)[1] @ v
        Jv_m = rows(pin.integrate(robot.model, q, -eps * v), v)[1] @ v
        jdv_fd = (Jv_p - Jv_m) / (2 * eps)
        scale = 1.0 + np.abs(J).max()
        worst = max(
            worst,
            np.abs(J - Jfd).max() / scale,
            np.abs(Jd @ v - jdv_fd).max() / (1.0 + np.abs(jdv_fd).max()),
        )
    if worst > 1e-4:
        raise ConfigError(
            f"constraint term {term.name!r}: J or J̇v disagrees with finite "
            f"differences (relative error {worst:.2e})"
        )
    return worst


class _Scratch:
    """A minimal RobotState-like view at (q, v) (finite-difference checks only)."""

    def __init__(self, robot: Robot, q: np.ndarray, v: np.ndarray, data: pin.Data) -> None:
        m = robot.model
        self.model, self.data, self.q, self.v = m, data, q, v
        pin.computeJointJacobiansTimeVariation(m, data, q, v)
        pin.updateFramePlacements(m, data)

    def frame_position(self, f: int) -> np.ndarray:
        return self.data.oMf[f].translation

    def frame_rotation(self, f: int) -> np.ndarray:
        return self.data.oMf[f].rotation

    def frame_jacobian(
        self, f: int, ref: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
    ) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, f, ref)

    def frame_jacobian_dot(
        self, f: int, ref: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
    ) -> np.ndarray:
        return pin.getFrameJacobianTimeVariation(self.model, self.data, f, ref)
