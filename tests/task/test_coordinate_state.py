"""The k-D null space of k phase coordinates (vddo/task/coordinates.py): the identities of the
base Zᵀ = [J; S]⁻¹[0; I] and of the extended coordinates at random states of several robots, Ż
against finite differences, the equations of motion against pin.aba, and the refusals."""

import numpy as np
import pinocchio as pin
import pytest

from vddo import ConfigError, NotSupportedError, SingularityError
from vddo.core import core as _core
from vddo.task import (
    ConstraintMap,
    ConstraintTerm,
    FramePlanarAngle,
    FramePosition,
    JointOffset,
    PhaseCoordinateMap,
    PhaseCoordinateState,
    TaskState,
)

CASES = {
    # one constraint row (the tool angle), joints 1 and 2 as the coordinates: k = 2 of n = 3
    "planar": (
        "planar_3dof",
        lambda r: [FramePlanarAngle(r, "ee", 0.3)],
        lambda r: [JointOffset(r, "joint1"), JointOffset(r, "joint2")],
    ),
    # the tool's height held with two joints, an end-effector coordinate among the coordinates
    "ur5": (
        "ur5",
        lambda r: [
            FramePosition(r, "tool0", "z", 0.4),
            JointOffset(r, "shoulder_pan_joint", 0.2),
            JointOffset(r, "wrist_3_joint"),
        ],
        lambda r: [
            JointOffset(r, "shoulder_lift_joint"),
            FramePosition(r, "tool0", "x"),
            JointOffset(r, "wrist_1_joint"),
        ],
    ),
    # a position of the hand held, k = 4 of n = 7
    "panda": (
        "panda",
        lambda r: [FramePosition(r, "panda_hand_tcp", a, 0.3) for a in ("x", "y", "z")],
        lambda r: [JointOffset(r, f"panda_joint{i}") for i in (1, 3, 5, 7)],
    ),
}


@pytest.fixture(params=list(CASES))
def case(request, robots):
    name, terms, coords = CASES[request.param]
    r = robots[name]
    return r, PhaseCoordinateMap(r, terms(r), coords(r))


def _states(r, rng, cm, count):
    """Random states where the constraints and the coordinates keep their rank."""
    out, ts = [], TaskState(cm)
    while len(out) < count:
        q, v = r.random_state(rng)
        try:
            ts.update(q, v)
        except SingularityError:
            continue
        if ts.coordinates_ok and ts.coordinate_cond < 1e3:
            out.append((q, v))
    return out


def test_task_state_of_the_map_is_the_k_dimensional_one(case):
    r, cm = case
    ts = TaskState(cm)
    assert type(ts) is PhaseCoordinateState
    assert ts.Z.shape == (cm.null_dim, r.nv) and ts.Lambda_n.shape == (cm.null_dim,) * 2
    with pytest.raises(NotSupportedError, match="compiled"):  # TaskKernel is 1-D only
        TaskState(cm, backend="compiled")


@pytest.mark.skipif(_core is None, reason="the compiled core is not built")
def test_the_cores_k_dimensional_state_is_this_one(case, rng):
    """The compiled loop's CoordinateState (vddo/core/coordinate_state.hpp, on LU and Cholesky
    factors) gives PhaseCoordinateState's quantities at random states, and refuses the
    coordinates that do not parametrise the submanifold as it does."""
    r, cm = case
    spec = cm.core_spec()
    assert len(spec.terms) == len(cm.terms) and len(spec.coordinates) == cm.null_dim
    kernel = _core.CoordinateKernel(r.model, spec, cm.cond_max)
    ts = TaskState(cm)
    for q, v in _states(r, rng, cm, 6):
        ts.update(q, v)
        got = kernel.update(q, v)
        assert got["coordinates_ok"]
        for name in ("x", "xd", "J", "Jd", "s", "s_dot", "S", "Sd", "Z", "Zd", "Lambda_n", "N"):
            want = getattr(ts, name)
            np.testing.assert_allclose(got[name], want, atol=1e-10 * (1 + np.abs(want).max()))
        for name in ("nu", "Gamma_xn", "Gamma_n"):
            want = getattr(ts, name)
            np.testing.assert_allclose(got[name], want, atol=1e-9 * (1 + np.abs(want).max()))
        JpTg = ts.J_pinv_M.T @ ts.rs.g
        np.testing.assert_allclose(got["JpTg"], JpTg, atol=1e-9 * (1 + np.abs(JpTg).max()))
        xLx = float(ts.xd @ ts.Lambda_x @ ts.xd)
        assert got["xLx"] == pytest.approx(xLx, rel=1e-9, abs=1e-12)
        assert got["cond"] == pytest.approx(ts.coordinate_cond, rel=1e-9)


@pytest.mark.skipif(_core is None, reason="the compiled core is not built")
def test_the_cores_state_refuses_what_this_one_refuses(robots):
    r = robots["planar_3dof"]
    cm = PhaseCoordinateMap(
        r, [JointOffset(r, "joint3")], [JointOffset(r, "joint3"), JointOffset(r, "joint1")]
    )
    got = _core.CoordinateKernel(r.model, cm.core_spec(), cm.cond_max).update(
        np.array([0.1, 0.2, 0.3]), np.array([0.1, 0.0, 0.0])
    )
    assert not got["coordinates_ok"] and got["cond"] > cm.cond_max
    for name in ("Z", "Zd", "N", "Lambda_n", "nu", "Gamma_xn", "Gamma_n"):
        assert np.isnan(got[name]).all(), name
    assert np.isfinite(got["JpTg"]).all() and np.isfinite(got["x"]).all()


def test_identities(case, rng):
    """J Zᵀ = 0, S Zᵀ = I, rank Z = k, J M⁻¹ Nᵀ = 0, J_N J_N⁻¹ = I, Λ block-diagonal, the kinetic
    energy split, and G13–G14 with k rows reproducing pin.aba."""
    r, cm = case
    n, k, m = r.nv, cm.null_dim, cm.m
    d = r.model.createData()
    ts = TaskState(cm)
    for q, v in _states(r, rng, cm, 6):
        ts.update(q, v)
        M = ts.rs.M
        s = max(1.0, np.abs(M).max(), np.abs(ts.Lambda_x).max(), np.abs(ts.Lambda_n).max())
        Z = ts.Z
        assert np.linalg.matrix_rank(Z) == k
        assert np.abs(ts.J @ Z.T).max() < 1e-12 * max(1.0, np.abs(ts.J).max() * np.abs(Z).max())
        np.testing.assert_allclose(ts.S @ Z.T, np.eye(k), atol=1e-12 * max(1.0, np.abs(Z).max()))
        assert np.abs(ts.J @ ts.Minv @ ts.N.T).max() < 1e-10 * s
        assert np.abs(ts.J_N @ ts.J_N_inv - np.eye(n)).max() < 1e-10 * s
        L = ts.J_N_inv.T @ M @ ts.J_N_inv
        np.testing.assert_allclose(L[:m, :m], ts.Lambda_x, atol=1e-9 * s)
        np.testing.assert_allclose(L[m:, m:], ts.Lambda_n, atol=1e-9 * s)
        assert np.abs(L[:m, m:]).max() < 1e-9 * s
        KE = 0.5 * v @ M @ v
        split = 0.5 * ts.xd @ ts.Lambda_x @ ts.xd + 0.5 * ts.nu @ ts.Lambda_n @ ts.nu
        np.testing.assert_allclose(split, KE, rtol=1e-9)
        tau = rng.normal(size=n)
        a = pin.aba(r.model, d, q, v, tau)
        xdd, nud = ts.extended_accelerations(tau)
        np.testing.assert_allclose(xdd, ts.J @ a + ts.Jd @ v, atol=1e-8 * (1 + np.abs(xdd).max()))
        # ν̇ = N a + Ṅ v, Ṅ by central differences along the motion
        e = 1e-6
        Np = TaskState(cm).update(pin.integrate(r.model, q, e * v), v + e * a).N.copy()
        Nm = TaskState(cm).update(pin.integrate(r.model, q, -e * v), v - e * a).N.copy()
        Nd = (Np - Nm) / (2 * e)
        scale = 1 + np.abs(nud).max()
        np.testing.assert_allclose(nud, ts.N @ a + Nd @ v, atol=1e-5 * scale)
        # Γ_n = Z(CZᵀ + MŻᵀ) = Λ_n(N M⁻¹C − Ṅ)Zᵀ and Γ_nx = Λ_n(N M⁻¹C − Ṅ)J^{+M} = −Γ_xnᵀ
        G = ts.Lambda_n @ (ts.N @ ts.Minv @ ts.rs.C - Nd)
        np.testing.assert_allclose(ts.Gamma_n, G @ Z.T, atol=1e-5 * s * (1 + np.abs(G).max()))
        np.testing.assert_allclose(
            ts.Gamma_nx, G @ ts.J_pinv_M, atol=1e-5 * s * (1 + np.abs(G).max())
        )


def test_zdot_and_coordinates_against_finite_differences(case, rng):
    r, cm = case
    ts = TaskState(cm)
    for q, v in _states(r, rng, cm, 4):
        ts.update(q, v)
        Zd, s, S = ts.Zd.copy(), ts.s.copy(), ts.S.copy()
        e = 1e-6
        Zp = TaskState(cm).update(pin.integrate(r.model, q, e * v), v).Z.copy()
        Zm = TaskState(cm).update(pin.integrate(r.model, q, -e * v), v).Z.copy()
        np.testing.assert_allclose(Zd, (Zp - Zm) / (2 * e), atol=1e-6 * (1 + np.abs(Zd).max()))
        sp = TaskState(cm).update(pin.integrate(r.model, q, e * v), v).s.copy()
        np.testing.assert_allclose(ts.s_dot, (sp - s) / e, atol=1e-5 * (1 + np.abs(ts.s_dot).max()))
        np.testing.assert_allclose(ts.s_dot, S @ v)


def test_base_does_not_depend_on_the_order_of_the_constraint_rows(robots, rng):
    """Zᵀ = B(SB)⁻¹ for any base B of the null space of J: permuting or recombining the rows of
    J leaves it (and so Λ_n, N, ν) unchanged."""
    r = robots["ur5"]
    _, terms, coords = CASES["ur5"]
    a = PhaseCoordinateMap(r, terms(r), coords(r))
    b = PhaseCoordinateMap(r, terms(r)[::-1], coords(r))
    for q, v in _states(r, rng, a, 3):
        ta, tb = TaskState(a).update(q, v), TaskState(b).update(q, v)
        np.testing.assert_allclose(ta.Z, tb.Z, atol=1e-12 * (1 + np.abs(ta.Z).max()))
        np.testing.assert_allclose(ta.nu, tb.nu, atol=1e-11 * (1 + np.abs(ta.nu).max()))


def test_coordinates_that_do_not_parametrise_the_submanifold(robots):
    """A coordinate held by a constraint: [J; S] is singular, every null-space quantity NaN and
    coordinates_ok False, while the constraint-space ones stay valid."""
    r = robots["planar_3dof"]
    cm = PhaseCoordinateMap(
        r, [JointOffset(r, "joint3")], [JointOffset(r, "joint3"), JointOffset(r, "joint1")]
    )
    ts = TaskState(cm).update(np.array([0.1, 0.2, 0.3]), np.array([0.1, 0.0, 0.0]))
    assert not ts.coordinates_ok and ts.coordinate_cond > cm.cond_max
    assert np.isnan(ts.Z).all() and np.isnan(ts.Lambda_n).all()
    assert np.isfinite(ts.Lambda_x).all() and np.isfinite(ts.J_pinv_M).all()


def test_refusals(robots):
    r = robots["planar_3dof"]
    j = [JointOffset(r, f"joint{i}") for i in (1, 2, 3)]
    with pytest.raises(ConfigError, match="need m = n − k = 1 constraint rows, got 2"):
        PhaseCoordinateMap(r, j[:2], j[1:])
    with pytest.raises(ConfigError, match="at least one phase coordinate"):
        PhaseCoordinateMap(r, j[:2], [])
    with pytest.raises(ConfigError, match="rows"):
        PhaseCoordinateMap(r, [j[0]], [FramePosition(r, "ee", "x"), _TwoRows()])
    with pytest.raises(ConfigError, match="at least one term"):
        PhaseCoordinateMap(r, [], j)
    with pytest.raises(NotSupportedError, match=r"only m = n − 1 .* or m = n − k"):
        ConstraintMap(r, [j[0]])


class _TwoRows(ConstraintTerm):
    dim = 2
    name = "two rows"

    def fill(self, s, x, J, Jd):  # pragma: no cover - never evaluated
        raise AssertionError
