"""Issue 24: the monodromy's 4n + 1 flows as one batched rollout equal the serial finite
differences — bit for bit for a sampled controller (the same Simulator.run, on copies of the
scenario on two threads), to round-off for a continuous one (whole ticks in the batch, the rest
of the period by RK4 steps) — on the compiled loop and on the Python loop."""

import numpy as np
import pytest

import vddo
from vddo import Plant, Robot, Simulator
from vddo.analysis.floquet import monodromy, monodromy_serial, period, section
from vddo.control.base import Controller
from vddo.reproduce import garofalo as g


def _on_orbit(sim, q0, v0, t):
    tr = sim.run(q0, v0, t)
    sec = section(tr)
    k = int(sec.ticks[-1])
    return tr.q[k].copy(), tr.v[k].copy(), period(sec)


@pytest.mark.core
def test_sampled_batch_on_two_threads_is_the_serial_monodromy_bit_for_bit():
    sc = vddo.load_scenario(None)
    q, v, T = _on_orbit(sc.simulator, sc.q0, sc.v0, 6.0)
    serial = monodromy_serial(sc.simulator, q, v, T, 1e-5)
    batch = monodromy(sc, q, v, T, 1e-5, threads=2)
    assert np.array_equal(batch, serial)
    assert np.abs(serial).max() > 0.5  # a map, not zeros: the trivial direction is in it


@pytest.mark.core
def test_continuous_compiled_batch_equals_the_serial_python_flows_to_round_off():
    """Garofalo's joint case, continuous: the batch's whole ticks run in the compiled loop, the
    serial reference's flows are RK4 steps in Python; a column is a difference over 2·eps, so
    round-off ≈ 1e-16 of the state shows as ≈ 1e-11 in Φ."""
    robot = Robot.load("planar_3dof")
    c = g.controller(robot, "joint", sampled=False)
    sim = Simulator(Plant(robot, saturate=False), c, dt=0.002)
    q, v, T = _on_orbit(sim, np.array([0.4, 0.0, 0.0]), np.array([0.5, 0.0, 0.0]), 20.0)
    assert T % sim.dt > 1e-6  # the period ends inside a tick: the rest is stepped here
    serial = monodromy_serial(sim, q, v, T, 1e-5)
    batch = monodromy(sim, q, v, T, 1e-5)
    assert np.abs(batch - serial).max() < 1e-8 * max(1.0, np.abs(serial).max())
    assert np.abs(serial).max() > 0.5


class _VanDerPol(Controller):
    """τ = I(−θ − μ(θ² − 1)ω) on vertical_1dof: a controller defined in Python (Python loop)."""

    sampled = False

    def __init__(self, inertia, mu):
        self.I, self.mu = inertia, mu

    def compute(self, t, q, v):
        return np.array([self.I * (-q[0] - self.mu * (q[0] ** 2 - 1.0) * v[0])])


def test_python_loop_batch_equals_the_serial_monodromy():
    robot = Robot.load("vertical_1dof")
    plant = Plant(robot, saturate=False)
    inertia = 1.0 / float(plant.acceleration(0.0, np.zeros(1), np.zeros(1), np.ones(1))[0])
    sim = Simulator(plant, _VanDerPol(inertia, 0.5), dt=0.002)
    q, v, T = _on_orbit(sim, np.array([0.5]), np.zeros(1), 30.0)
    serial = monodromy_serial(sim, q, v, T, 1e-5)
    batch = monodromy(sim, q, v, T, 1e-5)
    assert np.abs(batch - serial).max() < 1e-9 * max(1.0, np.abs(serial).max())
    assert np.abs(serial).max() > 0.5
