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
