"""RK4 on the configuration manifold, and the plain forward dynamics of a model it integrates.

Positions advance with ``pin.integrate`` (``np.add`` where every joint is revolute or prismatic:
the fast path, whose stage arithmetic runs in ``_rk4.c`` when built, bit for bit the NumPy code).
"""

from __future__ import annotations

from functools import partial

import numpy as np
import pinocchio as pin

try:  # optional C extension (setup.py); without it the NumPy branches run
    from vddo.dynamics import _rk4
except ImportError:  # pragma: no cover - depends on the install
    _rk4 = None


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

    ``acceleration(t, q, v, tau)`` is the interface :func:`rk4_step` integrates."""

    def __init__(self, robot):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        # the C RK4 stages' storage (vector-space models only take that path; nq = nv there)
        self._rk4_ws = _RK4Workspace(self.model.nv) if _rk4 is not None else None

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, q, v, tau)


def integrator(model: pin.Model):
    """q ⊕ dq for ``model``: ``np.add`` where all joints are revolute or prismatic (their
    configurations form a vector space, and :func:`rk4_step` then takes its fast path),
    ``pin.integrate`` otherwise (continuous joints, free flyers, spherical joints)."""
    if model.nq == model.nv and all(j.shortname() in _VECTOR_JOINTS for j in model.joints[1:]):
        return np.add
    return partial(pin.integrate, model)


class _RK4Workspace:
    """Storage of one RK4 step in C (see ``vddo/_rk4.c``): qs, vs are the stage state handed to
    the torque and to aba, overwritten stage by stage."""

    def __init__(self, n: int):
        self.buf = np.zeros(14 * n)
        self.qs, self.vs = self.buf[2 * n : 3 * n], self.buf[3 * n : 4 * n]
        self.bound = _rk4.bind(self.buf, n)


def rk4_step(plant: ModelDynamics, t, q, v, h, torque, integrate, tau1=None):
    """One RK4 step of length h [s] on the configuration manifold.

    ``torque(t, q, v)`` gives the actuator torque at each stage (a held value for a sampled
    controller); ``tau1``, when given, is the first stage's torque already computed.
    ``integrate(q, dq)`` is q ⊕ dq (``np.add`` for vector-space models, which then step the
    stacked state x = (q, v) in fewer array operations). Returns (q, v) at t + h.
    """
    acc = plant.acceleration
    if integrate is np.add and _rk4 is not None:
        # the stage arithmetic in C (vddo/_rk4.c), bit for bit the NumPy branch below
        ws = plant._rk4_ws
        bound, qs, vs, th = ws.bound, ws.qs, ws.vs, t + 0.5 * h
        _rk4.begin(bound, q, v)
        _rk4.stage(bound, 0, acc(t, qs, vs, torque(t, qs, vs) if tau1 is None else tau1), h)
        _rk4.stage(bound, 1, acc(th, qs, vs, torque(th, qs, vs)), h)
        _rk4.stage(bound, 2, acc(th, qs, vs, torque(th, qs, vs)), h)
        _rk4.stage(bound, 3, acc(t + h, qs, vs, torque(t + h, qs, vs)), h)
        return qs.copy(), vs.copy()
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
