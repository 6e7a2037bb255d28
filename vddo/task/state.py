"""The constraint map and the task-state snapshot in extended coordinates (G5–G14).

With n = nv and m = n − 1 constraints (a 1-D submanifold):

- Z ∈ R^{1×n}: generalised cross product of J's rows (signed maximal minors), |Z| = 1, so
  J Zᵀ = 0 and Z is smooth while J has full rank (|z|² = det(J Jᵀ) by Cauchy–Binet).
  Ż from J̇Zᵀ + JŻᵀ = 0 and ZŻᵀ = 0: Żᵀ = −(I − ZᵀZ) J^{+M} J̇ Zᵀ (equal to −J⁺J̇Zᵀ,
  J⁺ = Jᵀ(JJᵀ)⁻¹, since [J; Z] is invertible).
- Λ_x = (J M⁻¹ Jᵀ)⁻¹ ∈ R^{m×m} [kg or kg·m²], J^{+M} = M⁻¹JᵀΛ_x ∈ R^{n×m},
  Λ_n = Z M Zᵀ (scalar), N = Λ_n⁻¹ Z M ∈ R^{1×n}, J_N = [J; N], J_N⁻¹ = [J^{+M}, Zᵀ].
- ẋ = J v, ν = N v.
- Γ_x = Λ_x(JM⁻¹C − J̇)J^{+M}, Γ_xn = Λ_x(JM⁻¹C − J̇)Zᵀ, Γ_n = Z(CZᵀ + MŻᵀ), Γ_nx = −Γ_xnᵀ.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vddo.core import core as _core
from vddo.exceptions import (
    ConfigError,
    DivergenceError,
    NotSupportedError,
    RobotError,
    SingularityError,
)
from vddo.model import Robot, RobotState
from vddo.task.terms import ConstraintTerm


class ConstraintMap:
    """x(q) ∈ R^m stacked from constraint terms; m = n − 1 is required for the null-space
    quantities (a larger null space raises :class:`NotSupportedError`; m = n − k with k phase
    coordinates is :class:`~vddo.task.coordinates.PhaseCoordinateMap`).

    Args:
        robot: the controller's robot model.
        terms: the constraint primitives.
        cond_max: largest condition number of J accepted before :class:`SingularityError`.
    """

    null_dim = 1
    """k = n − m, the null space's dimension (a subclass with k phase coordinates sets it)."""

    def __init__(
        self, robot: Robot, terms: Sequence[ConstraintTerm], cond_max: float = 1e6
    ) -> None:
        self.robot = robot
        self.terms = list(terms)
        self.m = sum(t.dim for t in self.terms)
        n = robot.nv
        if self.m == 0:
            raise ConfigError("a constraint map needs at least one term")
        if self.m >= n:
            raise ConfigError(
                f"{self.m} constraints on a robot with n = {n} DOF leave no "
                "null space; use at most n − 1"
            )
        if self.m != n - self.null_dim:
            raise NotSupportedError(
                f"{self.m} constraints on n = {n} DOF leave a {n - self.m}-D null space; only "
                "m = n − 1 (a 1-D submanifold) is supported, or m = n − k with k phase "
                "coordinates (PhaseCoordinateMap)"
            )
        self.cond_max = float(cond_max)
        self.slices = []
        i = 0
        for t in self.terms:
            self.slices.append(slice(i, i + t.dim))
            i += t.dim
        # columns kept for each maximal minor of J (column i removed), and the minors' signs
        self.minor_cols = np.array([[c for c in range(n) if c != i] for i in range(n)])
        self.minor_sign = np.array([(-1.0) ** i for i in range(n)])

    def names(self) -> list[str]:
        return [t.name for t in self.terms]

    def state_class(self) -> type[TaskState]:
        """The snapshot class ``TaskState(cmap)`` makes for this map (a subclass for k > 1)."""
        return TaskState

    def core_spec(self) -> Any:
        """The terms' ``_core.TermSpec`` with their rows set (the compiled loop's constraint
        map), or None where a term is defined in Python."""
        if type(self) is not ConstraintMap:
            return None
        specs = [t.core_spec() for t in self.terms]
        if any(s is None for s in specs):
            return None
        for s, sl in zip(specs, self.slices, strict=True):
            s.row = sl.start
        return specs


BACKENDS = ("auto", "compiled", "numpy")


def _shape(block: str, n: int, m: int) -> tuple[int, ...]:
    return {
        "J": (m, n),
        "Jd": (m, n),
        "Lambda_x": (m, m),
        "J_pinv_M": (n, m),
        "Z": (n,),
        "Zd": (n,),
        "N": (n,),
    }.get(block, (m,))


# output blocks of the workspace, in the compiled core's order (TaskKernel in
# vddo/core/task_kernel.hpp)
_BLOCKS = (
    "x",
    "xd",
    "J",
    "Jd",
    "Z",
    "Zd",
    "Lambda_x",
    "J_pinv_M",
    "N",
    "Gamma_xn",
)


class TaskState:
    """All task-layer quantities at one state, computed once per control tick.

    ``update(q, v)`` refreshes the robot snapshot (M, C, g, frames, J̇) and then x, ẋ, J, J̇, Z,
    Ż, Λ_x, J^{+M}, Λ_n, N, ν, Γ_xn, Γ_n (see the module docstring); M⁻¹ and Γ_x, which no
    controller uses, are formed when read.

    One contract on both backends: the arrays are *read-only views* into storage the task state
    owns, valid until the next ``update``, which overwrites them in place (a kept ``ts.N``
    shows the new N); copy what must outlive a tick. Λ_n, ν and Γ_n are floats.

    Args:
        cmap: the constraint map.
        robot_state: share an existing :class:`RobotState` (default: a new one).
        backend: ``"compiled"`` (``TaskKernel`` of the compiled core, ``vddo/core/task_kernel.hpp``:
            Pinocchio's pass, the built-in constraint rows and every null-space quantity in one
            C++ call, on the RobotState's own Pinocchio data), ``"numpy"`` (the reference
            implementation below, its Python twin) or ``"auto"`` (compiled where built).
            Both agree to round-off (tested).

    Raises:
        SingularityError: cond(J) > ``cond_max`` (rank loss).
    """

    QUANTITIES = (*_BLOCKS, "Minv", "Gamma_x", "Lambda_n", "nu", "Gamma_n")
    """Names of everything an update computes (arrays, then the three floats)."""

    # declared for the type checker: the read-only views _publish sets, and the floats
    x: np.ndarray
    xd: np.ndarray
    J: np.ndarray
    Jd: np.ndarray
    Z: np.ndarray
    Zd: np.ndarray
    Lambda_x: np.ndarray
    J_pinv_M: np.ndarray
    N: np.ndarray
    Gamma_xn: np.ndarray
    Lambda_n: float
    nu: float
    Gamma_n: float

    def __new__(cls, cmap: ConstraintMap | None = None, *args: Any, **kwargs: Any) -> TaskState:
        # TaskState(cmap) is the snapshot its map calls for, as pathlib.Path picks its flavour:
        # a map of k phase coordinates has the k-D one (vddo/task/coordinates.py)
        sub = cmap.state_class() if cls is TaskState and cmap is not None else cls
        return object.__new__(sub)

    def __init__(
        self, cmap: ConstraintMap, robot_state: RobotState | None = None, backend: str = "auto"
    ) -> None:
        self.cmap = cmap
        self.robot = cmap.robot
        self.rs = robot_state or RobotState(self.robot)
        n, m = self.robot.nv, cmap.m
        self.n, self.m = n, m
        if backend not in BACKENDS:
            raise ConfigError(f"unknown task-state backend {backend!r}; choices: {BACKENDS}")
        fits = _core is not None and self.rs._views
        if backend == "compiled" and not fits:
            from vddo.core import unavailable

            why = unavailable or "needs Pinocchio data whose M, C, g eigenpy shows as views"
            raise NotSupportedError(f"backend='compiled': {why}; use backend='numpy'")
        self.backend = "compiled" if backend != "numpy" and fits else "numpy"
        if self.backend == "compiled":
            self._setup_kernel()
        else:
            self._w = {b: np.zeros(_shape(b, n, m)) for b in _BLOCKS}
            self._publish()
        self.Lambda_n = self.nu = self.Gamma_n = float("nan")

    def _publish(self) -> None:
        """The public arrays: read-only views of the writable storage in ``self._w``."""
        for b, arr in self._w.items():
            view = arr.view()
            view.flags.writeable = False
            setattr(self, b, view)

    def _setup_kernel(self) -> None:
        n, m, cm = self.n, self.m, self.cmap
        sizes = [int(np.prod(_shape(b, n, m))) for b in _BLOCKS]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self._ws = np.zeros(offsets[-1])
        self._w = {
            b: self._ws[o : o + k].reshape(_shape(b, n, m))
            for b, o, k in zip(_BLOCKS, offsets, sizes, strict=False)
        }
        self._publish()
        specs, self._python_terms = [], []
        for t, sl in zip(cm.terms, cm.slices, strict=True):
            spec = t.core_spec()
            if spec is None:
                self._python_terms.append((t, sl))
                continue
            spec.row = sl.start
            specs.append(spec)
        rs = self.rs
        self._kernel = _core.TaskKernel(
            rs.model, rs.data, specs, cm.cond_max, self._ws, offsets[:-1].tolist()
        )

    def update(self, q: np.ndarray, v: np.ndarray) -> TaskState:
        w = self._w
        x, J, Jd = w["x"], w["J"], w["Jd"]
        if self.backend == "compiled":  # Pinocchio's pass in C++, on rs's own data
            rs = self.rs.adopt(q, v)
            if self._python_terms:  # their rows need Pinocchio's pass first
                self._kernel.robot_update(rs.q, rs.v)
                for t, sl in self._python_terms:
                    t.fill(rs, x[sl], J[sl], Jd[sl])
        else:
            rs = self.rs.update(q, v, with_dJ=True)
        if self.backend == "numpy":
            for t, sl in zip(self.cmap.terms, self.cmap.slices, strict=True):
                t.fill(rs, x[sl], J[sl], Jd[sl])
            self._null_space(pin.computeMinverse(self.robot.model, rs.data, rs.q))
            return self
        status, self.Lambda_n, self.nu, self.Gamma_n = self._kernel.update(
            rs.q, rs.v, not self._python_terms
        )
        st = _core.SnapshotStatus
        if status != st.ok:
            if status == st.angle_undefined:  # the Python rows raise the precise error
                for t, sl in zip(self.cmap.terms, self.cmap.slices, strict=True):
                    t.fill(rs, x[sl], J[sl], Jd[sl])
                raise SingularityError(f"a planar angle is undefined at q = {rs.q}")
            if status == st.mass_not_positive:
                raise RobotError(f"mass matrix not positive definite at q = {np.round(rs.q, 6)}")
            self._check_rank(certain=status == st.rank_deficient)
        return self

    def _check_rank(self, certain: bool = False) -> None:
        """Raise SingularityError if cond(J) > cond_max (an SVD; only called when the cheap
        bound cond(J)² ≤ ‖J‖_F²·trace((JJᵀ)⁻¹) failed, or ``certain`` the rank is lost)."""
        cm, J = self.cmap, self.J
        if not np.isfinite(J).all():  # before the SVD, which would fail to converge
            what = "state" if not np.isfinite(self.rs.q).all() else "constraint Jacobian"
            raise DivergenceError(
                f"{what} is not finite at q = {self.rs.q} (constraints {cm.names()})"
            )
        sv = np.linalg.svd(J, compute_uv=False)
        cond = sv[0] / max(sv[-1], 1e-300)
        where = f"at q = {np.round(self.rs.q, 6)}"
        if not sv[-1] > sv[0] / cm.cond_max:
            raise SingularityError(
                f"constraint Jacobian lost rank {where}: cond(J) = {cond:.3g} > "
                f"{cm.cond_max:g} (singular configuration for constraints {cm.names()})",
                q=self.rs.q.copy(),
                cond=float(cond),
                cond_max=cm.cond_max,
            )
        if certain:  # the factorisation failed although the SVD accepts J: say so
            raise SingularityError(
                f"constraint Jacobian numerically rank-deficient {where}: det(J Jᵀ) or "
                f"J M⁻¹ Jᵀ not positive (cond(J) = {cond:.3g}; constraints {cm.names()})",
                q=self.rs.q.copy(),
                cond=float(cond),
                cond_max=cm.cond_max,
            )

    def _null_space(self, Minv: np.ndarray) -> None:
        w = self._w
        rs, J, Jd = self.rs, w["J"], w["Jd"]
        M, C, v = rs.M, rs.C, rs.v
        cm = self.cmap
        # signed maximal minors: z_i = (−1)^i det(J without column i)
        z = cm.minor_sign * np.linalg.det(J[:, cm.minor_cols].transpose(1, 0, 2))
        z2 = float(z @ z)  # = det(J Jᵀ) = Π σᵢ² (Cauchy–Binet)
        # cond(J)² = cond(JJᵀ) ≤ ‖J‖_F²·trace((JJᵀ)⁻¹), at most m² above the truth; only when
        # this cheap bound is too large is the exact condition number needed (an SVD), so the
        # fast path decides nothing the SVD would not.
        if not z2 > 0:
            self._check_rank(certain=True)
        try:
            bound = float(np.einsum("ij,ij->", J, J)) * np.trace(np.linalg.inv(J @ J.T))
        except np.linalg.LinAlgError:
            bound = np.inf
        if not bound <= cm.cond_max**2:
            self._check_rank(certain=not bound < np.inf)
        Z = w["Z"]
        np.divide(z, np.sqrt(z2), out=Z)
        JMinv = J @ Minv  # (M⁻¹Jᵀ)ᵀ, M⁻¹ symmetric
        Lx = np.linalg.inv(JMinv @ J.T)
        Lx = w["Lambda_x"][...] = 0.5 * (Lx + Lx.T)
        Jp = w["J_pinv_M"]
        Jp[...] = JMinv.T @ Lx
        # Żᵀ solves J Żᵀ = −J̇ Zᵀ, Z Żᵀ = 0: a particular solution minus its part along Z
        y = Jp @ (Jd @ Z)
        w["Zd"][...] = Z * float(Z @ y) - y
        MZ = M @ Z
        self.Lambda_n = float(Z @ MZ)
        N = w["N"]
        np.divide(MZ, self.Lambda_n, out=N)
        w["xd"][...] = J @ v
        self.nu = float(N @ v)
        A = JMinv @ C - Jd  # JM⁻¹C − J̇
        w["Gamma_xn"][...] = Lx @ (A @ Z)  # ∈ R^m (one column)
        self.Gamma_n = float(Z @ (C @ Z + M @ w["Zd"]))

    # ------------------------------------------------------------ derived views
    @property
    def Minv(self) -> np.ndarray:
        """M⁻¹ ∈ R^{n×n} [1/(kg·m²)] (a new array; formed on access)."""
        Mi = np.linalg.inv(self.rs.M)
        return 0.5 * (Mi + Mi.T)

    @property
    def Gamma_x(self) -> np.ndarray:
        """Γ_x = Λ_x(JM⁻¹C − J̇)J^{+M} ∈ R^{m×m} (a new array; formed on access)."""
        return self.Lambda_x @ ((self.J @ self.Minv @ self.rs.C - self.Jd) @ self.J_pinv_M)

    @property
    def Gamma_nx(self) -> np.ndarray:
        """Γ_nx = −Γ_xnᵀ ∈ R^{1×m}."""
        return -self.Gamma_xn

    @property
    def J_N(self) -> np.ndarray:
        return np.vstack([self.J, self.N])

    @property
    def J_N_inv(self) -> np.ndarray:
        return np.column_stack([self.J_pinv_M, self.Z])

    @property
    def g(self) -> np.ndarray:
        return self.rs.g

    @property
    def q(self) -> np.ndarray:
        """The configuration of this snapshot (nq)."""
        return self.rs.q

    @property
    def v(self) -> np.ndarray:
        """The joint velocity of this snapshot (nv)."""
        return self.rs.v

    def extended_accelerations(self, tau: np.ndarray) -> tuple[np.ndarray, float]:
        """(ẍ, ν̇) from G13–G14 under joint torque τ (for checks against ``pin.aba``)."""
        g = self.rs.g
        tau_x = self.J_pinv_M.T @ tau
        tau_n = float(self.Z @ tau)
        xdd = np.linalg.solve(
            self.Lambda_x,
            -self.Gamma_x @ self.xd - self.Gamma_xn * self.nu - self.J_pinv_M.T @ g + tau_x,
        )
        nud = (
            float(self.Gamma_xn @ self.xd) - self.Gamma_n * self.nu - float(self.Z @ g) + tau_n
        ) / self.Lambda_n
        return xdd, nud
