"""RK4 on the manifold (its order, energy on continuous joints, the core's step) and friction."""

import numpy as np
import pinocchio as pin
import pytest

from vddo import ConfigError, Friction, Plant, Robot, Simulator
from vddo.control.simple import ZeroTorque


def _energy(r, q, v):
    d = r.model.createData()
    return pin.computeKineticEnergy(r.model, d, q, v) + pin.computePotentialEnergy(r.model, d, q)


def test_rk4_fourth_order():
    """Halving the step cuts the final-state error by ≈ 16 (fourth order). The energy drift of
    RK4 on an oscillator falls faster still (|R(iωh)| = 1 − (ωh)⁶/144 per step: ≈ 32)."""
    r = Robot.load("double_pendulum", locked_joints={"joint2": 0.0})  # a simple pendulum

    def run(dt):
        return Simulator(Plant(r), ZeroTorque(r), dt=dt).run(np.array([2.0]), np.zeros(1), 5.0)

    ref = run(0.000625)
    err, drift = [], []
    for dt in (0.01, 0.005):
        tr = run(dt)
        err.append(abs(tr.q[-1, 0] - ref.q[-1, 0]) + abs(tr.v[-1, 0] - ref.v[-1, 0]))
        E = np.array([_energy(r, q, v) for q, v in zip(tr.q, tr.v, strict=True)])
        drift.append(np.abs(E - E[0]).max())
    assert 13 < err[0] / err[1] < 19, err[0] / err[1]
    assert drift[0] / drift[1] > 16, drift
    assert drift[1] < 1e-6


def test_continuous_joint_robot_runs_and_conserves_energy(robots):
    r = robots["double_pendulum_continuous"]
    q0 = pin.integrate(r.model, pin.neutral(r.model), np.array([1.0, 0.5]))
    tr = Simulator(Plant(r), ZeroTorque(r), dt=0.001).run(q0, np.zeros(2), 1.0)
    E = np.array([_energy(r, q, v) for q, v in zip(tr.q, tr.v, strict=True)])
    assert np.abs(E - E[0]).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(tr.q[-1].reshape(2, 2), axis=1), 1.0, atol=1e-12)


def test_viscous_friction_decay(robots):
    r = robots["vertical_1dof"]
    inertia = r.update(np.zeros(1), np.zeros(1)).M[0, 0]
    b = 0.01
    plant = Plant(r, friction=Friction(viscous=b))
    tr = Simulator(plant, ZeroTorque(r), dt=0.002).run(np.zeros(1), np.array([2.0]), 2.0)
    np.testing.assert_allclose(tr.v[:, 0], 2.0 * np.exp(-b / inertia * tr.t), rtol=1e-9)
    with pytest.raises(ConfigError, match="viscous"):
        Plant(r, friction=Friction(viscous=-1.0))


@pytest.mark.core
def test_core_rk4_step_equals_numpy(robots):
    """A held torque on a quiet plant steps in the core (Rk4: aba stages composed with
    pinocchio::integrate); equal to the NumPy branches to round-off, vector-space and manifold
    models alike (Kinova's continuous joints)."""
    from vddo.dynamics.rk4 import Held, integrator, rk4_step

    for name in ("planar_3dof", "panda", "kinova"):
        r = robots[name] if name in robots else Robot.load(name)
        plant = Plant(r, saturate=False)
        assert plant.quiet and plant._core_rk4 is not None
        rng = np.random.default_rng(0)
        q, v = r.random_state(rng)
        tau = rng.standard_normal(r.nv)
        integ = integrator(r.model)
        a = rk4_step(plant, 0.0, q, v, 2e-3, Held(tau), integ)
        b = rk4_step(plant, 0.0, q, v, 2e-3, lambda *_, tau=tau: tau, integ)  # NumPy branch
        np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-13)
        np.testing.assert_allclose(a[1], b[1], rtol=1e-12, atol=1e-12)


def test_friction_active_before_and_after_bind():
    from vddo import Friction

    assert Friction().active is False and Friction(viscous=0.1).active is True
    assert Friction(coulomb=[0.0, 0.2]).bind(2).active is True
