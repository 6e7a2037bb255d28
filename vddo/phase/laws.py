"""The VDDO family on a scalar phase coordinate (θ, ω) (Masuya's letter, M2–M8, M13).

With the orbit ξ(θ̄, ω̄) and gain K(θ, ω) the virtual dynamics ξ̇ = −Kξ (M2) read a·u + b = 0
with a = ξ_ω [s/rad] and b = ξ_θ ω + Kξ [1/s] (M3). The laws return the desired acceleration
u = ω̇ [rad/s²]:

- :class:`VDDO`     u = −b/a (M4). If the orbit is even in ω̄, the gain is K = K_ω(α_ω ω)² (M13)
  and ω_c = 0, the common factor ω̄ of a and b cancels analytically (M12 → M14); where the
  remaining divisor is zero the state is *incomputable* (``ok = False``).
- :class:`VDDOIR`   u = −a b/(w_u + a²) (M6), always computable.
- :class:`ZDAVDDO`  u_k = (w_F u_{k−1} − a b)/(w_F + a²) (M8, the ZDA smoother M24 on
  a·u = −b), always computable; u_{−1} = u_0.

All laws work elementwise on numpy arrays (a batch of trials) and on floats.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from vddo.core import core as _core
from vddo.exceptions import ConfigError, IncomputableError
from vddo.phase.orbits import Orbit, Phase
from vddo.phase.smoother import zda_step


@dataclass(frozen=True)
class Gain:
    """K(θ, ω) ≥ 0 [1/s]: ``"omega_squared"``: K = K_ω(α_ω ω)² (M13); ``"constant"``: K = K_ω."""

    K_omega: float
    kind: str = "omega_squared"

    def __post_init__(self) -> None:
        if self.kind not in ("omega_squared", "constant"):
            raise ConfigError(
                f"gain kind {self.kind!r} unknown; choices: 'omega_squared', 'constant'"
            )
        if not (np.isfinite(self.K_omega) and self.K_omega > 0):
            raise ConfigError(f"gain K_omega must be > 0 [1/s], got {self.K_omega!r}")

    def __call__(self, omega: Phase, alpha_omega: float) -> Phase:
        if self.kind == "constant":
            return self.K_omega + 0.0 * np.asarray(omega)
        return self.K_omega * (alpha_omega * np.asarray(omega)) ** 2


def normalised_terms(
    orbit: Orbit, gain: Gain, theta: Phase, omega: Phase
) -> tuple[Phase, Phase, Phase, Phase, Phase, Phase]:
    """(θ̄, ω̄, ξ, ∂ξ/∂θ̄, a, b) with a = ξ_ω, b = ξ_θ ω + K ξ (M3), sharing the intermediates
    the plain (M4) and cancelled (M14) forms both need."""
    n = orbit.norm
    tb, wb = n.theta_bar(theta), n.omega_bar(omega)
    xi = orbit.xi_bar(tb, wb)
    gt, gw = orbit.grad_bar(tb, wb)
    K = gain(omega, n.alpha_omega)
    return tb, wb, xi, gt, n.alpha_omega * gw, n.alpha_theta * gt * omega + K * xi


def vddo_terms(orbit: Orbit, gain: Gain, theta: Phase, omega: Phase) -> tuple[Phase, Phase, Phase]:
    """(ξ, a, b) with a = ξ_ω, b = ξ_θ ω + K ξ (M3)."""
    _, _, xi, _, a, b = normalised_terms(orbit, gain, theta, omega)
    return xi, a, b


def cancelled_from(
    orbit: Orbit, gain: Gain, tb: Phase, wb: Phase, xi: Phase, gt: Phase
) -> tuple[Phase, Phase]:
    """(Â, B̂) from θ̄, ω̄, ξ and ∂ξ/∂θ̄ (see :func:`cancelled_terms`)."""
    n = orbit.norm
    A = 2.0 * n.alpha_omega * orbit.dxi_domega_sq(tb, wb)
    B = n.alpha_theta * gt / n.alpha_omega + gain.K_omega * wb * xi
    return A, B


def cancelled_terms(orbit: Orbit, gain: Gain, theta: Phase, omega: Phase) -> tuple[Phase, Phase]:
    """(Â, B̂) with a = ω̄ Â, b = ω̄ B̂ — only for orbits even in ω̄, K = K_ω(α_ω ω)², ω_c = 0."""
    tb, wb, xi, gt, _, _ = normalised_terms(orbit, gain, theta, omega)
    return cancelled_from(orbit, gain, tb, wb, xi, gt)


def orbit_rate(orbit: Orbit) -> float:
    """Ω = α_θ/α_ω [1/s]: the angular rate of the orbit's unit circle in the normalised plane
    (θ amplitude 1/α_θ travelled at ω amplitude 1/α_ω)."""
    return orbit.norm.alpha_theta / orbit.norm.alpha_omega


def orbit_acceleration(orbit: Orbit) -> float:
    """α_θ/α_ω² [rad/s²]: the peak acceleration the orbit itself needs (ω amplitude × Ω) — the
    default ZDA-VDDO initial input u_{−1}, so that a default law never asks for much more."""
    return orbit_rate(orbit) / orbit.norm.alpha_omega


def default_K_omega(orbit: Orbit) -> float:
    """20 Ω [1/s]: the default gain, tied to the orbit's speed (the shipped examples use
    12–40 Ω)."""
    return 20.0 * orbit_rate(orbit)


class PhaseLaw(ABC):
    """A VDDO-family law: u from (θ, ω) and, for laws with memory, u_{k−1}."""

    name = "law"
    has_memory = False

    def __init__(self, orbit: Orbit, gain: Gain) -> None:
        self.orbit, self.gain = orbit, gain

    @abstractmethod
    def u_masked(
        self, theta: Phase, omega: Phase, u_prev: Phase | None = None
    ) -> tuple[Phase, np.ndarray | np.bool_]:
        """The batch form on arrays: (u [rad/s²], ok), ok False where the law is incomputable
        (u is then 0). The phase batch keeps these masks; everything else calls :meth:`u`."""

    def u(self, theta: float, omega: float, u_prev: float | None = None) -> float:
        """u [rad/s²] at (θ [rad], ω [rad/s]).

        Raises:
            IncomputableError: the law divides by zero here (fields ``law``, ``theta``,
                ``omega``)."""
        u, ok = self.u_masked(theta, omega, u_prev)
        if not bool(ok):
            raise IncomputableError(
                f"{self.name} is incomputable at θ = {float(theta):.6g}, ω = {float(omega):.6g}",
                law=self.name,
                theta=float(theta),
                omega=float(omega),
            )
        return float(u)

    def initial_input(self) -> float:
        return 0.0

    def core_spec(self) -> Any:
        """The law on its orbit as the compiled core takes it (``_core.PhaseLawSpec``; ``PhaseLaw``
        in ``vddo/core/phase_law.hpp``), or None (a law or orbit defined in Python)."""
        return None

    def _spec(
        self, cls: Any, kind: str, w: float = 0.0, u0: float = 0.0, cancelled: bool = False
    ) -> Any:
        orbit = self.orbit.core_spec()
        if type(self) is not cls or orbit is None or type(self.gain) is not Gain:
            return None
        return _core.PhaseLawSpec(
            kind=getattr(_core.LawKind, kind),
            orbit=orbit,
            gain=getattr(_core.GainKind, self.gain.kind),
            K_omega=self.gain.K_omega,
            w=w,
            u0=u0,
            cancelled=cancelled,
        )


class VDDO(PhaseLaw):
    """u = −b/a (M4), in the cancelled form where it applies (see module docstring)."""

    name = "VDDO"

    def __init__(self, orbit: Orbit, gain: Gain, cancel: bool = True) -> None:
        super().__init__(orbit, gain)
        self.cancelled = bool(
            cancel
            and orbit.even_in_omega
            and gain.kind == "omega_squared"
            and orbit.norm.omega_c == 0.0
        )

    def u_masked(
        self, theta: Phase, omega: Phase, u_prev: Phase | None = None
    ) -> tuple[Phase, np.ndarray | np.bool_]:
        if self.cancelled:
            a, b = cancelled_terms(self.orbit, self.gain, theta, omega)
        else:
            _, a, b = vddo_terms(self.orbit, self.gain, theta, omega)
        ok = a != 0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            u = np.where(ok, -b / np.where(ok, a, 1.0), 0.0)
        ok = ok & np.isfinite(u)
        return np.where(ok, u, 0.0), ok

    def core_spec(self) -> Any:
        return self._spec(VDDO, "vddo", cancelled=self.cancelled)


class VDDOIR(PhaseLaw):
    """u = −a b/(w_u + a²) (M6), w_u > 0 [s²/rad²·...]."""

    name = "VDDO-IR"

    def __init__(self, orbit: Orbit, gain: Gain, w_u: float = 0.01) -> None:
        super().__init__(orbit, gain)
        if not (np.isfinite(w_u) and w_u > 0):
            raise ConfigError(f"VDDO-IR weight w_u must be > 0, got {w_u!r}")
        self.w_u = float(w_u)

    def u_masked(
        self, theta: Phase, omega: Phase, u_prev: Phase | None = None
    ) -> tuple[Phase, np.ndarray | np.bool_]:
        _, a, b = vddo_terms(self.orbit, self.gain, theta, omega)
        u = -a * b / (self.w_u + a * a)
        return u, np.isfinite(u)

    def core_spec(self) -> Any:
        return self._spec(VDDOIR, "vddo_ir", w=self.w_u)


class ZDAVDDO(PhaseLaw):
    """u_k = (w_F u_{k−1} − a b)/(w_F + a²) (M8); u_{−1} = u_0 [rad/s²] (default: the orbit's
    own peak acceleration, :func:`orbit_acceleration`)."""

    name = "ZDA-VDDO"
    has_memory = True

    def __init__(
        self, orbit: Orbit, gain: Gain, w_F: float = 0.01, u0: float | None = None
    ) -> None:
        super().__init__(orbit, gain)
        u0 = orbit_acceleration(orbit) if u0 is None else u0
        if not (np.isfinite(w_F) and w_F > 0):
            raise ConfigError(f"ZDA-VDDO weight w_F must be > 0, got {w_F!r}")
        if not np.isfinite(u0):
            raise ConfigError(f"ZDA-VDDO initial input u0 must be finite, got {u0!r}")
        self.w_F, self.u0 = float(w_F), float(u0)

    def initial_input(self) -> float:
        return self.u0

    def u_masked(
        self, theta: Phase, omega: Phase, u_prev: Phase | None = None
    ) -> tuple[Phase, np.ndarray | np.bool_]:
        _, a, b = vddo_terms(self.orbit, self.gain, theta, omega)
        u = zda_step(self.u0 if u_prev is None else u_prev, a, -b, self.w_F)
        return u, np.isfinite(u)

    def core_spec(self) -> Any:
        return self._spec(ZDAVDDO, "zda_vddo", w=self.w_F, u0=self.u0)


LAWS = {"vddo": VDDO, "vddo_ir": VDDOIR, "zda": ZDAVDDO}
