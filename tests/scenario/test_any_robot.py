"""Issue 12: any robot on the first try — automatic gains, a projected start, floating bases,
continuous joints, robots of example-robot-data no example was tuned on."""

import json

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


def test_automatic_gains_settle_each_row_like_the_chosen_pair():
    """At q* the linearised constraint dynamics are Λ_x⁻¹K_x = ω²I, Λ_x⁻¹D_x = 2ζωI."""
    from vddo.task import TaskState

    sc = scenario.load("ur10_joint_circle")
    L = TaskState(sc.cmap).update(sc.q0, np.zeros(sc.robot.nv)).Lambda_x
    w = sc.gains["omega_x"]
    c = sc.controller.constraint
    assert np.allclose(np.linalg.solve(L, c.K_x), w**2 * np.eye(sc.cmap.m))
    assert np.allclose(np.linalg.solve(L, c.D_x), 2 * w * np.eye(sc.cmap.m))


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


def test_phase_law_defaults_scale_with_the_orbit():
    from vddo.phase.laws import default_K_omega, orbit_acceleration

    sc = scenario.load("ur10_joint_circle")
    law = sc.controller.nullspace.law
    orbit = law.orbit
    assert law.gain.K_omega == default_K_omega(orbit) == 20 * 2.0 / 1.0
    assert law.u0 == orbit_acceleration(orbit) == 2.0  # α_θ/α_ω² [rad/s²]


def test_summary_reports_the_gains(tmp_path):
    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                "ur10_joint_circle",
                "--t-final",
                "0.2",
                "--quiet",
                "--no-record",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert s["gains"]["mode"] == "auto" and s["gains"]["omega_x"] == pytest.approx(
        OMEGA_X_DT / 0.001
    )


def test_inspect_lists_joints_frames_and_gains(capsys):
    assert main(["inspect", "kinova"]) == 0
    out = capsys.readouterr().out
    assert "nq = 9, nv = 6" in out and "RUBZ" in out and "(cos, sin)" in out
    assert "likely end effectors first: j2s6s200_link_finger_tip_2" in out
    assert main(["inspect", "--scenario", "ur10_joint_circle"]) == 0
    out = capsys.readouterr().out
    assert f"automatic gains: ω_x = {OMEGA_X_DT / 0.001:g} rad/s" in out and "Λ_x diagonal" in out
    assert main(["inspect", "talos"]) == 2 and "fixed_base" in capsys.readouterr().err
    assert main(["inspect", "talos", "--fixed-base"]) == 0 and "nv = 32" in capsys.readouterr().out


def test_check_reports_or_blocks(tmp_path, capsys):
    assert main(["check", "ur10_joint_circle"]) == 0
    out = capsys.readouterr().out
    assert "ok: nothing blocks a run" in out and "along the orbit's range" in out
    # an orbit wider than the joint can go: the projection cannot reach it
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    f = tmp_path / "slow.toml"
    f.write_text(text.replace("dt = 0.001", "dt = 0.003"))
    assert main(["check", str(f)]) == 0
    assert "sampled constraint loop is unstable" in capsys.readouterr().err
    # a start the projection cannot reach (a joint offset outside what the robot's map allows:
    # two rows on one joint with different targets) blocks, exit 2 with one line
    h = tmp_path / "clash.toml"
    h.write_text(text.replace('joint = "joint3"\ntarget = 0.0', 'joint = "joint2"\ntarget = 0.5'))
    rc = main(["check", str(h)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("vddo: error:") and err.count("\n") == 1, err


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


def _mesh_robot(tmp_path):
    from vddo.model import urdf_dir

    s = (urdf_dir() / "planar_3dof.urdf").read_text()
    s = s.replace(
        '<link name="link1">',
        '<link name="link1">\n    <visual><geometry><mesh filename="package://armpkg/meshes/l1.stl"/>'
        "</geometry></visual>",
        1,
    )
    (tmp_path / "arm.urdf").write_text(s)
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    return text.replace('name = "planar_3dof"', 'urdf = "arm.urdf"')


STL = (
    "solid c\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\n"
    "endloop\nendfacet\nendsolid c\n"
)


def test_missing_mesh_is_a_warning_and_a_plain_box(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(_mesh_robot(tmp_path))
    out = tmp_path / "run"
    rc = main(["run", str(tmp_path / "s.toml"), "--t-final", "0.3", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert (
        rc == 0 and "mesh 'package://armpkg/meshes/l1.stl' not found: drawn as a plain box" in err
    )
    assert (out / "recording.html").stat().st_size > 10_000


def test_package_meshes_resolve_from_package_dirs_and_ancestors(tmp_path, capsys):
    from vddo.model.resources import resolve_mesh

    text = _mesh_robot(tmp_path)
    (tmp_path / "meshes" / "armpkg" / "meshes").mkdir(parents=True)
    (tmp_path / "meshes" / "armpkg" / "meshes" / "l1.stl").write_text(STL)
    (tmp_path / "s.toml").write_text(
        text.replace('urdf = "arm.urdf"', 'urdf = "arm.urdf"\npackage_dirs = ["meshes"]')
    )
    rc = main(
        [
            "run",
            str(tmp_path / "s.toml"),
            "--t-final",
            "0.3",
            "--quiet",
            "--out",
            str(tmp_path / "r"),
        ]
    )
    assert rc == 0 and "not found" not in capsys.readouterr().err
    # the ROS convention: the URDF inside its package, package://armpkg/... = that folder
    pkg = tmp_path / "armpkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "l1.stl").write_text(STL)
    (pkg / "urdf" / "arm.urdf").write_text((tmp_path / "arm.urdf").read_text())
    found = resolve_mesh("package://armpkg/meshes/l1.stl", pkg / "urdf" / "arm.urdf", [])
    assert found == pkg / "meshes" / "l1.stl"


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


def test_mimic_joints_noted_or_built_as_pinocchio_mimics(tmp_path):
    import vddo
    from vddo.model import urdf_dir

    s = (urdf_dir() / "planar_3dof.urdf").read_text()
    j = s.index("</joint>", s.index('<joint name="joint3"'))
    s = s[:j] + '  <mimic joint="joint2" multiplier="1.0" offset="0.0"/>\n  ' + s[j:]
    f = tmp_path / "mimic.urdf"
    f.write_text(s)
    free = vddo.Robot.load(f)
    assert free.nv == 3 and any("mimic joints joint3" in n for n in free.notes)
    tied = vddo.Robot.load(f, mimic=True)
    assert tied.nv == 2 and tied.notes == []
    assert tied.model.joints[3].shortname() == "JointModelMimic"
