"""Smooth viscous + Coulomb joint friction: a plant force, and the model a controller
compensates."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vddo.core import core as _core
from vddo.exceptions import ConfigError


@dataclass
class Friction:
    """Smooth friction torque τ_f = −(b_v ⊙ v + b_c ⊙ tanh(v / ε)) [N·m].

    Args:
        viscous: b_v ∈ R^n [N·m·s/rad] (scalar broadcasts).
        coulomb: b_c ∈ R^n [N·m].
        eps: smoothing velocity ε [rad/s].
    """

    viscous: float | Sequence[float] = 0.0
    coulomb: float | Sequence[float] = 0.0
    eps: float = 0.01

    def torque(self, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.multiply(self._bv, v, out=out)
        out += self._bc * np.tanh(v / self.eps)
        np.negative(out, out=out)
        return out

    def bind(self, n: int) -> Friction:
        """Fix the coefficients for a robot with ``n`` = nv joints (a scalar broadcasts).

        Raises:
            ConfigError: a coefficient is neither a number nor n of them, is negative or not
                finite, or ε ≤ 0.
        """
        for name, b in (("viscous", self.viscous), ("coulomb", self.coulomb)):
            try:
                a = np.asarray(b, float)
            except (TypeError, ValueError, OverflowError):  # a string, a ragged list, 10**400
                a = np.full((2, 2), np.nan)
            if a.ndim > 1 or a.size not in (1, n) or not np.all(np.isfinite(a)):
                raise ConfigError(
                    f"friction {name} must be a finite number or {n} of them (one per joint), "
                    f"got {b!r}"
                )
        self._bv = np.broadcast_to(np.asarray(self.viscous, float), (n,)).copy()
        self._bc = np.broadcast_to(np.asarray(self.coulomb, float), (n,)).copy()
        if np.any(self._bv < 0) or np.any(self._bc < 0) or not self.eps > 0:
            raise ConfigError(
                f"friction needs viscous ≥ 0, coulomb ≥ 0, eps > 0; got {self.viscous}, "
                f"{self.coulomb}, {self.eps}"
            )
        self._active = bool(self._bv.any() or self._bc.any())
        return self

    @property
    def active(self) -> bool:
        """Whether any friction coefficient is non-zero (read from the bound arrays once
        :meth:`bind` ran, from the coefficients before)."""
        bound = getattr(self, "_active", None)
        if bound is not None:
            return bound
        return bool(np.any(np.asarray(self.viscous)) or np.any(np.asarray(self.coulomb)))

    def core_spec(self) -> Any:
        """The bound model as the compiled core takes it (``_core.FrictionSpec``), or None
        (a subclass, or not bound yet)."""
        if type(self) is not Friction or _core is None or not hasattr(self, "_bv"):
            return None
        return _core.FrictionSpec(viscous=self._bv, coulomb=self._bc, eps=float(self.eps))


class Compensation:
    """The additive torque b̂(v) = −τ̂_f(v) = b_v ⊙ v + b_c ⊙ tanh(v/ε) [N·m] of a controller's
    friction model (``TaskController(additive=[...])``), called as ``f(q, v)``.

    Args:
        friction: the controller's friction model (bound here for ``n`` = nv joints).
        n: the robot's nv.
    """

    def __init__(self, friction: Friction, n: int):
        self.friction = friction.bind(n)
        self._buf = np.zeros(n)

    def __call__(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return -self.friction.torque(v, self._buf)

    def core_spec(self) -> Any:
        """The friction model's spec: the compiled task controller adds its compensation."""
        return self.friction.core_spec() if type(self) is Compensation else None
