import numpy as np
import pytest

from vddo import ConfigError, IncomputableError, Plant, Simulator, SingularityError, scenario
from vddo.control.constraint import ConstraintPD
from vddo.control.nullspace import EnergyLaw
from vddo.control.potentials import JointPotential, TaskCoordinatePotential
from vddo.reproduce import garofalo as g
from vddo.task import ConstraintMap, FramePlanarAngle, FramePosition, TaskState


def _cartesian(r):
    return ConstraintMap(
        r, [FramePosition(r, "ee", "x", 0.85), FramePlanarAngle(r, "ee", np.pi / 2)]
    )


def test_composed_law_equals_g30_and_gravity_split(robots, rng):
    r = robots["planar_3dof"]
    checked = 0
    for case in g.CASES:
        c = g.controller(r, case, sampled=False)
        for _ in range(5):
            q, v = r.random_state(rng)
            try:
                tau = c.compute(0.0, q, v)
            except (SingularityError, IncomputableError):  # a random pose may be singular
                continue
            checked += 1
            ts = c.ts
            law = c.nullspace
            H, dU = law.energy(ts)
            Ht = H - law.H_d
            B = np.block(
                [
                    [-c.constraint.D_x, ts.Gamma_xn[:, None]],
                    [-ts.Gamma_xn[None, :], np.array([[-law.d_n * Ht]])],
                ]
            )
            w = np.r_[ts.xd, ts.nu]
            k = np.r_[c.constraint.K_x @ ts.x, ts.Z @ dU]
            tau30 = ts.g + ts.J_N.T @ (B @ w - k)
            np.testing.assert_allclose(tau, tau30, atol=1e-10 * (1 + np.abs(tau30).max()))
            # gravity compensated in both spaces sums to g
            np.testing.assert_allclose(
                ts.J.T @ (ts.J_pinv_M.T @ ts.g) + ts.N * (ts.Z @ ts.g), ts.g, atol=1e-10
            )
    assert checked >= 10, checked  # most random poses are regular


def test_invalid_gains():
    with pytest.raises(ConfigError, match="positive definite"):
        ConstraintPD(2, [[1.0, 0.0], [0.0, -1.0]], 1.0)
    with pytest.raises(ConfigError, match="symmetric"):
        ConstraintPD(2, 1.0, [[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(ConfigError, match="2×2"):
        ConstraintPD(2, np.eye(3), 1.0)
    with pytest.raises(ConfigError, match="d_n"):
        EnergyLaw(None, 0.0, 1.0)
    with pytest.raises(ConfigError, match="H_d"):
        EnergyLaw(None, 1.0, -1.0)


def test_lyapunov_rates_along_continuous_run(robots):
    """Along a continuous closed-loop run: V̇_x = −ẋᵀD_xẋ, and Ḣ = −d_n H̃ ν² + (∂U/∂q)J^{+M}ẋ
    (which is −d_n H̃ ν² on the submanifold, where ẋ = 0: the identity holds along the whole run,
    so it holds there too). Both sides integrated over two ticks
    (Simpson) from the logged values; residuals relative to the largest increment."""
    r = robots["planar_3dof"]
    case = "cartesian_task_potential"
    tr = g.run_case(case, t_final=6.0, robot=r)
    dt = tr.t[1] - tr.t[0]

    def simpson(f):  # ∫ f over [t_k, t_{k+2}]
        return dt / 3 * (f[:-2] + 4 * f[1:-1] + f[2:])

    V, xd = tr.logs["V_x"], tr.logs["x_dot"]
    dV = V[2:] - V[:-2]
    expect = simpson(-3.0 * np.sum(xd**2, axis=1))
    assert np.abs(dV - expect).max() < 2e-3 * np.abs(expect).max()  # RK4 tolerance at 2 ms
    # the off-manifold power term (∂U/∂q)J^{+M}ẋ, recomputed at the logged states
    c = g.controller(r, case, sampled=False)
    off = np.empty(len(tr.tau))
    for k in range(len(tr.tau)):
        ts = c.ts.update(tr.q[k], tr.v[k])
        off[k] = c.nullspace.potential.value_grad(ts)[1] @ ts.J_pinv_M @ ts.xd
    H, Ht, nu = tr.logs["H"], tr.logs["H_tilde"], tr.logs["nu"]
    dH = H[2:] - H[:-2]
    on_manifold = simpson(-8.0 * Ht * nu**2)
    expect = on_manifold + simpson(off)
    assert np.abs(dH - expect).max() < 2e-3 * np.abs(expect).max()


@pytest.mark.parametrize("case", g.CASES)
def test_paper_cases_converge(robots, case):
    tr = g.run_case(case, robot=robots["planar_3dof"])
    e = g.errors(tr)
    H_d = 1.0 if case == "joint" else 0.1
    assert e["energy_error_final"] / H_d <= 1e-3
    assert e["constraint_error_final"] <= 1e-4
    assert max(0.0, np.diff(tr.logs["V_x"]).max()) < 1e-12


@pytest.mark.slow
def test_random_initial_states_converge(robots, rng):
    r = robots["planar_3dof"]
    for case in g.CASES:
        for _ in range(12):
            q0 = rng.uniform(-1.0, 1.0, 3) + g.Q0[case]
            c = g.controller(r, case, sampled=False)
            tr = Simulator(Plant(r, saturate=False), c, dt=0.002).run(q0, None, 40.0)
            e = g.errors(tr)
            assert e["energy_error_final"] <= 1e-3 * (1.0 if case == "joint" else 0.1)
            assert e["constraint_error_final"] <= 1e-4


def test_sampled_floor_and_prediction(robots):
    r = robots["planar_3dof"]
    plain = g.errors(g.run_case("joint", True, 0.002, False, t_final=40.0, robot=r))
    pred = g.errors(g.run_case("joint", True, 0.002, True, t_final=40.0, robot=r))
    assert 5e-4 < plain["energy_error_final"] < 1e-2  # |H̃|/H_d ≈ 3e-3 floor at 2 ms
    assert pred["energy_error_final"] < plain["energy_error_final"] / 30
    assert pred["constraint_error_final"] < plain["constraint_error_final"] / 10


def test_task_potential_gradient(robots, rng):
    r = robots["planar_3dof"]
    cm = _cartesian(r)
    pot = TaskCoordinatePotential(r, 5.0, FramePosition(r, "ee", "z", 0.85))
    jp = JointPotential(r, 2.0)
    ts = TaskState(cm)
    q, v = r.random_state(rng)
    ts.update(q, v)
    for p in (pot, jp):
        _U, dU = p.value_grad(ts)
        e = 1e-6
        fd = []
        for i in range(3):
            dq = np.zeros(3)
            dq[i] = e
            Up = p.value_grad(TaskState(cm).update(q + dq, v))[0]
            Um = p.value_grad(TaskState(cm).update(q - dq, v))[0]
            fd.append((Up - Um) / (2 * e))
        np.testing.assert_allclose(dU, fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("name", ["ur5_line_energy", "panda_line_energy"])
def test_energy_controller_on_ur5_and_panda(name):
    """The paper's laws on 6- and 7-DOF arms (tool on a vertical line, orientation fixed),
    sampled at 1 ms with the mid-interval prediction: a vertical limit cycle at H = H_d."""
    from vddo import scenario

    sc = scenario.load(name)
    tr = sc.run()
    s = sc.summarize(tr)
    assert s["verdict"] == "converged", s
    H_d = sc.controller.nullspace.H_d
    assert s["constraint_error_final"] < 1e-5, s
    assert s["energy_error_final"] / H_d < 1e-4, s
    z = tr.q[-2000:]  # it keeps moving: a limit cycle, not a rest point
    assert np.ptp(z, axis=0).max() > 0.05


def test_user_potential_matches_builtin(robots, rng):
    """A user potential given as callables drives the energy law exactly like the built-in one."""
    from vddo.control.potentials import UserPotential

    r = robots["planar_3dof"]
    k_n = 5.0
    user = UserPotential(lambda q: 0.5 * k_n * float(q @ q), lambda q: k_n * q)
    a = g.controller(r, "joint", sampled=False)
    b = g.controller(r, "joint", sampled=False)
    b.nullspace.potential = user
    for _ in range(5):
        q, v = r.random_state(rng)
        np.testing.assert_allclose(a.compute(0.0, q, v), b.compute(0.0, q, v), rtol=1e-12)


def test_controllers_never_return_a_non_finite_torque():
    """A non-finite state is a named DivergenceError (the task layer refuses it before an SVD
    could fail to converge); a non-finite torque at a finite state is an IncomputableError."""
    from vddo import DivergenceError, IncomputableError
    from vddo.control.base import ensure_finite

    sc = scenario.load("ur5_line_energy")
    c, q, n = sc.controller, sc.q0.copy(), sc.robot.nv
    assert np.isfinite(c.compute(0.0, q, np.zeros(n))).all()
    with pytest.raises(DivergenceError, match="state is not finite"):
        c.compute(0.0, np.full_like(q, np.nan), np.zeros(n))
    with pytest.raises(DivergenceError, match="not finite"):  # via the prediction: q too
        c.compute(0.0, q, np.full(n, np.nan))
    tau = np.ones(3)
    assert ensure_finite(tau, np.zeros(3), np.zeros(3), "law") is tau
    with pytest.raises(IncomputableError, match="law: torque"):
        ensure_finite(np.array([1.0, np.inf]), np.zeros(2), np.zeros(2), "law")


def test_joint_phase_controller_names_a_non_finite_state():
    from vddo import DivergenceError

    sc = scenario.load("double_pendulum_per_joint")
    c, q, n = sc.controller, sc.q0.copy(), sc.robot.nv
    with pytest.raises(DivergenceError, match="state v is not finite"):
        c.compute(0.0, q, np.full(n, np.nan))
    with pytest.raises(DivergenceError, match="state q is not finite"):
        c.compute(0.0, np.full_like(q, np.nan), np.zeros(n))
