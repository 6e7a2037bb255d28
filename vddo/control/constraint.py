"""Constraint-space laws: τ_x ∈ R^m from a task state (G20).

:class:`ConstraintPD` — τ_x = Γ_xn ν + J^{+M,T} g − D_x ẋ − K_x x; along the continuous closed loop
V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x has V̇_x = −ẋᵀD_xẋ.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vddo.control import logs
from vddo.control.gains import spd
from vddo.core import core as _core
from vddo.task.state import TaskState


class ConstraintSpaceLaw(ABC):
    """Produces τ_x ∈ R^m from a task state."""

    @abstractmethod
    def tau_x(self, ts: TaskState) -> np.ndarray: ...

    def log(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        return {}

    def core_spec(self) -> Any:
        """The law as the compiled core takes it, or None (defined in Python)."""
        return None


class ConstraintPD(ConstraintSpaceLaw):
    """G20 with K_x, D_x ≻ 0 (scalars mean multiples of I)."""

    def __init__(self, m: int, K_x: ArrayLike, D_x: ArrayLike) -> None:
        self.K_x = spd("K_x", K_x, m)
        self.D_x = spd("D_x", D_x, m)

    def tau_x(self, ts: TaskState) -> np.ndarray:
        # Γ_xn ∈ R^m with a scalar ν, or R^{m×k} with ν ∈ R^k (k phase coordinates)
        Gnu = ts.Gamma_xn * ts.nu if ts.Gamma_xn.ndim == 1 else ts.Gamma_xn @ ts.nu
        return Gnu + ts.J_pinv_M.T @ ts.g - self.D_x @ ts.xd - self.K_x @ ts.x

    def V_x(self, ts: TaskState) -> float:
        return 0.5 * float(ts.xd @ ts.Lambda_x @ ts.xd) + 0.5 * float(ts.x @ self.K_x @ ts.x)

    def log(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        return {logs.V_X: self.V_x(ts)}

    def core_spec(self) -> Any:
        if type(self) is not ConstraintPD or _core is None:
            return None
        return _core.ConstraintPDSpec(K_x=self.K_x, D_x=self.D_x)
