"""Issue 12: any robot on the first try — automatic gains, a projected start, floating bases,
continuous joints, robots of example-robot-data no example was tuned on."""

import numpy as np
import pytest

from vddo import scenario
from vddo.cli import main
from vddo.control.gains import OMEGA_X_DT

NEW = [
    "ur10_joint_circle",
    "xarm7_joint_circle",
    "kinova_joint_circle",
    "baxter_joint_circle",
    "talos_fixed_joint_circle",
]


@pytest.mark.parametrize("name", NEW)
def test_new_robot_examples_use_automatic_gains_and_stay_within_limits(name):
    """No [constraint_controller] in the file: vddo chose K_x = ω²Λ_x(q*), D_x = 2ωΛ_x(q*)
    (the full runs' verdicts and figures are pinned in test_pins.py)."""
    import tomllib

    raw = tomllib.loads((scenario.examples_dir() / f"{name}.toml").read_text())
    assert "constraint_controller" not in raw and "q0" not in raw["simulation"]
    sc = scenario.load(name)
    assert sc.gains["mode"] == "auto" and sc.gains["omega_x_dt"] == pytest.approx(OMEGA_X_DT)
    K = sc.controller.constraint.K_x
    assert np.allclose(K, K.T) and np.linalg.eigvalsh(K).min() > 0
    s = sc.summarize(sc.run(t_final=3.0))
    assert s["max_effort_ratio"] <= 1.0 and s["joint_limit_excursion_max"] <= 1e-6
    assert s["constraint_error_final"] < 1e-3 and s["incomputable_ticks"] == 0


def test_projected_start_lies_on_the_submanifold():
    sc = scenario.load("xarm7_joint_circle")
    from vddo.task import TaskState

    x = TaskState(sc.cmap).update(sc.q0, np.zeros(sc.robot.nv)).x
    assert np.abs(x).max() < 1e-12
    assert any("projected" in n for n in sc.notes)


def test_floating_base_without_fixed_base_is_refused(tmp_path, capsys):
    f = tmp_path / "t.toml"
    text = (scenario.examples_dir() / "talos_fixed_joint_circle.toml").read_text()
    f.write_text(
        text.replace("fixed_base = true\n", "").replace(
            "base_pose = [0.0, 0.0, 1.02, 0.0, 0.0, 0.0, 1.0]\n", ""
        )
    )
    rc = main(["run", str(f), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert (
        rc == 2 and err.count("\n") == 1 and "floating base" in err and "fixed_base = true" in err
    )
    assert not (tmp_path / "o").exists()


def test_q0_for_continuous_joints_as_angles_or_pairs(tmp_path, capsys):
    text = (scenario.examples_dir() / "kinova_joint_circle.toml").read_text()
    angles = "[0.1, 2.618, 4.712, 0.0, 2.618, 0.0]"
    f = tmp_path / "a.toml"
    f.write_text(text.replace("t_final = 10.0", f"t_final = 10.0\nq0 = {angles}"))
    sc = scenario.load(f)
    assert sc.q0.shape == (9,) and np.allclose(sc.q0[:2], [np.cos(0.1), np.sin(0.1)])
    f.write_text(text.replace("t_final = 10.0", "t_final = 10.0\nq0 = [0.0, 1.0]"))
    rc = main(["run", str(f), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "j2s6s200_joint_1 q[0:2] (cos, sin)" in err and "nv = 6 angles" in err


def test_frameless_terms_use_the_longest_chains_tip(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        """
name = "ur10_tip"
[robot]
name = "ur10"
q_default = [0.0, -1.2, 1.5, -1.9, -1.5708, 0.0]
[[constraint]]
type = "position"
axis = "x"
target = 0.6
[[constraint]]
type = "joints"
joints = ["shoulder_lift_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
[nullspace]
type = "phase"
coordinate = { type = "joint", joint = "shoulder_pan_joint" }
[orbit]
type = "circle"
alpha_theta = 2.0
alpha_omega = 1.0
[law]
type = "zda"
[simulation]
t_final = 1.0
"""
    )
    sc = scenario.load(f)
    assert sc.cmap.terms[0].name.startswith("tool0.x")
    assert any("tool0" in n and "longest chain" in n for n in sc.notes)


def test_energy_law_from_a_period(tmp_path):
    """period = T instead of k_n: on planar_3dof with q2 = q3 = 0, Λ_n = M₁₁ is the same along
    the submanifold, so the null-space motion is harmonic and its period must be T; the
    default d_n = Λ_n/(H_d T) brings H to H_d. (With the default q_d = q* = q0 the start would be
    the potential's minimum at rest, an equilibrium of the law: q_d is given here.)"""
    from vddo.reproduce.garofalo import period

    f = tmp_path / "p.toml"
    f.write_text(
        """
name = "period"
[robot]
name = "planar_3dof"
[[constraint]]
type = "joints"
joints = ["joint2", "joint3"]
targets = [0.0, 0.0]
[nullspace]
type = "energy"
potential = "joint"
period = 3.0
H_d = 1.0
q_d = [0.0, 0.0, 0.0]
[simulation]
dt = 0.002
t_final = 30.0
sampled = false
q0 = [0.4, 0.0, 0.0]
"""
    )
    sc = scenario.load(f)
    tr = sc.run()
    s = sc.summarize(tr)
    assert abs(period(tr.t_ticks, tr.q[:-1, 0]) - 3.0) < 3e-3
    assert s["energy_error_relative"] < 1e-3 and s["verdict"] == "converged", s["reasons"]
    assert any("from period = 3 s" in n for n in sc.notes)
