"""Potentials U(q) [J] with their gradients for the energy law: joint-space (G33), a task
coordinate (G35), user-defined."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from vddo.control.gains import positive
from vddo.core import core as _core
from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.task.state import TaskState
from vddo.task.terms import ConstraintTerm


class Potential(ABC):
    """U(q) [J] and its gradient ∂U/∂q ∈ R^n (tangent space) at a task state."""

    @abstractmethod
    def value_grad(self, ts: TaskState) -> tuple[float, np.ndarray]: ...

    def core_spec(self) -> Any:
        """The potential as the compiled core takes it (``_core.PotentialSpec``), or None."""
        return None


class JointPotential(Potential):
    """U = ½k_n|q ⊖ q_d|² (G33)."""

    def __init__(
        self, robot: Robot, k_n: float, q_d: np.ndarray | Sequence[float] | None = None
    ) -> None:
        self.model = robot.model
        self.k_n = positive("k_n", k_n)
        self.q_d = robot.check_q(pin.neutral(robot.model) if q_d is None else q_d, "q_d")

    def value_grad(self, ts: TaskState) -> tuple[float, np.ndarray]:
        dq = pin.difference(self.model, self.q_d, ts.q)
        return 0.5 * self.k_n * float(dq @ dq), self.k_n * dq

    def core_spec(self) -> Any:
        if type(self) is not JointPotential or _core is None:
            return None
        return _core.PotentialSpec(kind=_core.PotentialKind.joint, k_n=self.k_n, q_d=self.q_d)


class TaskCoordinatePotential(Potential):
    """U = ½k_n(x_i(q) − x_di)² (G35) of a one-row constraint term (its target is x_di)."""

    def __init__(self, robot: Robot, k_n: float, term: ConstraintTerm) -> None:
        if term.dim != 1:
            raise ConfigError("a task-coordinate potential needs a one-row term")
        self.k_n = positive("k_n", k_n)
        self.term = term
        n = robot.nv
        self._x, self._J, self._Jd = np.zeros(1), np.zeros((1, n)), np.zeros((1, n))

    def value_grad(self, ts: TaskState) -> tuple[float, np.ndarray]:
        self.term.fill(ts.rs, self._x, self._J, self._Jd)
        e = self._x[0]
        return 0.5 * self.k_n * e * e, self.k_n * e * self._J[0]

    def core_spec(self) -> Any:
        term = self.term.core_spec()
        if type(self) is not TaskCoordinatePotential or term is None:
            return None
        return _core.PotentialSpec(kind=_core.PotentialKind.task, k_n=self.k_n, term=term)


class UserPotential(Potential):
    """U from callables ``U(q) -> float`` and ``dU(q) -> R^n``."""

    def __init__(
        self, U: Callable[[np.ndarray], float], dU: Callable[[np.ndarray], ArrayLike]
    ) -> None:
        self.U, self.dU = U, dU

    def value_grad(self, ts: TaskState) -> tuple[float, np.ndarray]:
        return float(self.U(ts.q)), np.asarray(self.dU(ts.q), float)
