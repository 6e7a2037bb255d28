"""Orientation terms (vddo/task/orientation.py): x, J and J̇ against central differences at
random states of several robots, near an angle of π too; the axis term's two rows."""

import numpy as np
import pinocchio as pin
import pytest

from vddo.model import Robot
from vddo.scenario.paths import examples_dir
from vddo.scenario.preflight import preflight
from vddo.task.orientation import FrameAxis, FrameOrientation, quaternion_matrix


def _rows(robot, term, q, v):
    s = robot.update(q, v)
    x, J, Jd = np.zeros(term.dim), np.zeros((term.dim, robot.nv)), np.zeros((term.dim, robot.nv))
    term.fill(s, x, J, Jd)
    return x.copy(), J.copy(), Jd.copy()


def _check(robot, term, q, v, eps=1e-6):
    """max relative error of J (columns: x along q ⊕ ε e_i) and of J̇ (J along q ⊕ ε v)."""
    m = robot.model
    _, J, Jd = _rows(robot, term, q, v)
    Jfd = np.zeros_like(J)
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = eps
        xp = _rows(robot, term, pin.integrate(m, q, e), v)[0]
        xm = _rows(robot, term, pin.integrate(m, q, -e), v)[0]
        Jfd[:, i] = (xp - xm) / (2 * eps)
    Jp = _rows(robot, term, pin.integrate(m, q, eps * v), v)[1]
    Jm = _rows(robot, term, pin.integrate(m, q, -eps * v), v)[1]
    Jdfd = (Jp - Jm) / (2 * eps)
    return (
        np.abs(J - Jfd).max() / (1 + np.abs(J).max()),
        np.abs(Jd - Jdfd).max() / (1 + np.abs(Jd).max()),
    )


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7", "planar_3dof"])
def test_orientation_jacobians_match_finite_differences(name):
    robot = Robot.load(name)
    frame = robot.tip_frames()[0]
    rng = np.random.default_rng(3)
    for _ in range(4):
        q, v = robot.random_state(rng)
        target = pin.exp3(rng.normal(size=3))
        term = FrameOrientation(robot, frame, target)
        eJ, eJd = _check(robot, term, q, v)
        assert eJ < 1e-7 and eJd < 1e-6, (eJ, eJd)


def test_orientation_near_pi():
    """3.1 rad from the target (0.04 rad from the flip of log₃): value, J and J̇ still exact."""
    robot = Robot.load("panda")
    frame = robot.tip_frames()[0]
    rng = np.random.default_rng(5)
    q, v = robot.random_state(rng)
    R = robot.update(q, 0 * v).data.oMf[robot.frame_id(frame)].rotation.copy()
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    term = FrameOrientation(robot, frame, R @ pin.exp3(-3.1 * axis))
    x = _rows(robot, term, q, v)[0]
    assert np.allclose(x, 3.1 * axis, atol=1e-12)
    eJ, eJd = _check(robot, term, q, 1e-2 * v, eps=1e-7)
    assert eJ < 1e-6 and eJd < 1e-5, (eJ, eJd)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 3e-5, 2e-3, 9.9e-3, 1.01e-2, 0.1])
def test_orientation_at_and_near_the_target(angle):
    """On target (where Pinocchio's Hlog3 is NaN) and across the series' switch at 1e-2 rad."""
    robot = Robot.load("ur5")
    frame = robot.tip_frames()[0]
    rng = np.random.default_rng(11)
    q, v = robot.random_state(rng)
    R = robot.update(q, 0 * v).data.oMf[robot.frame_id(frame)].rotation.copy()
    term = FrameOrientation(robot, frame, R @ pin.exp3(-angle * np.array([0.0, 0.6, 0.8])))
    x, _, Jd = _rows(robot, term, q, v)
    assert np.all(np.isfinite(Jd)) and abs(np.linalg.norm(x) - angle) < 1e-12
    eJ, eJd = _check(robot, term, q, v)
    assert eJ < 1e-7 and eJd < 1e-6, (eJ, eJd)


def test_quaternion_order_is_xyzw_and_unit():
    R = quaternion_matrix([0.0, 0.0, np.sin(0.5), np.cos(0.5)])  # 1 rad about z
    assert np.allclose(R, pin.exp3(np.array([0.0, 0.0, 1.0])), atol=1e-15)
    with pytest.raises(Exception, match="unit norm"):
        quaternion_matrix([0, 0, 1, 1])


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_axis_term_rows_and_jacobians(name):
    robot = Robot.load(name)
    frame = robot.tip_frames()[0]
    rng = np.random.default_rng(7)
    for u in ([0, 0, -1], [1, 1, 0], [0.2, -0.3, 0.9]):
        term = FrameAxis(robot, frame, u, "z")
        q, v = robot.random_state(rng)
        x = _rows(robot, term, q, v)[0]
        s = robot.update(q, v)
        d = s.data.oMf[term.fid].rotation[:, 2]
        un = np.asarray(u, float) / np.linalg.norm(u)
        # |x| is the sine of the angle between the axis and the direction
        assert abs(np.linalg.norm(x) - np.linalg.norm(np.cross(d, un))) < 1e-12
        assert abs(term.aligned(s) - d @ un) < 1e-12
        eJ, eJd = _check(robot, term, q, v)
        assert eJ < 1e-7 and eJd < 1e-6, (eJ, eJd)


def _ur5(constraints: str, t_final: float = 6.0):
    from vddo import scenario

    text = (examples_dir() / "ur5_vertical_orientation.toml").read_text()
    head, rest = text.split("[[constraint]]", 1)
    tail = rest[rest.index("[nullspace]") :]
    text = head + constraints + "\n" + tail.replace("t_final = 12.0", f"t_final = {t_final}")
    return scenario.loads(text, "<ur5>")


POSITION = """[[constraint]]
type = "position"
axis = "x"
target = 0.6
[[constraint]]
type = "position"
axis = "y"
target = 0.11
"""


def test_the_example_holds_the_tool_down_on_the_line():
    """examples/ur5_vertical_orientation.toml: converged, orientation error ≤ 1e-3 rad."""
    from vddo import scenario

    sc = scenario.load("ur5_vertical_orientation")
    tr = sc.run(t_final=6.0)
    s = sc.summarize(tr)
    assert s["verdict"] == "converged", s["reasons"]
    assert s["incomputable_ticks"] == 0
    k = int(2.0 / sc.simulator.dt)
    assert np.abs(tr.logs["x"][-k:, 2:5]).max() < 1e-3


def test_an_axis_along_the_direction_converges_and_against_it_is_refused():
    heading = '[[constraint]]\ntype = "angle"\naxis = "z"\nzero = "-y"\nframe_axis = "x"\n'
    down = POSITION + '[[constraint]]\ntype = "axis"\ndirection = [0.0, 0.0, -1.0]\n' + heading
    sc = _ur5(down)
    s = sc.summarize(sc.run())
    assert s["verdict"] == "converged", s["reasons"]
    up = down.replace("[0.0, 0.0, -1.0]", "[0.0, 0.0, 1.0]")
    blocking = preflight(_ur5(up)).blocking
    assert blocking and "against the direction" in blocking[0], blocking


@pytest.mark.core
@pytest.mark.parametrize("angle", [0.0, 1e-9, 2e-3, 9.9e-3, 1.01e-2, 0.7, 3.0])
def test_the_core_rows_equal_pythons(angle):
    """The compiled snapshot's orientation and axis rows (vddo/core/snapshot.hpp) against the
    Python terms at the same state, on target, across the series' switch and far from it."""
    from vddo.task import ConstraintMap, TaskState
    from vddo.task.terms import FramePosition

    robot = Robot.load("panda")
    frame = "panda_hand"
    rng = np.random.default_rng(5)
    q, v = robot.random_state(rng)
    oMf = robot.update(q, 0 * v).data.oMf
    R, R4 = (oMf[robot.frame_id(f)].rotation.copy() for f in (frame, "panda_link4"))
    u = np.array([0.0, 0.6, 0.8])
    terms = [
        FrameOrientation(robot, frame, R @ pin.exp3(-angle * u)),
        FrameAxis(robot, "panda_link4", R4 @ pin.exp3(-angle * u) @ [0.0, 0.0, 1.0], "z"),
        FramePosition(robot, frame, "z", 0.3),
    ]
    cm = ConstraintMap(robot, terms)
    a, b = TaskState(cm, backend="compiled"), TaskState(cm, backend="numpy")
    assert a.backend == "compiled" and not a._python_terms
    a.update(q, v), b.update(q, v)
    assert abs(np.linalg.norm(a.x[:3]) - angle) < 1e-12
    for k in ("x", "J", "Jd", "Z", "Zd", "Lambda_n", "Gamma_n"):
        ref = np.asarray(getattr(b, k))
        err = np.abs(np.asarray(getattr(a, k)) - ref).max() / (1 + np.abs(ref).max())
        assert err < 1e-12, f"{k}: {err:.2e}"
