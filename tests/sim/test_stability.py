"""Issue 16: the simulator knows when its step is too coarse (RK4 stability, automatic substeps,
the ZOH spectral radius of a sampled constraint loop, step doubling and q–v consistency)."""

import json

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.control.base import Controller
from vddo.dynamics.rk4 import integrator, rk4_step
from vddo.model import Robot
from vddo.plant.plant import Plant
from vddo.sim.simulator import Simulator
from vddo.sim.stability import (
    RK4_REAL_LIMIT,
    auto_substeps,
    rk4_real_limit,
    rk4_safe,
    zoh_spectral_radius,
    zoh_stability_limit,
)

STIFF = """
name = "stiff_joint"
[robot]
name = "planar_3dof"
[[constraint]]
type = "joint"
joint = "joint2"
[[constraint]]
type = "joint"
joint = "joint3"
[constraint_controller]
K_x = 16.0
D_x = 8.0
[nullspace]
type = "energy"
potential = "joint"
k_n = 5.0
d_n = 8.0
H_d = 1.0
[simulation]
dt = 0.002
t_final = 20.0
sampled = false
saturate = false
q0 = [0.4, 0.6, -0.5]
"""


def test_rk4_real_axis_limit_on_a_scalar_linear_system():
    """vddo's RK4 on v̇ = −(c/I) v (vertical_1dof: no gravity, a damper torque −c v): the
    velocity decays for h|λ| just below 2.7853 and grows just above, as R(z) predicts."""
    assert rk4_real_limit() == pytest.approx(RK4_REAL_LIMIT, abs=1e-12)
    robot = Robot.load("vertical_1dof")
    plant = Plant(robot, saturate=False)
    q = np.zeros(1)
    I = 1.0 / float(plant.acceleration(0.0, q, np.zeros(1), np.ones(1))[0])  # the inertia
    c = 50.0 * I
    lam = -c / I
    integrate = integrator(robot.model)
    for zh, grows in ((RK4_REAL_LIMIT - 0.01, False), (RK4_REAL_LIMIT + 0.01, True)):
        h = zh / abs(lam)
        qq, vv = q, np.ones(1)
        for _ in range(400):
            qq, vv = rk4_step(plant, 0.0, qq, vv, h, lambda t, q_, v_: -c * v_, integrate)
        assert (abs(vv[0]) > 1.0) == grows, (zh, vv)


def test_auto_substeps_choose_the_fewest_safe_ones():
    rates = np.array([-1000.0, -3.0 + 40j, -3.0 - 40j])
    s = auto_substeps(0.002, rates)
    assert rk4_safe(0.002 / s, rates) and not rk4_safe(0.002 / (s - 1), rates)
    # a growing mode (gravity at an upright pose) is no stiffness: small steps do not "fix" it
    assert auto_substeps(0.001, np.array([2.0])) == 1


class _SampledPD(Controller):
    """τ = I(−k q − d v) on a 1-DOF inertia: the linear sampled loop of the ZOH analysis."""

    sampled = True

    def __init__(self, inertia, k, d):
        self.I, self.k, self.d = inertia, k, d

    def compute(self, t, q, v):
        return self.I * (-self.k * q - self.d * v)


@pytest.mark.parametrize("side", [0.9, 1.1])
def test_zoh_spectral_radius_matches_simulation_on_both_sides(side):
    """The simulator's growth factor per tick of a sampled PD loop on vertical_1dof equals the
    predicted ZOH spectral radius, below (decay) and above (growth) the predicted limit."""
    robot = Robot.load("vertical_1dof")
    plant = Plant(robot, saturate=False)
    I = 1.0 / float(plant.acceleration(0.0, np.zeros(1), np.zeros(1), np.ones(1))[0])
    k, d = 400.0, 28.0
    A_K, A_D = np.array([[k]]), np.array([[d]])
    limit = zoh_stability_limit(0.001, A_K, A_D)
    dt = side * limit
    rho = zoh_spectral_radius(dt, A_K, A_D)
    assert (rho < 1) == (side < 1)
    sim = Simulator(plant, _SampledPD(I, k, d), dt=dt, substeps=1)
    N = int(min(300, np.log(1e4) / abs(np.log(rho))))  # stays far from the divergence check
    tr = sim.run(np.array([0.1]), np.zeros(1), N * dt)
    x = np.c_[tr.q[:, 0], tr.v[:, 0] * dt]  # comparable units
    w = N // 4
    peak = [np.linalg.norm(x[i - w : i], axis=1).max() for i in (N - w, N)]
    growth = (peak[1] / peak[0]) ** (1 / w)
    assert growth == pytest.approx(rho, rel=2e-3), (growth, rho)


def test_stiff_case_converges_with_automatic_substeps(tmp_path):
    """The issue's case: h|λ| > 2.79 at one substep. 'auto' picks enough substeps: |x| → 1e-16
    and v = dq/dt to round-off; an explicit substeps = 1 is warned about and 'unresolved'."""
    f = tmp_path / "stiff.toml"
    f.write_text(STIFF)
    sc = scenario.load(f)
    tr = sc.run()
    s = sc.summarize(tr)
    assert s["integration"]["substeps"] >= 2 and s["integration"]["substeps_auto"]
    assert s["verdict"] == "converged", s["reasons"]
    assert s["constraint_error_final"] <= 1e-4
    assert s["qv_consistency_max"] < 1e-4 and s["integration_error_max"] < 0.02

    f1 = tmp_path / "stiff1.toml"
    f1.write_text(STIFF.replace("sampled = false", "sampled = false\nsubsteps = 1"))
    out = tmp_path / "run1"
    assert main(["run", str(f1), "--out", str(out), "--quiet", "--no-record", "--no-figures"]) == 0
    s1 = json.loads((out / "summary.json").read_text())
    assert s1["verdict"] == "unresolved" and not s1["converged"]
    # q stuck while v is not zero: v is not dq/dt (the mismatch is the whole ΔT·v motion)
    assert s1["qv_consistency_max"] > 0.5
    assert any("substeps = 1" in w for w in s1["integration"]["warnings"])


def test_sampled_instability_is_warned_before_the_run(tmp_path, capsys):
    """The Z1-like case: planar3_joint_spiric at ΔT = 3 ms is beyond the sampled constraint
    loop's stability limit (≈ 2.6 ms): a warning before the run, an error under --strict."""
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    f = tmp_path / "dt3.toml"
    f.write_text(text.replace("dt = 0.001", "dt = 0.003"))
    out = tmp_path / "run"
    rc = main(
        [
            "run",
            str(f),
            "--out",
            str(out),
            "--quiet",
            "--no-record",
            "--no-figures",
            "--t-final",
            "0.5",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 0
    first = err.splitlines()[0]
    assert first.startswith("vddo: warning: the sampled constraint loop is unstable"), err
    assert "use dt ≤ 0.00191" in first  # the limit at the projected start, 2.39 ms
    rc = main(["run", str(f), "--out", str(tmp_path / "strict"), "--quiet", "--strict"])
    assert rc == 2 and "--strict" in capsys.readouterr().err
    assert not (tmp_path / "strict").exists()
    # at the example's 1 ms the same loop is far from its limit: no warning
    sc = scenario.load("planar3_joint_spiric")
    a = sc.simulator.analyse(sc.q0, sc.v0)
    assert a.warnings == [] and sc.simulator.dt < 0.5 * a.zoh_dt_limit
