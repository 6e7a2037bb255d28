"""Issue 21, the model layer: postures a first try can trust.

- the automatic q_default (neutral, or the SRDF posture) lies inside the joint limits, and a
  note says which joints were moved;
- ``fixed_base = true`` on a robot whose root is already fixed is a note, not an error;
- a joint that moves only massless bodies (a zero column of M) is locked at q_default, with a
  note naming it, instead of a refused robot.
"""

from os.path import join

import numpy as np
import pinocchio as pin
import pytest

from vddo.cli.commands import main
from vddo.exceptions import RobotError
from vddo.model import Robot
from vddo.model.postures import MARGIN
from vddo.model.resources import erd_model


def _outside(robot):
    m, q = robot.model, robot.q_default
    out = []
    for j in range(1, m.njoints):
        if m.nqs[j] == 1:
            i = m.idx_qs[j]
            lo, hi = m.lowerPositionLimit[i], m.upperPositionLimit[i]
            if np.isfinite(lo) and np.isfinite(hi) and not lo <= q[i] <= hi:
                out.append(m.names[j])
    return out


def _mass_matrix(robot):
    M = pin.crba(robot.model, robot.model.createData(), robot.q_default)
    return np.triu(M) + np.triu(M, 1).T


# ------------------------------------------------------------------ q_default inside the limits
def test_allegro_thumb_default_is_moved_inside_its_limits_and_the_rest_kept():
    r = Robot.load("allegro_right_hand")
    m = r.model
    i = r.joint_q_index("joint_12.0")
    lo, hi = m.lowerPositionLimit[i], m.upperPositionLimit[i]
    assert (lo, hi) == pytest.approx((0.263, 1.396), abs=1e-3)
    assert r.q_default[i] == pytest.approx(lo + MARGIN * (hi - lo))
    assert _outside(r) == []
    others = np.delete(r.q_default, i)  # the neutral pose everywhere else
    assert np.array_equal(others, np.delete(pin.neutral(m), i))
    (note,) = [n for n in r.notes if "moved into the limits" in n]
    assert "neutral pose" in note and "joint_12.0" in note and "joint_13.0" not in note


def test_inspect_says_the_default_was_moved(capsys):
    assert main(["inspect", "allegro_right_hand"]) == 0
    out = capsys.readouterr().out
    assert "q_default: neutral pose moved into the limits for joints joint_12.0" in out


@pytest.mark.parametrize("name", ["laikago", "simple_humanoid", "tiago", "icub"])
def test_automatic_defaults_of_example_robots_lie_inside_their_limits(name):
    r = Robot.load(name, fixed_base=name in ("laikago", "simple_humanoid", "icub"))
    assert _outside(r) == []


def test_a_default_on_a_bound_is_moved_just_inside():
    """Z1's gripper: neutral 0 is its upper bound; held there, the first transient crosses it."""
    r = Robot.load("z1")
    i = r.joint_q_index("jointGripper")
    lo, hi = r.model.lowerPositionLimit[i], r.model.upperPositionLimit[i]
    assert hi == 0 and r.q_default[i] == pytest.approx(hi - MARGIN * (hi - lo))
    _, posture = erd_model("z1")  # its SRDF posture, as example-robot-data gives it
    assert np.array_equal(np.delete(r.q_default, i), np.delete(posture, i))  # the rest kept
    assert any("jointGripper (0 → -0.01571)" in n for n in r.notes)


def test_a_reference_posture_a_whole_turn_away_is_turned_not_clipped():
    """Kinova's SRDF puts joint 3 at −π/2, limited to [0.33, 5.95]: 3π/2 is the same posture."""
    r = Robot.load("kinova")
    i = r.joint_q_index("j2s6s200_joint_3")
    assert r.q_default[i] == pytest.approx(-np.pi / 2 + 2 * np.pi, abs=1e-3)
    assert any("reference posture (SRDF)" in n and "j2s6s200_joint_3" in n for n in r.notes)


def test_a_default_the_user_gives_is_kept_as_given():
    n = Robot.load("allegro_right_hand").nq
    r = Robot.load("allegro_right_hand", q_default=np.zeros(n))
    assert np.array_equal(r.q_default, np.zeros(n))
    assert not any("moved into the limits" in x for x in r.notes)


# ------------------------------------------------------------------ fixed_base on a fixed root
def _icub_urdf():
    from example_robot_data import robots_loader as rl

    L = rl.ROBOTS["icub"]
    df = join(L.path, L.urdf_subpath, L.urdf_filename)
    return join(L.model_path or rl.getModelPath(df), df)


def test_icub_urdf_with_fixed_base_loads_with_a_note():
    """iCub's URDF itself has a fixed root (example-robot-data adds the free flyer)."""
    plain = Robot.load(_icub_urdf())
    fixed = Robot.load(_icub_urdf(), fixed_base=True)
    assert not fixed.floating_base and fixed.nv == plain.nv > 0
    assert np.array_equal(fixed.q_default, plain.q_default)
    assert any("fixed_base = true" in n and "already fixed" in n for n in fixed.notes)
    assert not any("already fixed" in n for n in plain.notes)


def test_inspect_a_fixed_root_with_fixed_base_says_so(capsys):
    assert main(["inspect", _icub_urdf(), "--fixed-base"]) == 0
    out = capsys.readouterr().out
    assert "note: robot 'icub': fixed_base = true" in out and "already fixed" in out


def test_base_pose_on_a_fixed_root_is_one_error():
    with pytest.raises(RobotError, match=r"already fixed.*drop base_pose"):
        Robot.load("ur5", fixed_base=True, base_pose=[0, 0, 1, 0, 0, 0, 1])


def test_a_floating_base_error_names_the_scenario_key_and_the_inspect_flag(capsys):
    assert main(["inspect", "solo12"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vddo: error: ")
    assert "[robot] fixed_base = true" in err and "--fixed-base" in err


# ------------------------------------------------------------------ massless joints
def test_bravo7_gripper_fingers_are_locked_with_a_note():
    r = Robot.load("bravo7_gripper")
    fingers = ["bravo_finger1_joint", "bravo_finger2_joint"]
    assert r.massless_joints == fingers and r.nv == 6
    assert not set(fingers) & set(r.joint_names)
    assert np.linalg.eigvalsh(_mass_matrix(r)).min() > 0
    (note,) = [n for n in r.notes if "massless" in n]
    assert all(f in note for f in fingers) and "locked at q_default" in note
    with pytest.raises(RobotError, match="is locked at q_default, as it moves no mass"):
        r.joint_id("bravo_finger1_joint")
    geom = r.visual_model(light=True)  # the meshes follow the reduced model
    assert geom.ngeoms > 0 and max(g.parentJoint for g in geom.geometryObjects) < r.model.njoints


def test_romeo_hands_are_locked_and_its_mass_matrix_is_invertible():
    r = Robot.load("romeo", fixed_base=True)
    assert "LHand" in r.massless_joints and "RThumb3" in r.massless_joints
    assert "LKneePitch" in r.joint_names and "LKneePitch" not in r.massless_joints
    assert np.linalg.eigvalsh(_mass_matrix(r)).min() > 0


def test_icub_neck_whose_head_is_a_point_mass_is_locked_one_joint_with_a_note():
    """iCub's head is a point mass on its neck: neck roll and yaw together turn it about the
    line through it, moving nothing — M is singular though no column is zero."""
    r = Robot.load("icub", fixed_base=True)
    assert r.massless_joints == ["neck_yaw"] and "neck_roll" in r.joint_names
    assert np.linalg.eigvalsh(_mass_matrix(r)).min() > 1e-6
    (note,) = [n for n in r.notes if "singular" in n]
    assert "neck_yaw = 0" in note


COAXIAL = """<robot name="coaxial"><link name="a"/><link name="b"/>
<link name="c"><inertial><mass value="1"/><origin xyz="0.2 0 0"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="ja" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
<joint name="jb" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint></robot>"""


def test_two_coaxial_joints_across_a_massless_link_keep_one(tmp_path):
    """ja and jb turn the same body about the same axis: M = [[I, I], [I, I]], no zero column;
    the deeper one is locked and ja moves the body alone."""
    f = tmp_path / "coaxial.urdf"
    f.write_text(COAXIAL)
    r = Robot.load(f)
    assert r.joint_names == ["ja"] and r.massless_joints == ["jb"]
    assert _mass_matrix(r)[0, 0] == pytest.approx(0.01 + 1 * 0.2**2)
    assert any("singular" in n and "locked jb" in n for n in r.notes)


LINK = """<link name="{n}"><inertial><mass value="1"/><origin xyz="0 0 0.25"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>"""

HAND = f"""<?xml version="1.0"?>
<robot name="hand">
  <link name="base"/>
  {LINK.format(n="l1")}
  {LINK.format(n="l2")}
  <link name="finger"/>
  <link name="nail"/>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="50" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="5"/></joint>
  <joint name="finger_joint" type="revolute"><parent link="l2"/><child link="finger"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="0.1" upper="0.5" effort="5" velocity="5"/></joint>
  <joint name="nail_joint" type="continuous"><parent link="finger"/><child link="nail"/>
    <origin xyz="0 0 0.05"/><axis xyz="1 0 0"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="nail"/><child link="tip"/>
    <origin xyz="0 0 0.02"/></joint>
</robot>
"""


def _hand(tmp_path):
    f = tmp_path / "hand.urdf"
    f.write_text(HAND)
    return f


def _tip_as_in_the_full_model(r, f, values):
    """Whether the tip of the reduced robot at its q_default is where the full model puts it
    with the locked joints at ``values`` (a continuous joint's as an angle)."""
    full = pin.buildModelFromUrdf(str(f))
    q = pin.neutral(full)
    for name in ("j1", "j2"):
        q[full.idx_qs[full.getJointId(name)]] = r.q_default[r.joint_q_index(name)]
    for name, x in values.items():
        j = full.getJointId(name)
        i = full.idx_qs[j]
        q[i : i + full.nqs[j]] = (np.cos(x), np.sin(x)) if full.nqs[j] == 2 else x
    d, rd = full.createData(), r.model.createData()
    pin.framesForwardKinematics(full, d, q)
    pin.framesForwardKinematics(r.model, rd, r.q_default)
    a = rd.oMf[r.model.getFrameId("tip")].translation
    return np.allclose(a, d.oMf[full.getFrameId("tip")].translation, atol=1e-12)


def test_a_urdf_with_a_massless_finger_locks_it_at_its_default_inside_the_limits(tmp_path):
    f = _hand(tmp_path)
    r = Robot.load(f)
    assert r.joint_names == ["j1", "j2"] and r.massless_joints == ["finger_joint", "nail_joint"]
    home = 0.1 + MARGIN * 0.4  # neutral 0 is below the finger's limits: moved in, then locked
    assert _tip_as_in_the_full_model(r, f, {"finger_joint": home, "nail_joint": 0.0})
    assert not _tip_as_in_the_full_model(r, f, {"finger_joint": 0.0, "nail_joint": 0.0})
    (note,) = [n for n in r.notes if "massless" in n]
    assert "finger_joint, nail_joint" in note and f"finger_joint = {home:.4g}" in note
    assert np.linalg.eigvalsh(_mass_matrix(r)).min() > 0
    geom = r.visual_model()  # the continuous joint's angle rebuilds the same reduction
    assert max((g.parentJoint for g in geom.geometryObjects), default=0) < r.model.njoints


def test_q_default_may_be_given_for_the_model_before_or_after_the_massless_locks(tmp_path):
    f = _hand(tmp_path)
    before = Robot.load(f, q_default=[0.3, -0.2, 0.4, 0.0, 1.0])  # nq 5: nail as (cos, sin)
    assert np.array_equal(before.q_default, [0.3, -0.2])
    assert _tip_as_in_the_full_model(before, f, {"finger_joint": 0.4, "nail_joint": np.pi / 2})
    after = Robot.load(f, q_default=[0.3, -0.2])
    assert np.array_equal(after.q_default, [0.3, -0.2])
    assert _tip_as_in_the_full_model(after, f, {"finger_joint": 0.104, "nail_joint": 0.0})
    with pytest.raises(RobotError, match="q_default has 3 entries"):
        Robot.load(f, q_default=[0.3, -0.2, 0.4])


def test_a_robot_whose_joints_all_move_nothing_is_one_error(tmp_path, capsys):
    f = tmp_path / "ghost.urdf"
    f.write_text(
        '<robot name="ghost"><link name="a"/><link name="b"/>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    assert main(["inspect", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no degree of freedom left" in err
    assert "'j'" in err and "massless" in err


def test_a_run_on_the_hand_prints_what_loading_chose(tmp_path, capsys):
    """The notes reach ``vddo run``'s output, and the run goes (it was refused: M singular)."""
    _hand(tmp_path)
    (tmp_path / "s.toml").write_text(
        '[robot]\nurdf = "hand.urdf"\nfixed_base = true\n'
        '[[constraint]]\ntype = "joints"\njoints = "*"\nexcept = ["j1"]\n'
        '[nullspace]\ntype = "phase"\ncoordinate = { type = "joint", joint = "j1" }\n'
        '[orbit]\ntype = "circle"\n[law]\ntype = "zda"\n[simulation]\nt_final = 0.2\n'
    )
    out = tmp_path / "o"
    rc = main(
        [
            "run",
            str(tmp_path / "s.toml"),
            "--out",
            str(out),
            "--quiet",
            "--no-record",
            "--no-figures",
        ]
    )
    said = capsys.readouterr().out
    assert rc == 0 and (out / "summary.json").is_file()
    assert "vddo: robot 'hand': fixed_base = true" in said
    assert "q_default: neutral pose moved into the limits for joints finger_joint" in said
    assert "joints finger_joint, nail_joint move only massless bodies" in said
