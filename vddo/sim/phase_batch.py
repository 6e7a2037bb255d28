"""The 1-DOF phase batch: many trials of VDDO-family laws on a 1-DOF inertia advanced together with
the exact held-acceleration step (the letter's Table II), in the compiled core where built."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vddo.core import core as _core
from vddo.dynamics.friction import Friction
from vddo.exceptions import ConfigError, NotSupportedError
from vddo.model import Robot
from vddo.phase.laws import VDDO, VDDOIR, ZDAVDDO, cancelled_from, normalised_terms


def _phase_columns_known(laws) -> bool:
    """Whether the compiled batch (``phase_batch`` in ``vddo/core/phase_batch.hpp``) evaluates
    every law's orbit (the built-in ones, not subclasses or formulas)."""
    from vddo.phase.orbits import INT_POWER_MAX, Ellipse, SpiricSection, SuperEllipse

    def known(o) -> bool:
        if type(o) is SuperEllipse:  # whole exponents n, n − 1, n − 2: orbits.power's products
            return o.n == int(o.n) and 2 <= o.n <= INT_POWER_MAX
        return type(o) in (Ellipse, SpiricSection)

    return all(known(law.orbit) for law in laws)


def _phase_columns(laws, col_of: dict, B: int, w, wm, div, canc) -> tuple[np.ndarray, np.ndarray]:
    """Per-column parameters of the compiled ``phase_batch`` (layout in its comment), with the
    Python-side constants computed exactly as the NumPy branch computes them; w, w_m and the
    VDDO and cancelled-form masks are the set-up's per-column arrays."""
    from vddo.phase.orbits import Ellipse, SuperEllipse

    ci, cf = np.zeros((B, 4), np.int64), np.zeros((B, 16))
    for i, law in enumerate(laws):
        o, g, nm = law.orbit, law.gain, law.orbit.norm
        if isinstance(o, Ellipse):
            kind, consts = 0, [o.a, o.b, o.a**2, o.b**2, 1.0 / o.b**2]
        elif isinstance(o, SuperEllipse):
            n = o.n
            kind, consts = 1, [n, n - 1, 0.5 * o.n, o.n - 2.0]
        else:
            kind, consts = 2, [o.C1, o.C2, o.C3, 2 * o.C1, 2 * o.C2]
        sl = col_of[i]
        ci[sl, :2] = [kind, 0 if g.kind == "omega_squared" else 1]
        row = [nm.alpha_theta, nm.alpha_omega, nm.theta_c, nm.omega_c, g.K_omega]
        cf[sl, :5] = row
        cf[sl, 7 : 8 + len(consts)] = [2.0 * nm.alpha_omega, *consts]
    # the laws' weights and forms, as the NumPy branch's set-up encoded them
    ci[:, 2], ci[:, 3], cf[:, 5], cf[:, 6] = div, canc, w, wm
    return ci, cf


@dataclass
class PhaseBatch:
    """Result of :func:`simulate_phase_batch`: B trials, K ticks.

    theta, omega ∈ R^{(K+1)×B} (states at t_k; a trial frozen after it became incomputable keeps
    its last state and is NaN afterwards); u ∈ R^{K×B}; incomputable_at ∈ R^B (tick index or −1).
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    incomputable_at: np.ndarray

    @property
    def computable(self) -> np.ndarray:
        return self.incomputable_at < 0

    @property
    def still(self) -> np.ndarray:
        """Computable trials that never moved from their initial state."""
        moved = (np.abs(self.theta - self.theta[0]) > 1e-12) | (
            np.abs(self.omega - self.omega[0]) > 1e-12
        )
        return self.computable & ~np.any(moved, axis=0)


def one_dof_inertia(robot: Robot, samples: int = 8) -> float:
    """Joint inertia I [kg·m²] of a 1-DOF robot whose M is constant and whose gravity torque is
    zero (e.g. ``vertical_1dof``) — the case where a batch of trials vectorises exactly.

    Raises:
        ConfigError: the robot is not 1-DOF, or M varies, or gravity acts on it.
    """
    if robot.nv != 1:
        raise ConfigError(
            f"batch phase simulation needs a 1-DOF robot; {robot.name!r} has nv = {robot.nv}"
        )
    rng = np.random.default_rng(0)
    Is, gs = [], []
    for _ in range(samples):
        q, v = robot.random_state(rng)
        s = robot.update(q, v, with_dJ=False)
        Is.append(s.M[0, 0])
        gs.append(abs(s.g[0]) + abs(s.C[0, 0]))
    if np.ptp(Is) > 1e-12 * Is[0] or max(gs) > 1e-12:
        raise ConfigError(
            f"robot {robot.name!r}: inertia varies or gravity acts; the batch "
            "simulator needs a constant-inertia, gravity-free joint"
        )
    return float(Is[0])


@np.errstate(over="ignore", invalid="ignore", divide="ignore")  # diverging VDDO trials overflow
def simulate_phase_batch(
    laws,
    theta0,
    omega0,
    robot: Robot,
    dt: float = 0.002,
    t_final: float = 5.0,
    I_hat: float | None = None,
    friction: Friction | None = None,
    b_hat=None,
    backend: str = "auto",
):
    """Vectorised closed loop of VDDO-family laws on a 1-DOF robot, one column per trial.

    ``laws`` is one law or a sequence; each runs from every initial state (θ₀ᵢ, ω₀ᵢ). All trials
    of all laws advance together: per tick the orbit terms (ξ, a = ξ_ω, b = ξ_θω + Kξ) are
    evaluated once per distinct (orbit, gain) and the laws are one elementwise formula,
    u = (w_m u_{k−1} − a b)/(w + a²) with (w, w_m) = (w_u, 0) for VDDO-IR (M6), (w_F, w_F) for
    ZDA-VDDO (M8), and u = −b/a (M4, cancelled form where it applies) for VDDO.

    Zero-order hold at ``dt``; the controller applies τ = Î·u + b̂(ω) (M20); the plant is
    I θ̈ = τ + τ_f(ω) with I from Pinocchio (:func:`one_dof_inertia`). Without friction the
    held-torque step is integrated exactly; with friction by one RK4 step per tick. With Î = I
    and no friction this is the letter's ideal plant M1. A trial whose law becomes incomputable
    is frozen from that tick.

    ``backend``: ``"numpy"`` (the per-tick array loop below), ``"compiled"`` (the core's
    ``phase_batch``,
    the same arithmetic bit for bit; for the exact step, no b̂, built-in orbits with a whole
    super-ellipse exponent) or ``"auto"`` (compiled where it applies).

    Returns a :class:`PhaseBatch` (one law) or a list of them in the order of ``laws``.
    """

    if backend not in ("auto", "compiled", "numpy"):
        raise ConfigError(
            f"unknown batch backend {backend!r}; choices: 'auto', 'compiled', 'numpy'"
        )

    single = not isinstance(laws, list | tuple)
    laws = [laws] if single else list(laws)
    I = one_dof_inertia(robot)
    I_hat = I if I_hat is None else float(I_hat)
    th0 = np.array(theta0, float).ravel()
    om0 = np.array(omega0, float).ravel()
    n0, L = th0.size, len(laws)
    # columns grouped by (orbit, gain) so each group's terms are one slice
    keys = []
    for law in laws:
        key = (id(law.orbit), law.gain)
        if key not in keys:
            keys.append(key)
    order = sorted(range(L), key=lambda i: keys.index((id(laws[i].orbit), laws[i].gain)))
    B = n0 * L
    w, wm, div, canc_col = np.zeros(B), np.zeros(B), np.zeros(B, bool), np.zeros(B, bool)
    u_prev = np.zeros(B)
    groups: list[tuple] = []
    col_of = {}
    for pos, i in enumerate(order):
        law, sl = laws[i], slice(pos * n0, (pos + 1) * n0)
        col_of[i] = sl
        if isinstance(law, ZDAVDDO):
            w[sl] = wm[sl] = law.w_F
            u_prev[sl] = law.u0
        elif isinstance(law, VDDOIR):
            w[sl] = law.w_u
        elif isinstance(law, VDDO):
            div[sl] = True
        else:
            raise ConfigError(f"simulate_phase_batch does not know the law {type(law).__name__}")
        cancelled = isinstance(law, VDDO) and law.cancelled
        canc_col[sl] = cancelled
        if groups and groups[-1][0] is law.orbit and groups[-1][1] == law.gain:
            o, g, gsl, canc = groups[-1]
            groups[-1] = (o, g, slice(gsl.start, sl.stop), canc + ([sl] if cancelled else []))
        else:
            groups.append((law.orbit, law.gain, sl, [sl] if cancelled else []))
    th, om = np.tile(th0, L), np.tile(om0, L)
    K = int(round(t_final / dt))
    TH = np.full((K + 1, B), np.nan)
    OM = np.full((K + 1, B), np.nan)
    U = np.full((K, B), np.nan)
    inc = np.full(B, -1, int)
    alive = np.ones(B, bool)
    TH[0], OM[0] = th, om
    a, b = np.empty(B), np.empty(B)
    fr = friction.bind(1) if friction is not None else None
    exact = fr is None or not fr.active
    any_div = bool(div.any())

    def acc(wv, tau):
        return (tau - fr._bv[0] * wv - fr._bc[0] * np.tanh(wv / fr.eps)) / I

    applies = exact and b_hat is None and _core is not None and _phase_columns_known(laws)
    if backend == "compiled" and not applies:
        raise NotSupportedError(
            "the compiled phase batch needs the compiled core (vddo.core), no friction, no b̂ "
            "and built-in orbits with a whole super-ellipse exponent; use backend='numpy'"
        )
    if applies and backend != "numpy":
        ci, cf = _phase_columns(laws, col_of, B, w, wm, div, canc_col)
        c2 = 0.5 * dt * dt
        _core.phase_batch(ci, cf, th, om, u_prev, TH, OM, U, inc, K, float(dt), c2, I, float(I_hat))
        K_loop = 0  # done in C, bit for bit the loop below (tested)
    else:
        K_loop = K
    for k in range(K_loop):
        for orbit, gain, sl, canc in groups:
            tb, wb, xi, gt, a[sl], b[sl] = normalised_terms(orbit, gain, th[sl], om[sl])
            for vs in canc:  # column ranges relative to the group
                r = slice(vs.start - sl.start, vs.stop - sl.start)
                a[vs], b[vs] = cancelled_from(orbit, gain, tb[r], wb[r], xi[r], gt[r])
        u = (wm * u_prev - a * b) / (w + a * a)
        if any_div:
            u = np.where(div, -b / a, u)
        ok = np.isfinite(u)
        if not ok.all():
            newly = alive & ~ok
            if newly.any():
                inc[newly] = k
                alive &= ok
                om[newly] = 0.0  # frozen: zero velocity and input keep θ exactly where it is
        if inc_any := (inc >= 0).any():
            u = np.where(alive, u, 0.0)
        tau = I_hat * u + (b_hat(om) if b_hat is not None else 0.0)
        if exact:  # constant acceleration over the hold: the step is exact
            acc0 = tau / I
            if inc_any:
                acc0[~alive] = 0.0  # b̂(0) may be non-zero
            th = th + dt * om + (0.5 * dt * dt) * acc0
            om = om + dt * acc0
        else:  # RK4 with a held torque
            a1 = acc(om, tau)
            w2 = om + 0.5 * dt * a1
            a2 = acc(w2, tau)
            w3 = om + 0.5 * dt * a2
            a3 = acc(w3, tau)
            w4 = om + dt * a3
            a4 = acc(w4, tau)
            th_new = th + (dt / 6.0) * (om + 2.0 * (w2 + w3) + w4)
            om_new = om + (dt / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
            th, om = (
                (np.where(alive, th_new, th), np.where(alive, om_new, om))
                if inc_any
                else (th_new, om_new)
            )
        u_prev = u
        U[k] = u
        TH[k + 1] = th
        OM[k + 1] = om
    # after a trial became incomputable at tick k its record stops: input from k, state from k+1
    dead = inc >= 0
    if dead.any():
        rows = np.arange(K + 1)[:, None]
        TH[(rows > inc) & dead] = np.nan
        OM[(rows > inc) & dead] = np.nan
        U[(rows[:-1] >= inc) & dead] = np.nan
    t = np.arange(K + 1) * dt
    out = [
        PhaseBatch(t, TH[:, col_of[i]], OM[:, col_of[i]], U[:, col_of[i]], inc[col_of[i]])
        for i in range(L)
    ]
    return out[0] if single else out
