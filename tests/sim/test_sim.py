"""The simulator: laws called once per tick or at every RK4 stage, a double integrator,
divergence, bad inputs, the trajectory file."""

import numpy as np
import pytest

from vddo import ConfigError, DivergenceError, Plant, Simulator, Trajectory
from vddo.control.base import Controller
from vddo.control.simple import ConstantTorque, ZeroTorque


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


class _SpringDamper(Controller):
    """τ = −K(q − q₀) − D v: a continuous, state-dependent torque at every RK4 stage."""

    sampled = False

    def __init__(self, robot):
        self.q0 = robot.q_default.copy()

    def compute(self, t, q, v):
        return -20.0 * (q - self.q0) - 2.0 * v
