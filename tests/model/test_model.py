import numpy as np
import pinocchio as pin
import pytest

from vddo import ConfigError, Robot, RobotError

from conftest import ROBOTS


@pytest.mark.parametrize("name", ROBOTS)
def test_dynamics_terms(robots, rng, name):
    r = robots[name]
    d = r.model.createData()
    for _ in range(5):
        q, v = r.random_state(rng)
        s = r.update(q, v)
        M, C = s.M.copy(), s.C.copy()
        assert np.allclose(M, M.T, atol=0)
        assert np.linalg.eigvalsh(M).min() > 0
        np.testing.assert_allclose(s.h, pin.rnea(r.model, d, q, v, np.zeros(r.nv)), atol=1e-10)
        # Ṁ along v by central differences; Ṁ − 2C skew-symmetric
        eps = 1e-6
        Mp = r.update(pin.integrate(r.model, q, eps * v), v).M.copy()
        Mm = r.update(pin.integrate(r.model, q, -eps * v), v).M.copy()
        Md = (Mp - Mm) / (2 * eps)
        S = Md - 2 * C
        assert np.abs(S + S.T).max() < 1e-6 * (1 + np.abs(Md).max())


def test_locked_panda_has_seven_dof(robots):
    assert robots["panda"].nv == 7 and robots["panda"].nq == 7


def test_vertical_1dof_inertia(robots):
    s = robots["vertical_1dof"].update(np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(s.M[0, 0], 0.5 * (3 * 0.015**2 + 0.3**2) / 12 + 0.5 * 0.15**2)
    assert s.g[0] == 0.0


def test_planar_tool_angle_and_tip(robots):
    r = robots["planar_3dof"]
    s = r.update(np.array([0.0, 0.0, np.pi / 2]), np.zeros(3))
    np.testing.assert_allclose(s.frame_position(r.frame_id("ee")), [0.3, 0.0, 1.85], atol=1e-12)


def test_bad_inputs(tmp_path, robots):
    with pytest.raises(RobotError, match="does not exist"):
        Robot.load(str(tmp_path / "missing.urdf"))
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(RobotError, match="malformed"):
        Robot.load(str(bad))
    with pytest.raises(RobotError, match="planar_3dof"):
        Robot.load("no_such_robot")
    with pytest.raises(RobotError, match="joint1"):
        robots["planar_3dof"].joint_id("elbow")
    with pytest.raises(RobotError, match="ee"):
        robots["planar_3dof"].frame_id("tool")
    with pytest.raises(RobotError, match="cannot lock unknown joint 'nope'"):
        Robot.load("ur5", locked_joints={"nope": 0.0})
    with pytest.raises(ConfigError, match="nq = 3"):
        robots["planar_3dof"].check_q([0.0, 0.0])
