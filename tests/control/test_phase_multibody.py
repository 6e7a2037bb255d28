import numpy as np
import pinocchio as pin
import pytest

from vddo import scenario
from vddo.control.nullspace import PhaseNullSpaceLaw
from vddo.phase.laws import VDDO, Gain
from vddo.phase.orbits import SuperEllipse
from vddo.task import ConstraintMap, FramePlanarAngle, FramePosition, TaskState

SCEN = [
    "planar3_joint_spiric",
    "planar3_cartesian_superellipse",
    "double_pendulum_per_joint",
    "panda_line_circle",
]


@pytest.mark.parametrize("name", SCEN + [s + "_holds" for s in SCEN])
def test_scenarios_reach_orbit(name):
    sc = scenario.load(name)
    tr = sc.run()
    s = sc.summarize(tr)
    assert s["verdict"] == "converged", s
    assert s["incomputable_ticks"] == 0
    assert s["orbit_rmse"] <= 0.01, s
    assert s["constraint_error_final"] is None or s["constraint_error_final"] <= 1e-3, s


def test_holds_restart():
    sc = scenario.load("planar3_joint_spiric_holds")
    tr = sc.run()
    t, xi = tr.t_ticks, np.abs(tr.logs["xi"])
    for h in sc.simulator.plant.holds:
        during = (t > h.t_start + 0.1) & (t < h.t_end)
        assert np.abs(tr.v[:-1][during]).max() < 1e-3  # stopped within 0.1 s of the grab
        nxt = min(
            [g.t_start for g in sc.simulator.plant.holds if g.t_start > h.t_end], default=t[-1]
        )
        before_next = (t > nxt - 0.3) & (t < nxt)
        assert xi[before_next].max() < 0.02  # back on the orbit before the next hold


def test_vddo_on_superellipse_reports_incomputable(tmp_path):
    text = (scenario.examples_dir() / "planar3_cartesian_superellipse.toml").read_text()
    text = text.replace('type = "zda"', 'type = "vddo"').replace("w_F = 0.01\n", "")
    text = text.replace("u0 = 5.0\n", "")
    (tmp_path / "vddo.toml").write_text(text)
    sc = scenario.load(tmp_path / "vddo.toml")
    tr = sc.run(t_final=3.0)
    assert tr.incomputable_ticks > 0
    assert np.all(np.isfinite(tr.tau))


def test_sigma_and_nullspace_resolution(robots, rng):
    r = robots["planar_3dof"]
    cm = ConstraintMap(r, [FramePosition(r, "ee", "x", 0.85), FramePlanarAngle(r, "ee", np.pi / 2)])
    coord = FramePosition(r, "ee", "z", 0.0)
    law = PhaseNullSpaceLaw(r, coord, VDDO(SuperEllipse(4.0), Gain(10.0)))
    ts = TaskState(cm)
    d = r.model.createData()
    # a state on the submanifold with a tangent velocity: solve IK by Newton on x(q) = 0
    q = np.array([0.75, 0.9, -0.1])
    for _ in range(50):
        ts.update(q, np.zeros(3))
        q = q - np.linalg.pinv(ts.J) @ ts.x
    ts.update(q, np.zeros(3))
    v = 0.7 * ts.Z
    ts.update(q, v)
    tau_n = law.tau_n(ts)
    sig = law._log["sigma"]
    # σ against finite differences of s along Z
    e = 1e-6
    s_of = lambda qq: r.update(qq, np.zeros(3)).frame_position(r.frame_id("ee"))[2]  # noqa: E731
    np.testing.assert_allclose(sig, (s_of(q + e * ts.Z) - s_of(q - e * ts.Z)) / (2 * e), rtol=1e-6)
    tau = ts.N * tau_n
    # with τ_x = 0 the null-space torque alone must give s̈ = u (ẋ = 0 here)
    a = pin.aba(r.model, d, q, v, tau + ts.J.T @ (ts.J_pinv_M.T @ ts.g + ts.Gamma_xn * ts.nu))
    pin.forwardKinematics(r.model, d, q, v, a)
    sdd = pin.getFrameClassicalAcceleration(
        r.model, d, r.frame_id("ee"), pin.LOCAL_WORLD_ALIGNED
    ).linear[2]
    np.testing.assert_allclose(sdd, law._log["u"], rtol=1e-8, atol=1e-8)
