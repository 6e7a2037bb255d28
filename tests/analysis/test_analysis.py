"""Issue 15, part 1: the limit cycle's period and Floquet multipliers, checked where theory gives
the answer."""

import json

import numpy as np
import pytest

from vddo import Plant, Robot, Simulator
from vddo.analysis.floquet import floquet, loop_integral, period, section
from vddo.control.base import Controller
from vddo.reproduce import garofalo as g


def test_energy_direction_multiplier_is_exp_minus_dn_loop_integral_of_nu_squared():
    """Garofalo's joint case on the submanifold (continuous): Ḣ = −d_n H̃ ν² makes the energy
    deviation decay per period by exp(−d_n ∮ν² dt) exactly, so that is one multiplier."""
    robot = Robot.load("planar_3dof")
    c = g.controller(robot, "joint", sampled=False)
    c.nullspace.d_n = 0.2  # a multiplier well inside (0.5, 1)
    sim = Simulator(Plant(robot, saturate=False), c, dt=0.002)
    tr = sim.run(np.array([0.4, 0.0, 0.0]), np.array([0.5, 0.0, 0.0]), 80.0)  # H → H_d
    sec = section(tr)
    T = period(sec)
    k = int(sec.ticks[-2])  # a full period of samples after it
    fl = floquet(sim, tr.q[k].copy(), tr.v[k].copy(), T)
    nu = tr.logs["nu"]
    expected = np.exp(-0.2 * loop_integral(tr, nu**2, tr.t[k], T))
    assert 0.5 < expected < 1.0
    assert np.min(np.abs(fl.multipliers - expected)) < 2e-3, (fl.multipliers, expected)
    assert fl.trivial_error < 1e-3 and fl.step_agreement < 1e-3 and fl.stable


class _VanDerPol(Controller):
    """τ = I(−θ − μ(θ² − 1)ω) on vertical_1dof (an inertia, no gravity): a 2-D autonomous
    continuous system ẋ = f(x) with div f = −μ(θ² − 1)."""

    sampled = False

    def __init__(self, inertia, mu):
        self.I, self.mu = inertia, mu

    def compute(self, t, q, v):
        th, om = q[0], v[0]
        return np.array([self.I * (-th - self.mu * (th * th - 1.0) * om)])


def test_two_dimensional_multiplier_is_liouvilles():
    """Liouville: the nontrivial multiplier of a 2-D flow is exp(∮ div f dt)."""
    robot = Robot.load("vertical_1dof")
    plant = Plant(robot, saturate=False)
    inertia = 1.0 / float(plant.acceleration(0.0, np.zeros(1), np.zeros(1), np.ones(1))[0])
    mu = 0.5
    sim = Simulator(plant, _VanDerPol(inertia, mu), dt=0.002)
    tr = sim.run(np.array([0.5]), np.zeros(1), 60.0)
    sec = section(tr)
    T = period(sec)
    k = int(sec.ticks[-2])  # a full period of samples after it
    fl = floquet(sim, tr.q[k].copy(), tr.v[k].copy(), T)
    th = tr.q[: len(tr.t_ticks), 0]
    expected = np.exp(loop_integral(tr, -mu * (th**2 - 1.0), tr.t[k], T))
    nontrivial = fl.multipliers[np.argmax(np.abs(fl.multipliers - 1.0))]
    assert abs(nontrivial - expected) < 2e-3 * max(1.0, expected), (fl.multipliers, expected)
    assert fl.trivial_error < 1e-3 and fl.stable


@pytest.mark.slow
def test_vddo_analyze_default_scenario(tmp_path, capsys):
    from vddo.cli import main

    out = tmp_path / "a.json"
    assert main(["analyze", "--json", str(out), "--figures", str(tmp_path / "f")]) == 0
    d = json.loads(out.read_text())
    assert d["stable"] is True and d["period"] > 0 and len(d["multipliers"]) == 6
    assert (tmp_path / "f" / "floquet_multipliers.png").is_file()
