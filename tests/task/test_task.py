"""TaskState: its identities and Jacobians at random states, Z through rank loss, bad terms, and the
compiled core equal to the NumPy reference."""

import numpy as np
import pinocchio as pin
import pytest

from vddo import ConfigError, NotSupportedError, Robot, RobotError, SingularityError, scenario
from vddo.task import (
    ConstraintMap,
    FrameAxis,
    FrameOrientation,
    FramePlanarAngle,
    FramePosition,
    JointOffset,
    TaskState,
    UserTerm,
    check_user_term,
)

from conftest import COMPILED


def _panda_terms(r):
    """The panda_line_circle example's constraints (hand on a vertical line, joint 3 held)."""
    return scenario.load("panda_line_circle").cmap.terms


CASES = {
    "planar_joint": ("planar_3dof", lambda r: [JointOffset(r, "joint2"), JointOffset(r, "joint3")]),
    "planar_cartesian": (
        "planar_3dof",
        lambda r: [FramePosition(r, "ee", "x", 0.85), FramePlanarAngle(r, "ee", np.pi / 2)],
    ),
    "ur5": (
        "ur5",
        lambda r: [
            FramePosition(r, "tool0", "x", 0.3),
            FramePosition(r, "tool0", "y", 0.1),
            FramePosition(r, "tool0", "z", 0.4),
            FramePlanarAngle(r, "tool0", 0.0, "z", "x", "x"),
            JointOffset(r, "shoulder_pan_joint", 0.2),
        ],
    ),
    "panda": ("panda", _panda_terms),
    "ur5_orientation": (
        "ur5",
        lambda r: [
            FramePosition(r, "tool0", "x", 0.3),
            FramePosition(r, "tool0", "y", 0.1),
            FrameOrientation(r, "tool0", pin.exp3(np.array([0.3, -1.1, 0.7]))),
        ],
    ),
    "panda_axis": (
        "panda",
        lambda r: [
            *(FramePosition(r, "panda_hand", k, 0.2) for k in ("x", "y", "z")),
            FrameAxis(r, "panda_hand", (0.0, 0.6, -0.8), "z"),
            JointOffset(r, "panda_joint1", 0.1),
        ],
    ),
    "continuous": ("double_pendulum_continuous", lambda r: [JointOffset(r, "joint2", 0.3)]),
}


def _states(r, rng, k=6):
    out = []
    while len(out) < k:
        q, v = r.random_state(rng)
        out.append((q, v))
    return out


@pytest.fixture(params=list(CASES))
def case(request, robots):
    name, terms = CASES[request.param]
    r = robots[name]
    return r, ConstraintMap(r, terms(r))


def _update(ts, q, v):
    try:
        return ts.update(q, v)
    except SingularityError:
        return None


@pytest.mark.parametrize("backend", [COMPILED, "numpy"])
def test_identities(case, rng, backend):
    r, cm = case
    ts = TaskState(cm, backend=backend)
    d = r.model.createData()
    n = r.nv
    checked = 0
    for q, v in _states(r, rng, 8):
        if _update(ts, q, v) is None:
            continue
        checked += 1
        M, C = ts.rs.M, ts.rs.C
        s = max(1.0, np.abs(M).max(), np.abs(ts.Lambda_x).max())
        assert np.abs(ts.J @ ts.Z).max() < 1e-12 * np.abs(ts.J).max() * 10
        assert abs(np.linalg.norm(ts.Z) - 1) < 1e-14
        assert np.abs(ts.J @ ts.Minv @ ts.N).max() < 1e-10 * s
        assert np.abs(ts.J_N @ ts.J_N_inv - np.eye(n)).max() < 1e-10 * s
        L = ts.J_N_inv.T @ M @ ts.J_N_inv
        np.testing.assert_allclose(L[:-1, :-1], ts.Lambda_x, atol=1e-9 * s)
        np.testing.assert_allclose(L[-1, -1], ts.Lambda_n, rtol=1e-12)
        assert np.abs(L[:-1, -1]).max() < 1e-9 * s
        KE = 0.5 * v @ M @ v
        np.testing.assert_allclose(
            0.5 * ts.xd @ ts.Lambda_x @ ts.xd + 0.5 * ts.Lambda_n * ts.nu**2, KE, rtol=1e-9
        )
        # G12–G14 with an arbitrary τ reproduce pin.aba
        tau = rng.normal(size=n)
        a = pin.aba(r.model, d, q, v, tau)
        xdd, nud = ts.extended_accelerations(tau)
        np.testing.assert_allclose(xdd, ts.J @ a + ts.Jd @ v, atol=1e-8 * (1 + np.abs(xdd).max()))
        # ν̇ = N a + Ṅ v, Ṅ by central differences along the motion
        e = 1e-6
        Np = TaskState(cm).update(pin.integrate(r.model, q, e * v), v + e * a).N
        Nm = TaskState(cm).update(pin.integrate(r.model, q, -e * v), v - e * a).N
        Nd = (Np - Nm) / (2 * e)
        np.testing.assert_allclose(nud, ts.N @ a + Nd @ v, rtol=1e-5, atol=1e-5)
        # Γ_n = Z(CZᵀ + MŻᵀ) equals Λ_n(N M⁻¹ C − Ṅ)Zᵀ (G footnote 6)
        np.testing.assert_allclose(
            ts.Gamma_n, ts.Lambda_n * (ts.N @ ts.Minv @ C - Nd) @ ts.Z, rtol=1e-5, atol=1e-6
        )
        # Γ_nx = −Γ_xnᵀ directly from its definition Λ_n(N M⁻¹C − Ṅ)J^{+M}
        Gnx = ts.Lambda_n * (ts.N @ ts.Minv @ C - Nd) @ ts.J_pinv_M
        np.testing.assert_allclose(Gnx, ts.Gamma_nx, rtol=1e-5, atol=1e-5 * s)
    assert checked >= 4


def test_jacobians_against_finite_differences(case, rng):
    r, cm = case
    for t in cm.terms:
        assert check_user_term(r, t, samples=4) < 1e-6
    ts = TaskState(cm)
    for q, v in _states(r, rng, 4):
        if _update(ts, q, v) is None:
            continue
        Z, Zd = ts.Z.copy(), ts.Zd.copy()
        e = 1e-6
        zp = TaskState(cm).update(pin.integrate(r.model, q, e * v), v).Z
        zm = TaskState(cm).update(pin.integrate(r.model, q, -e * v), v).Z
        np.testing.assert_allclose(Zd, (zp - zm) / (2 * e), atol=1e-6 * (1 + np.abs(Zd).max()))
        np.testing.assert_allclose(Z, TaskState(cm).update(q, v).Z)


def test_classical_jdot_of_world_position(robots, rng):
    r = robots["ur5"]
    fid = r.frame_id("tool0")
    d = r.model.createData()
    q, v = r.random_state(rng)
    s = r.update(q, v)
    pin.forwardKinematics(r.model, d, q, v, np.zeros(r.nv))
    acc = pin.getFrameClassicalAcceleration(r.model, d, fid, pin.LOCAL_WORLD_ALIGNED).linear
    np.testing.assert_allclose(s.frame_jacobian_dot(fid)[:3] @ v, acc, atol=1e-10)


def test_z_continuous_and_rank_loss(robots):
    r = robots["planar_3dof"]
    cm = ConstraintMap(r, [FramePosition(r, "ee", "x", 0.5), FramePosition(r, "ee", "z", 1.5)])
    ts = TaskState(cm)
    prev = None
    for s in np.linspace(0, 1, 200):
        q = np.array([0.2 + s, 1.0 - 0.5 * s, -0.7 + 0.2 * s])
        z = ts.update(q, np.zeros(3)).Z.copy()
        if prev is not None:
            assert z @ prev > 0.99
        prev = z
    with pytest.raises(SingularityError, match="lost rank"):
        ts.update(np.zeros(3), np.zeros(3))  # stretched straight up


def test_unsupported_and_bad_constraints(robots):
    r = robots["ur5"]
    with pytest.raises(NotSupportedError, match="only"):
        ConstraintMap(r, [JointOffset(r, "elbow_joint")])
    with pytest.raises(ConfigError, match="no null space"):
        ConstraintMap(
            robots["planar_3dof"],
            [JointOffset(robots["planar_3dof"], j) for j in ("joint1", "joint2", "joint3")],
        )
    with pytest.raises(ConfigError, match="axis"):
        FramePosition(r, "tool0", "w")


def test_user_term_checker(robots):
    r = robots["planar_3dof"]
    good = UserTerm(
        1, lambda q: [q[1] ** 2], lambda q: [[0, 2 * q[1], 0]], Jdot_v=lambda q, v: [2 * v[1] ** 2]
    )
    assert check_user_term(r, good) < 1e-6
    bad = UserTerm(
        1, lambda q: [q[1] ** 2], lambda q: [[0, q[1], 0]], Jdot_v=lambda q, v: [2 * v[1] ** 2]
    )
    with pytest.raises(ConfigError, match="finite"):
        check_user_term(r, bad)


# every array the kernel writes, and the three scalars it returns
QUANTITIES = TaskState.QUANTITIES


@pytest.mark.core
def test_compiled_core_is_built():
    # setup.py builds it as an optional extension; a silent fallback would lose the speed
    from vddo.core import core, unavailable

    assert core is not None, unavailable


class _PlainPosition(FramePosition):
    """A subclass: its rows must come from Python (it could have changed fill)."""


def _mixed_terms(r):
    """ur5 with a user term and a subclassed term among built-ins (Python rows inside the
    compiled snapshot)."""
    iv = r.joint_v_index("wrist_3_joint")
    user = UserTerm(
        1,
        lambda q: [np.sin(q[iv])],
        lambda q: [np.eye(r.nv)[iv] * np.cos(q[iv])],
        Jdot_v=lambda q, v: [-np.sin(q[iv]) * v[iv] ** 2],
    )
    return [
        FramePosition(r, "tool0", "x", 0.3),
        _PlainPosition(r, "tool0", "y", 0.1),
        user,
        FramePlanarAngle(r, "tool0", 0.0, "z", "x", "x"),
        FramePosition(r, "wrist_2_link", "z", 0.4),
    ]


@pytest.mark.core
@pytest.mark.parametrize("which", [*CASES, "mixed"])
def test_compiled_equals_numpy(which, robots, rng):
    """Every quantity of the compiled snapshot equals the NumPy reference at random states,
    to round-off amplified by the conditioning: |Δ| ≤ 1e-14·max(cond(J)², cond(M))·(1 + |ref|)."""
    name, terms = CASES[which] if which in CASES else ("ur5", _mixed_terms)
    r = robots[name]
    cm = ConstraintMap(r, terms(r))
    a, b = TaskState(cm, backend="compiled"), TaskState(cm, backend="numpy")
    assert a.backend == "compiled" and b.backend == "numpy"
    if which == "mixed":
        assert len(a._python_terms) == 2
    compared = 0
    for q, v in _states(r, rng, 12):
        if _update(b, q, v) is None:
            with pytest.raises(SingularityError):
                a.update(q, v)
            continue
        a.update(q, v)
        sv = np.linalg.svd(b.J, compute_uv=False)
        tol = 1e-14 * max((sv[0] / sv[-1]) ** 2, np.linalg.cond(b.rs.M))
        for k in QUANTITIES:
            ref = np.asarray(getattr(b, k))
            err = np.abs(np.asarray(getattr(a, k)) - ref).max() / (1 + np.abs(ref).max())
            assert err <= tol, f"{k}: {err:.2e} > {tol:.2e}"
        compared += 1
    assert compared >= 6


@pytest.mark.core
def test_compiled_rank_check_near_singular(robots):
    """Near the stretched pose the cheap bound fails first; the SVD then decides, as in the
    NumPy path: accepted just below cond_max, refused above it."""
    r = robots["planar_3dof"]
    cm = ConstraintMap(
        r, [FramePosition(r, "ee", "x", 0.5), FramePosition(r, "ee", "z", 1.5)], cond_max=1e3
    )
    a, b = TaskState(cm, backend="compiled"), TaskState(cm, backend="numpy")
    verdicts = []
    for e in np.geomspace(1e-1, 1e-5, 25):
        q = np.array([0.0, e, -e])
        got = []
        for ts in (a, b):
            try:
                ts.update(q, np.zeros(3))
                got.append(True)
            except SingularityError as err:
                assert "lost rank" in str(err)
                got.append(False)
        assert got[0] == got[1]
        verdicts.append(got[0])
    assert verdicts[0] and not verdicts[-1]


@pytest.mark.core
def test_backend_choice_errors(robots):
    r = robots["planar_3dof"]
    cm = ConstraintMap(r, [JointOffset(r, "joint2"), JointOffset(r, "joint3")])
    with pytest.raises(ConfigError, match="choices"):
        TaskState(cm, backend="fortran")
    assert TaskState(cm).backend == "compiled"


@pytest.mark.core
def test_core_checks_its_inputs_and_reports_bad_mass_matrix(robots):
    """The C++ TaskKernel refuses inconsistent specs and sizes (no out-of-bounds writes) and
    reports a mass matrix that is not positive definite instead of returning garbage."""
    from vddo.core import core

    r = robots["planar_3dof"]
    cm = ConstraintMap(r, [FramePosition(r, "ee", "x", 0.85), JointOffset(r, "joint3")])
    ts = TaskState(cm, backend="compiled")
    m, d = r.model, ts.rs.data
    pos = core.TermKind.position
    spec = [core.TermSpec(kind=pos, frame=r.frame_id("ee"), target=0.85)]
    offs = [0] * 10
    with pytest.raises(ValueError, match="workspace too small"):
        core.TaskKernel(m, d, spec, 1e6, np.zeros(3), offs)
    with pytest.raises(ValueError, match="one offset per output block"):
        core.TaskKernel(m, d, spec, 1e6, ts._ws, offs[:-1])
    with pytest.raises(ValueError, match="bad term spec"):
        core.TaskKernel(m, d, [core.TermSpec(kind=pos, row=5, frame=1)], 1e6, ts._ws, offs)
    with pytest.raises(ValueError, match="bad frame id"):
        core.TaskKernel(m, d, [core.TermSpec(kind=pos, frame=999)], 1e6, ts._ws, offs)
    with pytest.raises(TypeError, match=r"pinocchio\.Model"):
        core.TaskKernel(d, d, spec, 1e6, ts._ws, offs)
    with pytest.raises(ValueError, match="sizes"):
        ts._kernel.update(np.zeros(2), np.zeros(3))
    # a massless last link: M is singular, the kernel says so and TaskState raises
    bad = r.model.copy()
    bad.inertias[3] = pin.Inertia.Zero()
    robot = Robot.load("planar_3dof")
    robot.model = bad
    ts_bad = TaskState(
        ConstraintMap(robot, [FramePosition(robot, "ee", "x", 0.85), JointOffset(robot, "joint3")]),
        backend="compiled",
    )
    with pytest.raises(RobotError, match="not positive definite"):
        ts_bad.update(np.array([0.3, 0.5, -0.4]), np.zeros(3))


@pytest.mark.core
def test_a_20_dof_chain_needs_no_svd(monkeypatch, rng):
    """The condition bound ‖JJᵀ‖_F·trace((JJᵀ)⁻¹) stays within m^{3/2} of cond(J)²: a
    well-conditioned 20-DOF chain with 19 constraints decides without an SVD on both paths
    (the former bound |J|_F^{2m}/det(JJᵀ) failed for every m ≥ 12)."""
    from vddo.cli.bench import chain_robot

    r = chain_robot(20)
    terms = [FramePosition(r, "tip", "x", 1.0), FramePosition(r, "tip", "z", 1.0)]
    terms += [JointOffset(r, f"j{i}", 0.1) for i in range(3, 20)]
    cm = ConstraintMap(r, terms)
    a, b = TaskState(cm, backend="compiled"), TaskState(cm, backend="numpy")

    def no_svd(*_a, **_k):
        raise AssertionError("an SVD ran")

    monkeypatch.setattr(np.linalg, "svd", no_svd)
    for q, v in _states(r, rng, 5):
        a.update(q, v)
        b.update(q, v)
        np.testing.assert_allclose(a.N, b.N, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("backend", [COMPILED, "numpy"])
def test_planar_angle_undefined_is_a_singularity(robots, backend):
    """The tool axis along the rotation axis leaves the planar angle undefined: a named
    SingularityError on both backends, not a division by zero."""
    r = robots["planar_3dof"]
    # angle about world y of the tool's y axis, which is the joints' axis: always ∥
    cm = ConstraintMap(
        r, [FramePosition(r, "ee", "x", 0.85), FramePlanarAngle(r, "ee", 0.0, "y", "z", "y")]
    )
    with pytest.raises(SingularityError, match="planar angle is undefined"):
        TaskState(cm, backend=backend).update(np.array([0.3, 0.5, -0.4]), np.zeros(3))


@pytest.mark.parametrize("backend", ["numpy", COMPILED])
def test_task_state_arrays_are_read_only_views_valid_until_the_next_update(robots, backend):
    """One contract on both backends: a kept array is updated in place by the next update and
    cannot be written through."""
    r = robots["ur5"]
    terms = [FramePosition(r, r.ee_frame, a) for a in "xyz"]
    cmap = ConstraintMap(r, terms + [JointOffset(r, j) for j in r.joint_names[-2:]])
    ts = TaskState(cmap, backend=backend)
    rng = np.random.default_rng(3)
    q1, v1 = r.random_state(rng)
    q2, v2 = r.random_state(rng)
    kept = {b: getattr(ts.update(q1, v1), b) for b in ("x", "J", "Z", "N", "Lambda_x", "xd")}
    first = {b: a.copy() for b, a in kept.items()}
    ts.update(q2, v2)
    for b, a in kept.items():
        assert a is getattr(ts, b) or np.shares_memory(a, getattr(ts, b)), b
        assert np.array_equal(a, getattr(ts, b)), b
        assert not np.array_equal(a, first[b]), b
        with pytest.raises(ValueError):
            a.flat[0] = 1.0
