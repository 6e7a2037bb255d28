"""Constraint-space and null-space laws, and their composition τ = Jᵀτ_x + Nᵀτ_n (G11).

- :class:`ConstraintPD` — τ_x = Γ_xn ν + J^{+M,T} g − D_x ẋ − K_x x (G20); along the continuous
  closed loop V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x has V̇_x = −ẋᵀD_xẋ.
- :class:`EnergyLaw` — τ_n = Z g − d_n H̃ ν − Z ∂U/∂qᵀ [− Γ_xnᵀ ẋ] (G24, with G29's coupling),
  H = ½Λ_nν² + U(q), H̃ = H − H_d; on the submanifold Ḣ = −d_n H̃ ν².
- :class:`PhaseNullSpaceLaw` — a VDDO-family law on a phase coordinate s(q) restricted to the
  submanifold: τ_n = Λ_n ν̇_des − Γ_xnᵀẋ + Γ_n ν + Z g with σν̇_des + σ̇ν = u, σ = ∂s/∂q·Zᵀ.
- :class:`TaskController` — the composition, with optional additive terms (friction
  compensation) and the optional mid-interval state prediction for sampled use.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from vddo.controllers.base import Controller, ensure_finite
from vddo.controllers.vddo import PhaseLaw
from vddo.exceptions import ConfigError, IncomputableError
from vddo.model import Robot
from vddo.sim import Plant, integrator, rk4_step
from vddo.task.state import ConstraintMap, TaskState
from vddo.task.terms import ConstraintTerm


def _spd(name: str, K, m: int) -> np.ndarray:
    K = np.asarray(K, float)
    K = K * np.eye(m) if K.ndim == 0 else (np.diag(K) if K.ndim == 1 else K)
    if K.shape != (m, m):
        raise ConfigError(
            f"{name} must be a scalar, {m} diagonal entries or {m}×{m}; got shape {K.shape}"
        )
    if not np.allclose(K, K.T) or not np.all(np.isfinite(K)):
        raise ConfigError(f"{name} must be symmetric and finite, got {K.tolist()}")
    if np.linalg.eigvalsh(K).min() <= 0:
        raise ConfigError(
            f"{name} must be positive definite; eigenvalues "
            f"{np.linalg.eigvalsh(K).round(6).tolist()}"
        )
    return K


def _positive(name: str, x) -> float:
    if not (isinstance(x, int | float) and np.isfinite(x) and x > 0):
        raise ConfigError(f"{name} must be a positive number, got {x!r}")
    return float(x)


# ---------------------------------------------------------------------- constraint space
class ConstraintSpaceLaw(ABC):
    """Produces τ_x ∈ R^m from a task state."""

    @abstractmethod
    def tau_x(self, ts: TaskState) -> np.ndarray: ...

    def log(self, ts: TaskState) -> dict:
        return {}


class ConstraintPD(ConstraintSpaceLaw):
    """G20 with K_x, D_x ≻ 0 (scalars mean multiples of I)."""

    def __init__(self, m: int, K_x, D_x):
        self.K_x = _spd("K_x", K_x, m)
        self.D_x = _spd("D_x", D_x, m)

    def tau_x(self, ts):
        return ts.Gamma_xn * ts.nu + ts.J_pinv_M.T @ ts.g - self.D_x @ ts.xd - self.K_x @ ts.x

    def V_x(self, ts) -> float:
        return 0.5 * float(ts.xd @ ts.Lambda_x @ ts.xd) + 0.5 * float(ts.x @ self.K_x @ ts.x)

    def log(self, ts):
        return {"V_x": self.V_x(ts)}


# ---------------------------------------------------------------------- potentials
class Potential(ABC):
    """U(q) [J] and its gradient ∂U/∂q ∈ R^n (tangent space) at a task state."""

    @abstractmethod
    def value_grad(self, ts: TaskState) -> tuple[float, np.ndarray]: ...


class JointPotential(Potential):
    """U = ½k_n|q ⊖ q_d|² (G33)."""

    def __init__(self, robot: Robot, k_n: float, q_d=None):
        self.model = robot.model
        self.k_n = _positive("k_n", k_n)
        self.q_d = robot.check_q(pin.neutral(robot.model) if q_d is None else q_d, "q_d")

    def value_grad(self, ts):
        dq = pin.difference(self.model, self.q_d, ts.rs.q)
        return 0.5 * self.k_n * float(dq @ dq), self.k_n * dq


class TaskCoordinatePotential(Potential):
    """U = ½k_n(x_i(q) − x_di)² (G35) of a one-row constraint term (its target is x_di)."""

    def __init__(self, robot: Robot, k_n: float, term: ConstraintTerm):
        if term.dim != 1:
            raise ConfigError("a task-coordinate potential needs a one-row term")
        self.k_n = _positive("k_n", k_n)
        self.term = term
        n = robot.nv
        self._x, self._J, self._Jd = np.zeros(1), np.zeros((1, n)), np.zeros((1, n))

    def value_grad(self, ts):
        self.term.fill(ts.rs, self._x, self._J, self._Jd)
        e = self._x[0]
        return 0.5 * self.k_n * e * e, self.k_n * e * self._J[0]


class UserPotential(Potential):
    """U from callables ``U(q) -> float`` and ``dU(q) -> R^n``."""

    def __init__(self, U: Callable, dU: Callable):
        self.U, self.dU = U, dU

    def value_grad(self, ts):
        return float(self.U(ts.rs.q)), np.asarray(self.dU(ts.rs.q), float)


# ---------------------------------------------------------------------- null space
class NullSpaceLaw(ABC):
    """Produces the scalar τ_n from a task state."""

    has_memory = False

    @abstractmethod
    def tau_n(self, ts: TaskState) -> float: ...

    def log(self, ts: TaskState) -> dict:
        """The law's own quantities at its last :meth:`tau_n` (its output and what it used)."""
        return {}

    def measure(self, ts: TaskState) -> dict:
        """The state quantities the law logs (H, ξ, …), evaluated at ``ts``: the controller
        calls it at the measured state when the law itself was evaluated at a predicted one."""
        return {}

    def reset(self) -> None:  # noqa: B027
        pass

    def commit(self) -> None:  # noqa: B027
        pass


class EnergyLaw(NullSpaceLaw):
    """G24 (+ G29's −Γ_xnᵀẋ when ``coupling``)."""

    def __init__(self, potential: Potential, d_n: float, H_d: float, coupling: bool = True):
        self.potential = potential
        self.d_n = _positive("d_n", d_n)
        self.H_d = _positive("H_d", H_d)
        self.coupling = coupling

    def energy(self, ts) -> tuple[float, np.ndarray]:
        U, dU = self.potential.value_grad(ts)
        return 0.5 * ts.Lambda_n * ts.nu**2 + U, dU

    def tau_n(self, ts):
        H, dU = self.energy(ts)
        self._H = H
        tau = float(ts.Z @ ts.g) - self.d_n * (H - self.H_d) * ts.nu - float(ts.Z @ dU)
        if self.coupling:
            tau -= float(ts.Gamma_xn @ ts.xd)
        return tau

    def log(self, ts):
        return {"H": self._H, "H_tilde": self._H - self.H_d}

    def measure(self, ts):
        H = self.energy(ts)[0]
        return {"H": H, "H_tilde": H - self.H_d}


class PhaseNullSpaceLaw(NullSpaceLaw):
    """A VDDO-family law on s(q) restricted to the submanifold (one-row term, its target is the
    orbit's reference; θ = s, ω = ṡ = ∂s/∂q·v).

    ν̇_des = (u − σ̇ν)/σ, σ = S Zᵀ, σ̇ = Ṡ Zᵀ + S Żᵀ; |σ| < ``sigma_min`` is incomputable.
    """

    def __init__(
        self, robot: Robot, coordinate: ConstraintTerm, law: PhaseLaw, sigma_min: float = 1e-6
    ):
        if coordinate.dim != 1:
            raise ConfigError("a phase coordinate needs a one-row term")
        self.coord, self.law = coordinate, law
        self.has_memory = law.has_memory
        self.sigma_min = float(sigma_min)
        n = robot.nv
        self._x, self._S, self._Sd = np.zeros(1), np.zeros((1, n)), np.zeros((1, n))
        self.reset()

    def reset(self):
        self.u_prev = self.law.initial_input() if self.law.has_memory else None
        self._u = None
        nan = float("nan")
        self._log = {"s": nan, "s_dot": nan, "u": nan, "sigma": nan, "xi": nan}

    def commit(self):
        if self.law.has_memory and self._u is not None:
            self.u_prev = self._u

    def phase(self, ts) -> tuple[float, float]:
        self.coord.fill(ts.rs, self._x, self._S, self._Sd)
        return float(self._x[0]), float(self._S[0] @ ts.rs.v)

    def tau_n(self, ts):
        theta, omega = self.phase(ts)
        S, Sd = self._S[0], self._Sd[0]
        sigma = float(S @ ts.Z)
        if abs(sigma) < self.sigma_min:
            raise IncomputableError(
                f"phase coordinate {self.coord.name!r} does not move along "
                f"the submanifold here (σ = {sigma:.2e})"
            )
        u, ok = self.law.u(theta, omega, self.u_prev)
        if not ok:
            raise IncomputableError(
                f"{self.law.name} is incomputable at θ = {theta:.6g}, ω = {omega:.6g}"
            )
        u = float(u)
        self._u = u
        sigma_dot = float(Sd @ ts.Z + S @ ts.Zd)
        nud = (u - sigma_dot * ts.nu) / sigma
        self._log = {
            "s": theta,
            "s_dot": omega,
            "u": u,
            "sigma": sigma,
            "xi": float(self.law.orbit.xi(theta, omega)),
        }
        return (
            ts.Lambda_n * nud - float(ts.Gamma_xn @ ts.xd) + ts.Gamma_n * ts.nu + float(ts.Z @ ts.g)
        )

    def log(self, ts):
        return self._log

    def measure(self, ts):
        theta, omega = self.phase(ts)
        return {
            "s": theta,
            "s_dot": omega,
            "sigma": float(self._S[0] @ ts.Z),
            "xi": float(self.law.orbit.xi(theta, omega)),
        }


# ---------------------------------------------------------------------- composition
class TaskController(Controller):
    """τ = Jᵀτ_x + Nᵀτ_n + Σ additive(q, v): constraint- and null-space parts designed apart.

    Args:
        robot: the controller's model.
        cmap: the constraint map.
        constraint: τ_x law (e.g. :class:`ConstraintPD`).
        nullspace: τ_n law (:class:`EnergyLaw` or :class:`PhaseNullSpaceLaw`).
        additive: callables (q, v) -> τ ∈ R^n added to the torque (friction compensation).
        sampled: zero-order hold (True) or evaluated at every RK4 stage (False).
        predict_dt: if > 0 (sampled use), evaluate the law at the state predicted with the
            controller's own model ``predict_dt`` seconds ahead under the previous torque —
            half the control period puts it mid-interval.
    """

    def __init__(
        self,
        robot: Robot,
        cmap: ConstraintMap,
        constraint: ConstraintSpaceLaw,
        nullspace: NullSpaceLaw,
        additive: Sequence[Callable] = (),
        sampled: bool = True,
        predict_dt: float = 0.0,
    ):
        self.robot, self.cmap = robot, cmap
        self.ts = TaskState(cmap)
        self.constraint, self.nullspace = constraint, nullspace
        self.additive = list(additive)
        self.sampled = sampled
        if nullspace.has_memory and not sampled:
            raise ConfigError("a null-space law with memory (ZDA-VDDO) must be sampled")
        self.predict_dt = float(predict_dt)
        if self.predict_dt < 0 or (self.predict_dt > 0 and not sampled):
            raise ConfigError(
                f"predict_dt = {predict_dt!r}: the mid-interval prediction is ≥ 0 and only for a "
                "sampled controller (a continuous one already sees the state at every stage)"
            )
        # the controller's model as a frictionless, unsaturated plant, for the prediction
        self._model_plant = Plant(robot, saturate=False)
        self._integrate = integrator(robot.model)
        self._ts_measured: TaskState | None = None
        self.reset()

    def reset(self):
        self.nullspace.reset()
        self._tau_prev = None
        self._measured = None  # (q, v) of the tick when the law ran at a predicted state

    def commit(self):
        self.nullspace.commit()

    def _predict(self, q, v):
        """One RK4 step of length predict_dt of the controller's own model under the held τ."""
        tau = self._tau_prev
        return rk4_step(
            self._model_plant, 0.0, q, v, self.predict_dt, lambda *_: tau, self._integrate
        )

    def compute(self, t, q, v):
        self._measured = None
        if self.predict_dt > 0 and self._tau_prev is not None:
            self._measured = (q, v)
            q, v = self._predict(q, v)
        ts = self.ts.update(q, v)
        tau_x = self.constraint.tau_x(ts)
        tau_n = self.nullspace.tau_n(ts)
        tau = ts.J.T @ tau_x + ts.N * tau_n
        for f in self.additive:
            tau = tau + f(q, v)
        self._tau_prev = ensure_finite(tau, q, v, "task-space controller")
        return tau

    def log(self):
        """x, ẋ, ν, the constraint law's V_x and the null-space law's quantities, all at the
        *measured* state of the tick: with prediction the law ran at the predicted state, so the
        state quantities are evaluated again at the measured one (the law's output u stays)."""
        law_log = self.nullspace.log(self.ts)
        ts = self.ts
        if self._measured is not None:
            if self._ts_measured is None:
                self._ts_measured = TaskState(self.cmap)
            ts = self._ts_measured.update(*self._measured)
            law_log = {**law_log, **self.nullspace.measure(ts)}
        out = {"x": ts.x.copy(), "x_dot": ts.xd.copy(), "nu": ts.nu}
        out.update(self.constraint.log(ts))
        out.update(law_log)
        return out
