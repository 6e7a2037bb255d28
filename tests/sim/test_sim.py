import numpy as np
import pinocchio as pin
import pytest

from vddo import ConfigError, DivergenceError, Friction, Hold, Plant, Robot, Simulator, Trajectory
from vddo.control.base import Controller
from vddo.control.simple import ConstantTorque, ZeroTorque
from vddo.plant.interaction import ExternalTorque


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


class Counting(Controller):
    def __init__(self, n, sampled):
        self.sampled, self.calls, self.n = sampled, 0, n

    def compute(self, t, q, v):
        self.calls += 1
        return np.zeros(self.n)


@pytest.mark.parametrize("substeps", [1, 3])
def test_zoh_call_counts(robots, substeps):
    """Sampled laws run once per tick, continuous ones at every RK4 stage; the step-doubling
    check (one tick in check_every) re-runs a continuous law at the 2 × substeps half steps."""
    r = robots["planar_3dof"]
    for sampled, per_tick in ((True, 1), (False, 4 * substeps)):
        c = Counting(3, sampled=sampled)
        sim = Simulator(Plant(r), c, dt=0.002, substeps=substeps)
        analysis = sim.analyse(r.q_default, None)  # probes the law; not part of the run
        c.calls = 0
        sim.run(r.q_default, None, 0.2, analysis=analysis)
        checks = len(range(0, 100, sim.check_every))
        # the first stage of each reuses the torque of the tick start
        assert c.calls == 100 * per_tick + (0 if sampled else checks * (8 * substeps - 1))


def test_vertical_1dof_double_integrator(robots):
    r = robots["vertical_1dof"]
    inertia = r.update(np.zeros(1), np.zeros(1)).M[0, 0]
    u = 3.0
    tr = Simulator(Plant(r, saturate=False), ConstantTorque([inertia * u]), dt=0.002).run(
        np.array([0.1]), np.array([-0.5]), 2.0
    )
    np.testing.assert_allclose(tr.q[:, 0], 0.1 - 0.5 * tr.t + 0.5 * u * tr.t**2, atol=1e-12)
    np.testing.assert_allclose(tr.v[:, 0], -0.5 + u * tr.t, atol=1e-12)


def test_saturation_clips_at_effort_limit(robots):
    r = robots["vertical_1dof"]
    inertia = r.update(np.zeros(1), np.zeros(1)).M[0, 0]
    tr = Simulator(Plant(r), ConstantTorque([50.0]), dt=0.01).run(np.zeros(1), None, 1.0)
    np.testing.assert_allclose(tr.v[-1, 0], 5.0 / inertia * 1.0, rtol=1e-9)


def test_hold_stops_the_robot(robots):
    r = robots["vertical_1dof"]
    plant = Plant(r, holds=[Hold(0.5, 1.5)])
    tr = Simulator(plant, ConstantTorque([0.2]), dt=0.002).run(np.zeros(1), None, 2.0)
    k = (tr.t > 0.7) & (tr.t < 1.5)  # 0.2 s after the grab at 6.6 rad/s
    assert np.abs(tr.v[k]).max() < 1e-3
    assert tr.v[-1, 0] > 5.0  # released: accelerates again


def test_partial_hold_stops_only_the_held_joints(robots):
    r = robots["panda"]
    plant = Plant(r, holds=[Hold(0.2, 1.0, joints=["panda_joint2", "panda_joint4"])])
    tr = Simulator(plant, ZeroTorque(r), dt=0.001).run(r.q_default, None, 1.0)
    k = tr.t > 0.25
    held = [r.joint_v_index("panda_joint2"), r.joint_v_index("panda_joint4")]
    free = [i for i in range(r.nv) if i not in held]
    v_free = np.abs(tr.v[k][:, free]).max()
    assert v_free > 5.0  # the rest of the unpowered arm falls and whips
    # the held joints stay put against that coupling: < 1 % of the free speed, < 10 mrad drift
    assert np.abs(tr.v[k][:, held]).max() < 0.01 * v_free
    i0 = int(round(0.2 / 0.001))
    assert np.abs(tr.q[k][:, held] - tr.q[i0, held]).max() < 0.01


def test_divergence_is_an_error(robots):
    r = robots["vertical_1dof"]
    with pytest.raises(DivergenceError, match="t = "):
        Simulator(Plant(r, saturate=False), ConstantTorque([np.inf])).run(np.zeros(1), None, 0.1)


def test_bad_sim_inputs(robots):
    r = robots["planar_3dof"]
    with pytest.raises(ConfigError, match="dt must be a positive"):
        Simulator(Plant(r), ZeroTorque(r), dt=0.0)
    with pytest.raises(ConfigError, match="nq = 3"):
        Simulator(Plant(r), ZeroTorque(r)).run(np.zeros(2), None, 1.0)


def test_trajectory_npz_round_trip(tmp_path, robots):
    r = robots["planar_3dof"]
    tr = Simulator(Plant(r), ZeroTorque(r)).run(np.array([0.1, 0.2, 0.3]), None, 0.1)
    tr.logs["xi"] = np.arange(len(tr.tau), dtype=float)
    p = tr.save(tmp_path / "run.npz")
    back = Trajectory.load(p)
    np.testing.assert_array_equal(back.q, tr.q)
    np.testing.assert_array_equal(back.logs["xi"], tr.logs["xi"])
    assert back.meta["robot"] == "planar_3dof"


def test_numerical_blow_up_is_a_divergence_error(robots):
    """Damping far too stiff for the 1 ms hold (D/Λ·ΔT ≫ 2 on the wrist row): the run must end
    in a DivergenceError naming the time, not an OverflowError, a LinAlgError or NaNs."""
    from vddo import scenario

    sc = scenario.load(
        "panda_line_energy",
        overrides={
            "simulation": {"predict": False, "saturate": False},
            "constraint_controller": {"K_x": 1e4, "D_x": 1e3},
        },
    )
    with pytest.raises(DivergenceError, match="diverged at t = "):
        sc.run(t_final=1.0)


def test_external_torque_schedule(robots):
    r = robots["vertical_1dof"]
    inertia = r.update(np.zeros(1), np.zeros(1)).M[0, 0]
    plant = Plant(r, external=[ExternalTorque(0.5, 1.0, [0.03])])
    tr = Simulator(plant, ZeroTorque(r), dt=0.002).run(np.zeros(1), None, 1.5)
    on = (tr.t > 0.5) & (tr.t <= 1.0 + 1e-9)
    np.testing.assert_allclose(tr.v[tr.t <= 0.5, 0], 0.0)
    np.testing.assert_allclose(tr.v[on, 0], 0.03 / inertia * (tr.t[on] - 0.5), rtol=1e-9)
    np.testing.assert_allclose(tr.v[tr.t > 1.0, 0], 0.03 / inertia * 0.5, rtol=1e-9)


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


class _SpringDamper(Controller):
    """τ = −K(q − q₀) − D v: a continuous, state-dependent torque at every RK4 stage."""

    sampled = False

    def __init__(self, robot):
        self.q0 = robot.q_default.copy()

    def compute(self, t, q, v):
        return -20.0 * (q - self.q0) - 2.0 * v


def test_friction_active_before_and_after_bind():
    from vddo import Friction

    assert Friction().active is False and Friction(viscous=0.1).active is True
    assert Friction(coulomb=[0.0, 0.2]).bind(2).active is True


def test_plant_leaves_the_callers_external_torques_alone(robots):
    from vddo import ExternalTorque

    r = robots["planar_3dof"]
    e = ExternalTorque(0.0, 1.0, [1, 2, 3])
    Plant(r, external=[e])
    assert e.tau == [1, 2, 3]
