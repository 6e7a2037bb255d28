"""RK4 on the configuration manifold, and the plain forward dynamics of a model it integrates.

Positions advance with ``pin.integrate`` (``np.add`` where every joint is revolute or prismatic).
A :class:`Held` torque on dynamics with nothing else acting (``quiet``) takes one call of the
compiled core's ``Rk4`` (the same stages in C++ on Pinocchio's aba and integrate; equal to
round-off, tested); the NumPy branches below are the reference and serve every other case.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from vddo.core import core as _core

if TYPE_CHECKING:
    from vddo.model import Robot

TorqueLaw = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""``torque(t, q, v) -> tau``: t [s], q ∈ R^nq, v ∈ R^nv → τ ∈ R^n [N·m]."""
Integrate = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``integrate(q, dq) -> q ⊕ dq`` (q ∈ R^nq, dq ∈ R^nv)."""

_VECTOR_JOINTS = {
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelRevoluteUnaligned",
    "JointModelPrismaticUnaligned",
}


class ModelDynamics:
    """q̈ = aba(q, v, τ) ∈ R^n of a robot's model and nothing else: what RK4 integrates for a
    controller's own state prediction, and the base of the simulated :class:`~vddo.Plant`.

    ``acceleration(t, q, v, tau)`` is the interface :func:`rk4_step` integrates; ``quiet``
    says that it is aba of the actuator torque alone (a held torque then steps in the core)."""

    @property
    def quiet(self) -> bool:
        """True: aba of the actuator torque alone (a subclass that adds terms says when)."""
        return True

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self._core_rk4 = _core.Rk4(self.model) if _core is not None else None

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, q, v, tau)


def integrator(model: pin.Model) -> Integrate:
    """q ⊕ dq for ``model``: ``np.add`` where all joints are revolute or prismatic (their
    configurations form a vector space, and :func:`rk4_step` then takes its fast path),
    ``pin.integrate`` otherwise (continuous joints, free flyers, spherical joints)."""
    if model.nq == model.nv and all(j.shortname() in _VECTOR_JOINTS for j in model.joints[1:]):
        return np.add
    return partial(pin.integrate, model)


class Held:
    """A torque τ ∈ R^n [N·m] held over a step (zero-order hold), called like any torque law."""

    __slots__ = ("tau",)

    def __init__(self, tau: np.ndarray) -> None:
        self.tau = tau

    def __call__(self, *_: Any) -> np.ndarray:
        return self.tau


def rk4_step(
    plant: ModelDynamics,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    h: float,
    torque: TorqueLaw,
    integrate: Integrate,
    tau1: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of length h [s] on the configuration manifold.

    ``torque(t, q, v)`` gives the actuator torque at each stage (a held value for a sampled
    controller); ``tau1``, when given, is the first stage's torque already computed.
    ``integrate(q, dq)`` is q ⊕ dq (``np.add`` for vector-space models, which then step the
    stacked state x = (q, v) in fewer array operations). Returns (q, v) at t + h.
    """
    acc = plant.acceleration
    if type(torque) is Held and plant.quiet and plant._core_rk4 is not None:
        return plant._core_rk4.step(q, v, torque.tau, h)
    if integrate is np.add:
        n = v.size
        x = np.concatenate((q, v))
        k1 = np.concatenate((v, acc(t, q, v, torque(t, q, v) if tau1 is None else tau1)))
        x2 = x + (0.5 * h) * k1
        q2, v2 = x2[:n], x2[n:]
        k2 = np.concatenate((v2, acc(t + 0.5 * h, q2, v2, torque(t + 0.5 * h, q2, v2))))
        x3 = x + (0.5 * h) * k2
        q3, v3 = x3[:n], x3[n:]
        k3 = np.concatenate((v3, acc(t + 0.5 * h, q3, v3, torque(t + 0.5 * h, q3, v3))))
        x4 = x + h * k3
        q4, v4 = x4[:n], x4[n:]
        k4 = np.concatenate((v4, acc(t + h, q4, v4, torque(t + h, q4, v4))))
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return x[:n], x[n:]
    a1 = acc(t, q, v, torque(t, q, v) if tau1 is None else tau1)
    q2, v2 = integrate(q, 0.5 * h * v), v + 0.5 * h * a1
    a2 = acc(t + 0.5 * h, q2, v2, torque(t + 0.5 * h, q2, v2))
    q3, v3 = integrate(q, 0.5 * h * v2), v + 0.5 * h * a2
    a3 = acc(t + 0.5 * h, q3, v3, torque(t + 0.5 * h, q3, v3))
    q4, v4 = integrate(q, h * v3), v + h * a3
    a4 = acc(t + h, q4, v4, torque(t + h, q4, v4))
    return (
        integrate(q, (h / 6.0) * (v + 2.0 * (v2 + v3) + v4)),
        v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4),
    )
