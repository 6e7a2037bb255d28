"""Checks of gain arguments: positive numbers and symmetric positive-definite matrices."""

from __future__ import annotations

import numpy as np

from vddo.exceptions import ConfigError


def spd(name: str, K, m: int) -> np.ndarray:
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


def positive(name: str, x) -> float:
    if not (isinstance(x, int | float) and np.isfinite(x) and x > 0):
        raise ConfigError(f"{name} must be a positive number, got {x!r}")
    return float(x)


OMEGA_X_DT = 0.08
"""Default ω_x·ΔT of the automatic constraint gains: a critically damped pair under zero-order
hold is unstable from ω_x·ΔT = 1 (vddo.sim.stability.zoh_stability_limit); 0.08 keeps the
sampled loop's decay within 15 % of the continuous one's rate (ρ = 0.934 per tick against
e^{−0.08} = 0.923) and an order of magnitude below the limit, for Λ_x changing along the orbit.
It was 0.04 until the first-try survey (tests/first_try.py): six small robots then ended
1.06–1.53e-3 off their constraint (criterion 1e-3); at 0.08 they converge."""
ZETA = 1.0


def inertia_shaped(Lambda_x: np.ndarray, omega: float, zeta: float = ZETA):
    """(K_x, D_x) = (ω² Λ_x, 2ζω Λ_x): near the point where Λ_x was taken every constraint row
    settles like the pair s² + 2ζω s + ω² whatever the robot's mass."""
    L = 0.5 * (Lambda_x + Lambda_x.T)
    return omega**2 * L, 2.0 * zeta * omega * L
