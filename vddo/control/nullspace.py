"""Null-space laws: the scalar τ_n from a task state.

- :class:`EnergyLaw` — τ_n = Z g − d_n H̃ ν − Z ∂U/∂qᵀ [− Γ_xnᵀ ẋ] (G24, with G29's coupling),
  H = ½Λ_nν² + U(q), H̃ = H − H_d; on the submanifold Ḣ = −d_n H̃ ν².
- :class:`PhaseNullSpaceLaw` — a VDDO-family law on a phase coordinate s(q) restricted to the
  submanifold: τ_n = Λ_n ν̇_des − Γ_xnᵀẋ + Γ_n ν + Z g with σν̇_des + σ̇ν = u, σ = ∂s/∂q·Zᵀ.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from vddo.control import logs
from vddo.control.gains import positive
from vddo.control.potentials import Potential
from vddo.core import core as _core
from vddo.exceptions import ConfigError, IncomputableError
from vddo.model import Robot
from vddo.phase.laws import PhaseLaw
from vddo.task.state import TaskState
from vddo.task.terms import ConstraintTerm


class NullSpaceLaw(ABC):
    """Produces the scalar τ_n from a task state (τ_n ∈ R^k for k phase coordinates:
    :class:`~vddo.control.coordinates.PhaseCoordinatesLaw`)."""

    has_memory = False

    @abstractmethod
    def tau_n(self, ts: TaskState) -> float: ...

    def log(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        """The law's own quantities at its last :meth:`tau_n` (its output and what it used)."""
        return {}

    def measure(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        """The state quantities the law logs (H, ξ, …), evaluated at ``ts``: the controller
        calls it at the measured state when the law itself was evaluated at a predicted one."""
        return {}

    def reset(self) -> None:  # noqa: B027
        pass

    def commit(self) -> None:  # noqa: B027
        pass

    def core_spec(self) -> Any:
        """The law as the compiled core takes it, or None (defined in Python)."""
        return None


class EnergyLaw(NullSpaceLaw):
    """G24 (+ G29's −Γ_xnᵀẋ when ``coupling``)."""

    def __init__(self, potential: Potential, d_n: float, H_d: float, coupling: bool = True) -> None:
        self.potential = potential
        self.d_n = positive("d_n", d_n)
        self.H_d = positive("H_d", H_d)
        self.coupling = coupling

    def energy(self, ts: TaskState) -> tuple[float, np.ndarray]:
        U, dU = self.potential.value_grad(ts)
        return 0.5 * ts.Lambda_n * ts.nu**2 + U, dU

    def tau_n(self, ts: TaskState) -> float:
        H, dU = self.energy(ts)
        self._H = H
        tau = float(ts.Z @ ts.g) - self.d_n * (H - self.H_d) * ts.nu - float(ts.Z @ dU)
        if self.coupling:
            tau -= float(ts.Gamma_xn @ ts.xd)
        return tau

    def log(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        return {logs.H: self._H, logs.H_TILDE: self._H - self.H_d}

    def measure(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        H = self.energy(ts)[0]
        return {logs.H: H, logs.H_TILDE: H - self.H_d}

    def core_spec(self) -> Any:
        pot = self.potential.core_spec()
        if type(self) is not EnergyLaw or pot is None:
            return None
        return _core.EnergyLawSpec(
            potential=pot, d_n=self.d_n, H_d=self.H_d, coupling=bool(self.coupling)
        )


class PhaseNullSpaceLaw(NullSpaceLaw):
    """A VDDO-family law on s(q) restricted to the submanifold (one-row term, its target is the
    orbit's reference; θ = s, ω = ṡ = ∂s/∂q·v).

    ν̇_des = (u − σ̇ν)/σ, σ = S Zᵀ, σ̇ = Ṡ Zᵀ + S Żᵀ; |σ| < ``sigma_min`` is incomputable.
    """

    u_prev: float | None  # u_{k−1} [rad/s²] of a law with memory (set by reset and commit)
    _u: float | None
    _log: dict[str, float | np.ndarray]

    def __init__(
        self, robot: Robot, coordinate: ConstraintTerm, law: PhaseLaw, sigma_min: float = 1e-6
    ) -> None:
        if coordinate.dim != 1:
            raise ConfigError("a phase coordinate needs a one-row term")
        self.coord, self.law = coordinate, law
        self.has_memory = law.has_memory
        self.sigma_min = float(sigma_min)
        n = robot.nv
        self._x, self._S, self._Sd = np.zeros(1), np.zeros((1, n)), np.zeros((1, n))
        self.reset()

    def reset(self) -> None:
        self.u_prev = self.law.initial_input() if self.law.has_memory else None
        self._u = None
        nan = float("nan")
        self._log = {logs.S: nan, logs.S_DOT: nan, logs.U: nan, logs.SIGMA: nan, logs.XI: nan}

    def commit(self) -> None:
        if self.law.has_memory and self._u is not None:
            self.u_prev = self._u

    def phase(self, ts: TaskState) -> tuple[float, float]:
        self.coord.fill(ts.rs, self._x, self._S, self._Sd)
        return float(self._x[0]), float(self._S[0] @ ts.v)

    def tau_n(self, ts: TaskState) -> float:
        theta, omega = self.phase(ts)
        S, Sd = self._S[0], self._Sd[0]
        sigma = float(S @ ts.Z)
        if abs(sigma) < self.sigma_min:
            raise IncomputableError(
                f"phase coordinate {self.coord.name!r} does not move along "
                f"the submanifold here (σ = {sigma:.2e})"
            )
        u = self.law.u(theta, omega, self.u_prev)
        self._u = u
        sigma_dot = float(Sd @ ts.Z + S @ ts.Zd)
        nud = (u - sigma_dot * ts.nu) / sigma
        self._log = {
            logs.S: theta,
            logs.S_DOT: omega,
            logs.U: u,
            logs.SIGMA: sigma,
            logs.XI: float(self.law.orbit.xi(theta, omega)),
        }
        return (
            ts.Lambda_n * nud - float(ts.Gamma_xn @ ts.xd) + ts.Gamma_n * ts.nu + float(ts.Z @ ts.g)
        )

    def log(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        return self._log

    def measure(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        theta, omega = self.phase(ts)
        return {
            logs.S: theta,
            logs.S_DOT: omega,
            logs.SIGMA: float(self._S[0] @ ts.Z),
            logs.XI: float(self.law.orbit.xi(theta, omega)),
        }

    def core_spec(self) -> Any:
        coord, law = self.coord.core_spec(), self.law.core_spec()
        if type(self) is not PhaseNullSpaceLaw or coord is None or law is None:
            return None
        return _core.PhaseNullSpaceSpec(coordinate=coord, law=law, sigma_min=self.sigma_min)
