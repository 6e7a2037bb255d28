"""Abstract base of every torque controller the simulator drives."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from vddo.exceptions import DivergenceError, IncomputableError


class Controller(ABC):
    """A torque law τ(t, q, v) ∈ R^n [N·m].

    ``sampled = True``: the simulator calls :meth:`compute` once per control period ``dt`` and
    holds the torque (zero-order hold); laws with memory (ZDA-VDDO's u_{k−1}) must be sampled.
    ``sampled = False``: evaluated at every RK4 stage (a continuous-time law).

    A law that divides by zero at a state raises :class:`vddo.IncomputableError`; it never
    returns a non-finite torque. After each call :meth:`log` returns what the law knows at that
    state (scalars or small arrays), which the simulator stores per tick.
    """

    sampled: bool = True

    def reset(self) -> None:  # noqa: B027 - optional hook, stateless laws need nothing
        """Forget any memory (called by the simulator before a run)."""

    @abstractmethod
    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Torque τ ∈ R^n [N·m] at time t [s] and state (q ∈ R^nq, v ∈ R^nv)."""

    def log(self) -> dict[str, float | np.ndarray]:
        """Quantities at the last :meth:`compute` call (names → values)."""
        return {}

    def commit(self) -> None:  # noqa: B027
        """Called once per control tick after the tick's torque is accepted (memory update)."""

    def core_spec(self) -> Any:
        """The controller as the compiled loop takes it (a ``_core`` controller spec), or None:
        the Python loop runs it. Each built-in class answers for itself only (a subclass
        defined in Python gets None), and only where every part it holds answers too."""
        return None


def ensure_finite(tau: np.ndarray, q: np.ndarray, v: np.ndarray, law: str) -> np.ndarray:
    """``tau`` if finite; otherwise the error a non-finite torque calls for: DivergenceError when
    the state itself is not finite, IncomputableError naming the law otherwise.
    One ``isfinite`` on the torque per call; the state is looked at only on failure."""
    if np.isfinite(tau).all():
        return tau
    ensure_finite_state(q, v, law)
    raise IncomputableError(f"{law}: torque {tau} is not finite at q = {q}, v = {v}")


def ensure_finite_state(q: np.ndarray, v: np.ndarray, law: str) -> None:
    """Raise DivergenceError naming q or v if it is not finite (for a law's failure path)."""
    for name, x in (("q", q), ("v", v)):
        if not np.isfinite(x).all():
            raise DivergenceError(f"{law}: state {name} is not finite: {np.asarray(x)}")
