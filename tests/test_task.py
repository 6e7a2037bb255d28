import numpy as np
import pinocchio as pin
import pytest

from vddo import ConfigError, NotSupportedError, SingularityError, scenario
from vddo.task import (
    ConstraintMap,
    FramePlanarAngle,
    FramePosition,
    JointOffset,
    TaskState,
    UserTerm,
    check_user_term,
)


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


def test_identities(case, rng):
    r, cm = case
    ts = TaskState(cm)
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
