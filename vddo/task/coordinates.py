"""k phase coordinates on a k-dimensional constraint submanifold: the null-space base they
define and the task state in extended coordinates (derivation: docs/phase_coordinates.md).

With n = nv, m = n − k constraint rows x(q) (J ∈ R^{m×n}) and k one-row phase coordinates
s(q) ∈ R^k (S = ∂s/∂q ∈ R^{k×n}, Ṡ its time derivative), the square A = [J; S] ∈ R^{n×n} is
invertible wherever the coordinates parametrise the submanifold, and

- Zᵀ = A⁻¹ [0; I_k] ∈ R^{n×k}: J Zᵀ = 0 and S Zᵀ = I_k, so rank Z = k and ν = ṡ on the
  submanifold. Zᵀ does not depend on how the null space of J is spanned (B(SB)⁻¹ for any
  base B of it) and is smooth wherever A is invertible.
- Żᵀ = −A⁻¹ [J̇; Ṡ] Zᵀ (the time derivative of A Zᵀ = [0; I] is zero); so S Żᵀ = −Ṡ Zᵀ and
  Σ = S Zᵀ = I_k has Σ̇ = 0.
- Λ_x = (J M⁻¹ Jᵀ)⁻¹ ∈ R^{m×m}, J^{+M} = M⁻¹JᵀΛ_x ∈ R^{n×m}, Λ_n = Z M Zᵀ ∈ R^{k×k},
  N = Λ_n⁻¹ Z M ∈ R^{k×n}, ẋ = J v, ν = N v ∈ R^k.
- Γ_xn = Λ_x(JM⁻¹C − J̇)Zᵀ ∈ R^{m×k}, Γ_n = Z(CZᵀ + MŻᵀ) ∈ R^{k×k}, Γ_nx = −Γ_xnᵀ.

The null-space row of the equations of motion is Λ_n ν̇ + Γ_nx ẋ + Γ_n ν + Z g = Z τ (G14 with
k rows), and τ = Jᵀτ_x + Nᵀτ_n gives Z τ = τ_n (G11).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vddo.core import core as _core
from vddo.exceptions import ConfigError, NotSupportedError
from vddo.model import Robot, RobotState
from vddo.task.state import BACKENDS, ConstraintMap, TaskState
from vddo.task.terms import ConstraintTerm


class PhaseCoordinateMap(ConstraintMap):
    """x(q) ∈ R^m with m = n − k constraint rows, and k one-row phase coordinates s(q) ∈ R^k that
    parametrise the k-D submanifold x = 0 (each coordinate's target is ignored: s is its value).

    ``TaskState(cmap)`` of this map is a :class:`PhaseCoordinateState`. The compiled closed loop
    takes it (``core_spec``: ``CoordinateState`` in ``vddo/core/coordinate_state.hpp``, this
    module's twin); the TaskState backend of the core (``TaskKernel``) is 1-D only.

    Args:
        robot: the controller's robot model.
        terms: the constraint primitives (m = n − k rows).
        coordinates: the k phase coordinates, one-row terms.
        cond_max: largest condition number of J, and of [J; S], accepted.

    Raises:
        ConfigError: no coordinate, a coordinate with more than one row, one given twice, or
            m ≠ n − k.
    """

    def __init__(
        self,
        robot: Robot,
        terms: Sequence[ConstraintTerm],
        coordinates: Sequence[ConstraintTerm],
        cond_max: float = 1e6,
    ) -> None:
        self.coordinates = list(coordinates)
        k, n = len(self.coordinates), robot.nv
        if k == 0:
            raise ConfigError("a phase-coordinate map needs at least one phase coordinate")
        for c in self.coordinates:
            if c.dim != 1:
                raise ConfigError(
                    f"phase coordinate {c.name!r} has {c.dim} rows; a phase coordinate is one row"
                )
        names = [c.name for c in self.coordinates]
        # a coordinate's target is unused: its name without it
        twice = sorted({x.removesuffix(" - 0") for x in names if names.count(x) > 1})
        if twice:  # [J; S] would be singular everywhere: say what is wrong, not where
            raise ConfigError(
                f"phase coordinate {twice[0]!r} is given more than once: each of the k "
                "coordinates must be another quantity",
                value=twice[0],
            )
        m = sum(t.dim for t in terms)
        if m != n - k:
            raise ConfigError(
                f"{k} phase coordinates on n = {n} DOF need m = n − k = {n - k} constraint "
                f"rows, got {m}",
                value=m,
            )
        self.null_dim = k
        super().__init__(robot, terms, cond_max)

    def state_class(self) -> type[TaskState]:
        return PhaseCoordinateState

    def coordinate_names(self) -> list[str]:
        return [c.name for c in self.coordinates]

    def core_spec(self) -> Any:
        """``_core.PhaseCoordinateMapSpec``: the constraint terms' specs with their rows set and
        the coordinates' (row 0 each); None for a subclass or a term defined in Python."""
        if type(self) is not PhaseCoordinateMap or _core is None:
            return None
        terms = [t.core_spec() for t in self.terms]
        coords = [c.core_spec() for c in self.coordinates]
        if any(s is None for s in terms + coords):
            return None
        for spec, sl in zip(terms, self.slices, strict=True):
            spec.row = sl.start
        for spec in coords:
            spec.row = 0
        return _core.PhaseCoordinateMapSpec(terms=terms, coordinates=coords)


class PhaseCoordinateState(TaskState):
    """The task state of a :class:`PhaseCoordinateMap` (see the module docstring for the
    quantities and their shapes), NumPy only. Besides TaskState's names it holds the phase
    coordinates s ∈ R^k (``s``), ṡ = S v (``s_dot``), S and Ṡ ∈ R^{k×n}, and
    ``coordinates_ok``: False where cond([J; S]) > ``cond_max`` (the coordinates do not
    parametrise the submanifold there). Then every null-space quantity is NaN and the
    constraint-space ones (x, J, Λ_x, J^{+M}) stay valid; the phase-coordinate law refuses the
    tick (:class:`~vddo.exceptions.IncomputableError`).

    Arrays are read-only views valid until the next ``update``, as for :class:`TaskState`.

    Raises:
        SingularityError: cond(J) > ``cond_max`` (rank loss of the constraints).
    """

    cmap: PhaseCoordinateMap
    # k-D counterparts of TaskState's floats
    Lambda_n: np.ndarray  # type: ignore[assignment]
    nu: np.ndarray  # type: ignore[assignment]
    Gamma_n: np.ndarray  # type: ignore[assignment]
    s: np.ndarray
    s_dot: np.ndarray
    S: np.ndarray
    Sd: np.ndarray

    def __init__(
        self,
        cmap: ConstraintMap,
        robot_state: RobotState | None = None,
        backend: str = "auto",
    ) -> None:
        if not isinstance(cmap, PhaseCoordinateMap):
            raise ConfigError("a PhaseCoordinateState needs a PhaseCoordinateMap")
        if backend not in BACKENDS:
            raise ConfigError(f"unknown task-state backend {backend!r}; choices: {BACKENDS}")
        if backend == "compiled":
            raise NotSupportedError(
                "backend='compiled': the compiled task kernel (TaskState's backend) has a 1-D "
                "null space; k phase coordinates use backend='numpy' (the compiled closed loop "
                "has its own k-D state)"
            )
        self.cmap, self.robot = cmap, cmap.robot
        self.rs = robot_state or RobotState(self.robot)
        n, m, k = self.robot.nv, cmap.m, cmap.null_dim
        self.n, self.m, self.k = n, m, k
        self.backend = "numpy"
        shapes = {
            "x": (m,),
            "xd": (m,),
            "J": (m, n),
            "Jd": (m, n),
            "Z": (k, n),
            "Zd": (k, n),
            "Lambda_x": (m, m),
            "J_pinv_M": (n, m),
            "N": (k, n),
            "Gamma_xn": (m, k),
            "Lambda_n": (k, k),
            "nu": (k,),
            "Gamma_n": (k, k),
            "s": (k,),
            "s_dot": (k,),
            "S": (k, n),
            "Sd": (k, n),
        }
        self._w = {b: np.full(shape, np.nan) for b, shape in shapes.items()}
        self._publish()
        self.coordinates_ok = False
        self.coordinate_cond = float("nan")

    def update(self, q: np.ndarray, v: np.ndarray) -> PhaseCoordinateState:
        w, cm = self._w, self.cmap
        rs = self.rs.update(q, v, with_dJ=True)
        for t, sl in zip(cm.terms, cm.slices, strict=True):
            t.fill(rs, w["x"][sl], w["J"][sl], w["Jd"][sl])
        for i, c in enumerate(cm.coordinates):
            c.fill(rs, w["s"][i : i + 1], w["S"][i : i + 1], w["Sd"][i : i + 1])
        w["s_dot"][...] = w["S"] @ rs.v
        self._null_space(pin.computeMinverse(self.robot.model, rs.data, rs.q))
        return self

    def _null_space(self, Minv: np.ndarray) -> None:
        w, cm = self._w, self.cmap
        rs, J, Jd = self.rs, w["J"], w["Jd"]
        M, C, v = rs.M, rs.C, rs.v
        try:  # the cheap bound cond(J)² ≤ ‖J‖_F²·trace((JJᵀ)⁻¹) first, as TaskState does
            bound = float(np.einsum("ij,ij->", J, J)) * np.trace(np.linalg.inv(J @ J.T))
        except np.linalg.LinAlgError:
            bound = np.inf
        if not bound <= cm.cond_max**2:
            self._check_rank(certain=not bound < np.inf)
        JMinv = J @ Minv
        Lx = np.linalg.inv(JMinv @ J.T)
        Lx = w["Lambda_x"][...] = 0.5 * (Lx + Lx.T)
        w["J_pinv_M"][...] = JMinv.T @ Lx
        w["xd"][...] = J @ v
        A = np.vstack([J, w["S"]])
        # cond(A) ≤ ‖A‖_F‖A⁻¹‖_F (at most n above the truth); the SVD only past that bound
        try:
            Ai = np.linalg.inv(A)
            bound = float(np.sqrt(np.einsum("ij,ij->", A, A) * np.einsum("ij,ij->", Ai, Ai)))
        except np.linalg.LinAlgError:
            Ai, bound = None, np.inf
        self.coordinate_cond = bound
        if not bound <= cm.cond_max:
            sv = np.linalg.svd(A, compute_uv=False)
            self.coordinate_cond = float(sv[0] / max(sv[-1], 1e-300))
        self.coordinates_ok = Ai is not None and self.coordinate_cond <= cm.cond_max
        if not self.coordinates_ok:  # Z is undefined here: NaN, and the law refuses the tick
            for b in ("Z", "Zd", "N", "Gamma_xn", "Lambda_n", "nu", "Gamma_n"):
                w[b][...] = np.nan
            return
        assert Ai is not None
        Zt = Ai[:, self.m :]  # A⁻¹[0; I_k], (n, k)
        Zdt = -Ai @ (np.vstack([Jd, w["Sd"]]) @ Zt)
        w["Z"][...] = Zt.T
        w["Zd"][...] = Zdt.T
        MZt = M @ Zt
        Ln = Zt.T @ MZt
        Ln = w["Lambda_n"][...] = 0.5 * (Ln + Ln.T)
        w["N"][...] = np.linalg.solve(Ln, MZt.T)  # Λ_n⁻¹ Z M
        w["nu"][...] = w["N"] @ v
        w["Gamma_xn"][...] = Lx @ ((JMinv @ C - Jd) @ Zt)
        w["Gamma_n"][...] = Zt.T @ (C @ Zt + M @ Zdt)

    # ------------------------------------------------------------ derived views (k-D shapes)
    @property
    def Gamma_nx(self) -> np.ndarray:
        """Γ_nx = −Γ_xnᵀ ∈ R^{k×m}."""
        return -self.Gamma_xn.T

    @property
    def J_N_inv(self) -> np.ndarray:
        """J_N⁻¹ = [J^{+M}, Zᵀ] ∈ R^{n×n}."""
        return np.column_stack([self.J_pinv_M, self.Z.T])

    def extended_accelerations(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[override]
        """(ẍ ∈ R^m, ν̇ ∈ R^k) from G13–G14 under joint torque τ (for checks against
        ``pin.aba``)."""
        g = self.rs.g
        tau_x = self.J_pinv_M.T @ tau
        xdd = np.linalg.solve(
            self.Lambda_x,
            -self.Gamma_x @ self.xd - self.Gamma_xn @ self.nu - self.J_pinv_M.T @ g + tau_x,
        )
        nud = np.linalg.solve(
            self.Lambda_n,
            self.Gamma_xn.T @ self.xd - self.Gamma_n @ self.nu - self.Z @ g + self.Z @ tau,
        )
        return xdd, nud
