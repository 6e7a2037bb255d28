"""Is the integration step fine enough? Stability margins before a run, error estimates after.

Before the run (:func:`analyse`):

- the closed loop's fastest rates λ: eigenvalues of the Jacobian of the state derivative
  f(q, v) = (v, q̈(q, v, τ)) by central differences in the tangent space (pin.integrate), with τ
  the continuous controller's torque at every state or, for a sampled controller, the torque held
  over the tick (the plant alone: friction, holds, external torques); a hold adds its
  critically damped pair at −ω;
- RK4's stability: one step maps z = hλ by R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 and is stable where
  |R(z)| ≤ 1 (on the negative real axis up to :data:`RK4_REAL_LIMIT` ≈ 2.785); the step is *safe*
  when |R(z/:data:`MARGIN`)| ≤ 1 for every λ, i.e. within half the region along each ray;
  ``substeps = "auto"`` picks the fewest RK4 substeps per tick for which that holds;
- a sampled constraint controller (ConstraintPD under zero-order hold): the spectral radius ρ of
  the exact ZOH discretisation of the linearised constraint dynamics ẍ = −Λ_x⁻¹(K_x x + D_x ẋ)
  at the start state (a double integrator in x under a held acceleration over ΔT)::

      [x, ẋ]_{k+1} = [[I − ΔT²/2 A_K, ΔT I − ΔT²/2 A_D], [−ΔT A_K, I − ΔT A_D]] [x, ẋ]_k,
      A_K = Λ_x⁻¹K_x, A_D = Λ_x⁻¹D_x,

  ρ ≥ 1 is instability; ΔT beyond :data:`ZOH_DT_MARGIN` of the stability limit ΔT_max (where ρ
  reaches 1) is a warning naming ΔT_max. (ρ itself stays close to 1 for any slow mode,
  ρ ≈ exp(−λ_slow ΔT), so it is no margin by itself.)

After the run (:func:`consistency` and the simulator's step-doubling checks) the trapezoid
consistency of q and v over each tick and the step-doubling error are measured against the run's
largest per-tick increments; beyond :data:`TOLERANCE` the verdict is ``"unresolved"``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError, VddoError
from vddo.sim.zoh import (  # noqa: F401  (re-exported: the ZOH analysis was defined here)
    RadiusFunction,
    dense_limit_evaluations,
    zoh_matrices,
    zoh_matrix,
    zoh_spectral_radius,
    zoh_stability_limit,
)

MARGIN = 0.5
"""Fraction of RK4's stability region along each ray that a safe step may use."""
MAX_SUBSTEPS = 256
ZOH_DT_MARGIN = 0.8
"""A sampled constraint loop whose ΔT exceeds this fraction of its stability limit (the ΔT at
which the ZOH spectral radius reaches 1) is warned about."""
TOLERANCE = 0.02
"""Relative integration error (step doubling) or q–v inconsistency above which a run is
"unresolved": the stored motion is not the solution of the model's equations."""
CHECK_EVERY = 64
"""The simulator re-integrates one tick in this many with twice the substeps (step doubling)."""


def rk4_amplification(z):
    """R(z) = 1 + z + z²/2 + z³/6 + z⁴/24: RK4's one-step factor on ẏ = λy, z = hλ."""
    z = np.asarray(z, complex)
    return 1 + z * (1 + z * (0.5 + z * (1 / 6 + z / 24)))


def rk4_real_limit() -> float:
    """The largest h|λ| for real λ < 0 with |R(−h|λ|)| ≤ 1 (bisection): ≈ 2.78529."""
    lo, hi = 2.0, 3.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(rk4_amplification(-mid)) <= 1.0 else (lo, mid)
    return lo


RK4_REAL_LIMIT = 2.785293563405282


def rk4_safe(h: float, rates: np.ndarray, margin: float = MARGIN) -> bool:
    """Whether the step h resolves every rate: a decaying mode (Re λ < 0) needs z = hλ within
    ``margin`` of RK4's stability region along its ray, |R(z/margin)| ≤ 1; a growing or neutral
    one (a physical instability, e.g. gravity at an upright pose, which no step makes decay)
    needs h|λ| ≤ margin · RK4_REAL_LIMIT to be followed accurately."""
    rates = np.asarray(rates, complex)
    decaying = rates.real < 0
    z = h * rates[decaying] / margin
    ok = np.all(np.abs(rk4_amplification(z)) <= 1.0 + 1e-12)
    return bool(ok and np.all(h * np.abs(rates[~decaying]) <= margin * RK4_REAL_LIMIT))


def auto_substeps(dt: float, rates: np.ndarray, margin: float = MARGIN) -> int | None:
    """The fewest RK4 substeps per control period dt for which :func:`rk4_safe` holds, or None
    if more than :data:`MAX_SUBSTEPS` would be needed."""
    for s in range(1, MAX_SUBSTEPS + 1):
        if rk4_safe(dt / s, rates, margin):
            return s
    return None


@dataclass
class Analysis:
    """What :func:`analyse` found at the start state.

    Attributes:
        rates: eigenvalues λ [1/s] of the linearised dynamics the RK4 steps integrate.
        fastest_rate: max |λ| [1/s].
        substeps: RK4 substeps per tick in use.
        auto: whether ``substeps`` was chosen here.
        h_lambda: (dt/substeps)·max|λ|, to compare with RK4_REAL_LIMIT ≈ 2.785.
        safe: whether the step is within the margin of RK4's stability region.
        zoh_rho: spectral radius of the sampled constraint loop (None if not applicable).
        zoh_dt_limit: the ΔT [s] at which ρ reaches 1 (None if not applicable).
        warnings: one line each, for the terminal and the summary.
    """

    rates: np.ndarray
    substeps: int
    auto: bool
    dt: float
    zoh_rho: float | None = None
    zoh_dt_limit: float | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def fastest_rate(self) -> float:
        return float(np.abs(self.rates).max()) if self.rates.size else 0.0

    @property
    def h_lambda(self) -> float:
        return self.dt / self.substeps * self.fastest_rate

    @property
    def safe(self) -> bool:
        return rk4_safe(self.dt / self.substeps, self.rates)

    def as_dict(self) -> dict:
        return {
            "substeps": self.substeps,
            "substeps_auto": self.auto,
            "fastest_rate": self.fastest_rate,
            "h_lambda": self.h_lambda,
            "rk4_real_limit": RK4_REAL_LIMIT,
            "rk4_margin": MARGIN,
            "rk4_safe": self.safe,
            "zoh_spectral_radius": self.zoh_rho,
            "zoh_dt_limit": self.zoh_dt_limit,
            "warnings": list(self.warnings),
        }


class _Bar:
    """The analysis' progress on stderr: shown only where ``enabled`` and only once it has
    taken a second (the usual analysis takes milliseconds; one of a 200-DOF chain, seconds)."""

    def __init__(self, enabled: bool | None, total: int):
        self.bar = None
        if enabled is None:
            enabled = sys.stderr.isatty()
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, desc="stability analysis", unit="step", delay=1.0, leave=False,
                file=sys.stderr, mininterval=0.25,
            )  # fmt: skip

    def __call__(self, k: int = 1) -> None:
        if self.bar is not None:
            self.bar.update(k)

    def more(self, k: int) -> None:
        if self.bar is not None:
            self.bar.total += k
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def closed_loop_rates(plant, controller, q: np.ndarray, v: np.ndarray, t: float = 0.0, tick=None):
    """Eigenvalues [1/s] of ∂f/∂(δq, v) at (q, v), f = (v, q̈), by central differences.

    A continuous controller is evaluated at each perturbed state; a sampled one once, its torque
    held (the plant alone). The controller's memory is reset afterwards. ``tick`` (if given) is
    called once per column of the Jacobian and once for its eigenvalues: 2n + 1 calls."""
    tick = tick or (lambda k=1: None)
    model = plant.model
    n = model.nv
    controller.reset()
    plant.reset()
    plant.begin_tick(t, q)
    try:
        tau0 = np.asarray(controller.compute(t, q, v), float)
    except VddoError:  # incomputable or singular at the start: judge the plant alone
        tau0 = np.zeros(n)
    sampled = controller.sampled

    def f(dq, vv):
        qq = pin.integrate(model, q, dq)
        tau = tau0
        if not sampled:
            try:
                tau = np.asarray(controller.compute(t, qq, vv), float)
            except VddoError:
                tau = tau0
        return plant.acceleration(t, qq, vv, plant.saturated(tau))

    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    scale = max(1.0, float(np.abs(v).max()))
    for i in range(2 * n):
        e = 1e-6 * (scale if i >= n else 1.0)
        d = np.zeros(2 * n)
        d[i] = e
        with np.errstate(all="ignore"):
            ap = f(d[:n], v + d[n:])
            am = f(-d[:n], v - d[n:])
        A[n:, i] = (ap - am) / (2 * e)
        tick()
    controller.reset()
    plant.reset()
    if not np.isfinite(A).all():
        tick()
        return np.zeros(0, complex)
    rates = np.linalg.eigvals(A)
    tick()
    holds = [h.omega for h in plant.holds]
    return np.concatenate((rates, -np.repeat(np.asarray(holds, float), 2)))


def analyse(sim, q0: np.ndarray, v0: np.ndarray | None, progress: bool | None = None) -> Analysis:
    """The margins of a simulator's steps at (q0, v0), and the substeps it should use.

    Its cost: 4n evaluations of the closed loop's acceleration and one 2n×2n eigenvalue problem
    per state (the start and its projection), plus the ZOH analysis (one m×m
    eigendecomposition per state where the gains commute with Λ_x⁻¹, else a bounded search of
    2m×2m problems, :mod:`vddo.sim.zoh`): seconds at n = 200. ``progress``: a bar on stderr
    past one second (None: where stderr is a terminal)."""
    n = sim.plant.model.nv
    bar = _Bar(progress, 2 * (2 * n + 1) + 2)
    try:
        return _analyse(sim, q0, v0, bar)
    finally:
        bar.close()


def _analyse(sim, q0, v0, bar: _Bar) -> Analysis:
    plant, ctrl = sim.plant, sim.controller
    v0 = np.zeros(plant.model.nv) if v0 is None else np.asarray(v0, float)
    rates = closed_loop_rates(plant, ctrl, np.asarray(q0, float), v0, tick=bar)
    q_star = project(ctrl, np.asarray(q0, float))
    if q_star is not None:  # where the run is headed: the constraint rates change along it
        rates = np.concatenate((rates, closed_loop_rates(plant, ctrl, q_star, 0 * v0, tick=bar)))
    else:
        bar(2 * plant.model.nv + 1)
    auto = sim.substeps_requested == "auto"
    warnings = []
    if auto:
        s = auto_substeps(sim.dt, rates)
        if s is None:
            s = MAX_SUBSTEPS
            warnings.append(
                f"the closed loop's fastest rate {np.abs(rates).max():.3g} 1/s needs more than "
                f"{MAX_SUBSTEPS} RK4 substeps per tick of {sim.dt:g} s; reduce the gains or dt"
            )
    else:
        s = int(sim.substeps_requested)
        if not rk4_safe(sim.dt / s, rates):
            need = auto_substeps(sim.dt, rates)
            warnings.append(
                f"substeps = {s}: h·|λ|max = {sim.dt / s * np.abs(rates).max():.3g} is beyond "
                f"{MARGIN:g} of RK4's stability region (real-axis limit {RK4_REAL_LIMIT:.3f}); "
                + (f"use substeps ≥ {need} or 'auto'" if need else "reduce the gains or dt")
            )
    a = Analysis(rates, s, auto, sim.dt, warnings=warnings)
    _zoh(a, sim, [(np.asarray(q0, float), v0), (q_star, 0 * v0)], bar)
    return a


def project(ctrl, q0: np.ndarray) -> np.ndarray | None:
    """q0 moved onto the controller's constraint submanifold (:func:`vddo.task.projection.project`),
    or None (no constraint map, or no convergence)."""
    cmap = getattr(ctrl, "cmap", None)
    if cmap is None:
        return None
    from vddo.task.projection import project as project_on

    try:
        return project_on(cmap, q0)
    except (VddoError, np.linalg.LinAlgError):
        return None


def _zoh(a: Analysis, sim, states, bar: _Bar) -> None:
    """The sampled constraint loop's ZOH margins at the worst of ``states`` (q, v) pairs."""
    ctrl = sim.controller
    law = getattr(ctrl, "constraint", None)
    if not ctrl.sampled or law is None or not hasattr(law, "K_x"):
        bar(len(states))
        return
    worst = None
    for q, v in states:
        if q is None:
            bar()
            continue
        try:
            L = np.linalg.inv(ctrl.ts.update(q, v).Lambda_x)
        except (VddoError, np.linalg.LinAlgError, ConfigError):
            bar()
            continue
        rho = RadiusFunction(L @ law.K_x, L @ law.D_x)
        if not rho.cheap:  # the dense path: its 2m×2m eigenvalue problems are the steps
            rho.tick = bar
            bar.more(dense_limit_evaluations() + 1)
        limit = zoh_stability_limit(sim.dt, rho.A_K, rho.A_D, rho)
        bar()
        if worst is None or limit < worst[0]:
            worst = (limit, rho)
    if worst is None:
        return
    limit, rho = worst
    a.zoh_rho = float(rho(sim.dt)[0])
    a.zoh_dt_limit = limit
    if sim.dt >= ZOH_DT_MARGIN * a.zoh_dt_limit:
        state = "unstable" if a.zoh_rho >= 1.0 else "close to instability"
        a.warnings.append(
            f"the sampled constraint loop is {state} at dt = {sim.dt:g} s (ZOH spectral radius "
            f"{a.zoh_rho:.4g}; it reaches 1 at dt = {a.zoh_dt_limit:.3g} s): use dt ≤ "
            f"{ZOH_DT_MARGIN * a.zoh_dt_limit:.3g} s or smaller K_x/D_x"
        )


def consistency(tr, model, window: float = 2.0) -> tuple[float | None, float | None]:
    """(integration_error_max, qv_consistency_max) of a run, relative to its largest per-tick
    increments: the step-doubling differences the simulator measured (δq, δv) over
    max_k |Δq_k|, max_k |Δv_k|; and, over the final ``window`` [s], max_k |Δq_k −
    ΔT(v_k + v_{k+1})/2| over max_k |Δq_k| there. The trapezoid rule is O(ΔT³) along a motion
    the ticks resolve: a run whose stored v is not dq/dt (a spurious fixed point of a too
    coarse step) fails it; a fast transient integrated with substeps legitimately breaks it
    within a tick, hence the final window only."""
    Q, V = tr.q, tr.v
    if len(Q) < 2:
        return None, None
    se = getattr(tr, "step_errors", None)
    err = None
    if se is not None and len(se):
        dQ_all, dV_all = _increments(Q, model), np.diff(V, axis=0)
        err = float(
            max(
                se[:, 1].max() / max(float(np.abs(dQ_all).max()), 1e-12),
                se[:, 2].max() / max(float(np.abs(dV_all).max()), 1e-12),
            )
        )
    t = tr.t
    keep = t >= t[-1] - window - 1e-9
    Q, V = Q[keep], V[keep]
    if len(Q) < 2:
        return err, None
    dt = float(tr.meta.get("dt") or (tr.t[1] - tr.t[0]))
    dQ = _increments(Q, model)
    # relative to the motion the ticks carry, in q or in ΔT·v: a tick-rate oscillation keeps q
    # still while v flips, and 1e-7/1e-7 is no evidence of a coarse step
    q_scale = max(float(np.abs(dQ).max()), dt * float(np.abs(V).max()), 1e-12)
    trap = np.abs(dQ - 0.5 * dt * (V[1:] + V[:-1])).max()
    return err, float(trap / q_scale)


def _increments(Q: np.ndarray, model) -> np.ndarray:
    """Δq_k = q_{k+1} ⊖ q_k (tangent space)."""
    if model.nq == model.nv:
        return np.diff(Q, axis=0)
    return np.array([pin.difference(model, Q[k], Q[k + 1]) for k in range(len(Q) - 1)])
