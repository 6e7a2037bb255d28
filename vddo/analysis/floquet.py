"""The limit cycle of a closed loop: period, Poincaré section, convergence time, and the Floquet
multipliers of the monodromy map by central finite differences of full simulations.

For a continuous controller the map is the time-T flow of the closed loop from a point x* of the
converged orbit, Φ = ∂x(T)/∂x(0) in tangent coordinates (δq through ``pin.integrate``, δv), with
T the measured period: one multiplier is the trivial one (≈ 1, along the flow; its distance to 1
is a self-check), the others say how fast the orbit attracts (|λ| < 1: stable). For a sampled
controller the map is stroboscopic, N = round(T/ΔT) ticks from a tick on the orbit (a law's own
memory, ZDA-VDDO's u_{k−1}, is not perturbed: its multiplier is not among those reported).
Every multiplier is computed with two step sizes, which must agree. The 1 + 8n flows of both
run as one batched rollout (:func:`vddo.scenario.rollout.run_batch`: on threads, copies of a
scenario's simulator); :func:`monodromy_serial` is the one-after-another reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vddo.control import logs
from vddo.dynamics.rk4 import rk4_step
from vddo.exceptions import ConfigError
from vddo.scenario.rollout import run_batch
from vddo.scenario.scenario import Scenario
from vddo.sim.simulator import Simulator
from vddo.sim.trajectory import Trajectory


@dataclass
class Section:
    """Upward crossings of y(t) = level: y is the phase coordinate, or the joint moving most."""

    name: str
    level: float
    times: np.ndarray  # crossing times [s], interpolated between ticks
    ticks: np.ndarray  # the tick just before each crossing


def section(tr: Trajectory, window: float | None = None) -> Section:
    """The Poincaré section of a run over its last ``window`` seconds (default: its second
    half): upward crossings of the phase coordinate s (or of the joint with the largest range)
    through its mean."""
    t = tr.t_ticks
    keep = t >= (t[-1] / 2 if window is None else t[-1] - window)
    if logs.S in tr.logs:
        y, name = tr.logs[logs.S].reshape(len(t), -1)[:, 0], "phase coordinate"
    else:
        Q = tr.q[: len(t)]
        j = int(np.argmax(np.ptp(Q[keep], axis=0)))
        y, name = Q[:, j], f"q[{j}]"
    level = float(np.nanmean(y[keep]))
    z = y - level
    idx = np.nonzero(keep[:-1] & (z[:-1] < 0) & (z[1:] >= 0))[0]
    times = t[idx] - z[idx] * (t[idx + 1] - t[idx]) / (z[idx + 1] - z[idx])
    return Section(name, level, times, idx)


def period(sec: Section) -> float | None:
    """Mean spacing of the section crossings [s] (None with fewer than two)."""
    return float(np.mean(np.diff(sec.times))) if len(sec.times) >= 2 else None


def convergence_time(tr: Trajectory, summary_criteria, orbits=(), H_d=None) -> float | None:
    """The first time after which every per-tick error stays below the verdict thresholds
    (orbit distance, |x|, |H − H_d|/H_d); None if they are not all below at the end."""
    from vddo.sim.orbit_distance import distance_to_orbit

    t = tr.t_ticks
    ok = np.ones(len(t), bool)
    L = tr.logs
    if logs.X in L:
        ok &= np.abs(L[logs.X].reshape(len(t), -1)).max(axis=1) <= summary_criteria.constraint_tol
    if logs.H_TILDE in L and H_d:
        ok &= np.abs(L[logs.H_TILDE]) / H_d <= summary_criteria.energy_tol
    if orbits and logs.S in L:
        S = L[logs.S].reshape(len(t), -1)
        Sd = L[logs.S_DOT].reshape(len(t), -1)
        for i, o in enumerate(orbits):
            P = np.c_[o.norm.theta_bar(S[:, i]), o.norm.omega_bar(Sd[:, i])]
            fin = np.isfinite(P).all(axis=1)
            d = np.full(len(t), np.inf)
            d[fin] = distance_to_orbit(P[fin], o)
            ok &= d <= summary_criteria.orbit_tol
    if not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return float(t[bad[-1] + 1]) if len(bad) else 0.0


def flow(sim: Simulator, q: np.ndarray, v: np.ndarray, T: float, analysis=None):
    """The closed loop's state after T seconds from (q, v): a continuous controller by RK4
    steps of the simulator's size and a last partial step (T need not be a multiple of ΔT); a
    sampled one by round(T/ΔT) ticks of the simulator itself."""
    ctrl, plant = sim.controller, sim.plant
    if ctrl.sampled:
        N = max(1, int(round(T / sim.dt)))
        tr = sim.run(q, v, N * sim.dt, analysis=analysis)
        return tr.q[-1], tr.v[-1]
    ctrl.reset()
    plant.reset()
    plant.begin_tick(0.0, q)

    def torque(ts, qs, vs):
        return plant.saturated(ctrl.compute(ts, qs, vs))

    h = sim.dt / max(1, sim.substeps)
    n_full = int(np.floor(T / h + 1e-9))
    t = 0.0
    for _ in range(n_full):
        q, v = rk4_step(plant, t, q, v, h, torque, sim._integrate)
        t += h
    rest = T - n_full * h
    if rest > 1e-12:
        q, v = rk4_step(plant, t, q, v, rest, torque, sim._integrate)
    return q, v


def monodromy_serial(sim: Simulator, q: np.ndarray, v: np.ndarray, T: float, eps: float):
    """Φ ∈ R^{2n×2n}: central differences of :func:`flow` over T in tangent coordinates, each
    column from perturbations ±eps (scaled by the state's size) of one coordinate; the 4n + 1
    flows one after another. The reference of :func:`monodromy`, which runs them as one batch."""
    model = sim.plant.model
    n = model.nv
    an = sim.analyse(q, v)
    sim.substeps = an.substeps
    q_ref, v_ref = flow(sim, q.copy(), v.copy(), T, an)
    scale = np.r_[np.ones(n), np.full(n, max(1.0, float(np.abs(v).max())))]
    Phi = np.zeros((2 * n, 2 * n))
    for i in range(2 * n):
        d = np.zeros(2 * n)
        d[i] = eps * scale[i]
        outs = []
        for sgn in (1.0, -1.0):
            qq = pin.integrate(model, q, sgn * d[:n])
            qT, vT = flow(sim, qq, v + sgn * d[n:], T, an)
            outs.append(np.r_[pin.difference(model, q_ref, qT), vT - v_ref])
        Phi[:, i] = (outs[0] - outs[1]) / (2 * d[i])
    return Phi


def flows(target, Q0: np.ndarray, V0: np.ndarray, T: float, analysis, threads=None) -> list:
    """:func:`flow` from each start (rows of Q0, V0) as one batched rollout
    (:func:`vddo.scenario.rollout.run_batch`; on threads where ``target`` is a Scenario, one
    thread for a bare Simulator). A continuous controller: the whole ticks in the batch
    (``substeps`` RK4 steps of h each, as :func:`flow` steps), the rest of T (fewer than
    ``substeps`` steps of h and a partial one) by :func:`rk4_step` here."""
    sim = target.simulator if isinstance(target, Scenario) else target
    ticks = max(1, int(round(T / sim.dt)))
    steps, rest = 0, 0.0
    if not sim.controller.sampled:
        sub = max(1, analysis.substeps)
        h = sim.dt / sub
        n_full = int(np.floor(T / h + 1e-9))
        ticks, steps, rest = n_full // sub, n_full % sub, T - n_full * h
    ends = [(q, v) for q, v in zip(Q0, V0, strict=True)]
    if ticks:
        ends = run_batch(
            target,
            Q0,
            V0,
            threads=threads,
            t_final=ticks * sim.dt,
            analysis=analysis,
            fail_fast=True,
            keep=lambda tr: (tr.q[-1].copy(), tr.v[-1].copy()),  # the end state, not the run
        )
        for res in ends:
            if isinstance(res, BaseException):
                raise res
    if steps or rest > 1e-12:
        ends = [_finish(sim, q, v, ticks * sim.dt, steps, rest, analysis) for q, v in ends]
    return ends


def _finish(sim: Simulator, q, v, t: float, steps: int, rest: float, analysis):
    """``steps`` RK4 steps of h = ΔT/substeps and one of ``rest`` seconds from (q, v) at t."""
    ctrl, plant = sim.controller, sim.plant
    ctrl.reset()
    plant.reset()
    plant.begin_tick(t, q)

    def torque(ts, qs, vs):
        return plant.saturated(ctrl.compute(ts, qs, vs))

    h = sim.dt / max(1, analysis.substeps)
    for _ in range(steps):
        q, v = rk4_step(plant, t, q, v, h, torque, sim._integrate)
        t += h
    if rest > 1e-12:
        q, v = rk4_step(plant, t, q, v, rest, torque, sim._integrate)
    return q, v


def monodromies(target, q: np.ndarray, v: np.ndarray, T: float, steps, threads=None) -> list:
    """:func:`monodromy_serial` for each step size in ``steps``, every flow (the reference and
    ±eps per coordinate for each eps: 1 + 4n·len(steps)) in one batch (:func:`flows`)."""
    sim = target.simulator if isinstance(target, Scenario) else target
    model = sim.plant.model
    n = model.nv
    an = sim.analyse(q, v)
    sim.substeps = an.substeps
    scale = np.r_[np.ones(n), np.full(n, max(1.0, float(np.abs(v).max())))]
    Q0, V0, deltas = [q.copy()], [v.copy()], []
    for eps in steps:
        for i in range(2 * n):
            d = np.zeros(2 * n)
            d[i] = eps * scale[i]
            deltas.append(d[i])
            for sgn in (1.0, -1.0):
                Q0.append(pin.integrate(model, q, sgn * d[:n]))
                V0.append(v + sgn * d[n:])
    ends = flows(target, np.array(Q0), np.array(V0), T, an, threads)
    q_ref, v_ref = ends[0]
    outs = [np.r_[pin.difference(model, q_ref, qT), vT - v_ref] for qT, vT in ends[1:]]
    Phis = []
    for k in range(len(steps)):
        cols = range(k * 2 * n, (k + 1) * 2 * n)
        Phi = np.column_stack([(outs[2 * c] - outs[2 * c + 1]) / (2 * deltas[c]) for c in cols])
        Phis.append(Phi)
    return Phis


def monodromy(target, q: np.ndarray, v: np.ndarray, T: float, eps: float, threads=None):
    """Φ ∈ R^{2n×2n} of :func:`monodromy_serial`, its 4n + 1 flows as one batched rollout."""
    return monodromies(target, q, v, T, (eps,), threads)[0]


@dataclass
class Floquet:
    multipliers: np.ndarray  # all eigenvalues of Φ (complex), |λ| descending
    trivial: complex  # the one closest to 1
    max_nontrivial_modulus: float
    step_sizes: tuple[float, float]
    step_agreement: float  # max |λ(eps1) − λ(eps2)| over the multipliers, matched by order

    @property
    def stable(self) -> bool:
        return self.max_nontrivial_modulus < 1.0

    @property
    def trivial_error(self) -> float:
        return float(abs(self.trivial - 1.0))


def floquet(
    sim: Simulator | Scenario,
    q: np.ndarray,
    v: np.ndarray,
    T: float,
    steps=(1e-5, 1e-6),
    threads: int | None = None,
) -> Floquet:
    """The multipliers at (q, v) on the orbit of period T, with two step sizes checked; the
    flows of both in one batch, on ``threads`` threads where ``sim`` is a Scenario (copies of
    its simulator), on one for a bare Simulator."""
    if not (T and np.isfinite(T) and T > 0):
        raise ConfigError(f"no period to analyse (T = {T!r}): the run shows no limit cycle")
    lams = []
    for Phi in monodromies(sim, q, v, T, steps, threads):
        lam = np.linalg.eigvals(Phi)
        lams.append(lam[np.argsort(-np.abs(lam), kind="stable")])
    lam = lams[-1]
    agree = float(np.max(np.abs(np.sort_complex(lams[0]) - np.sort_complex(lams[1]))))
    k = int(np.argmin(np.abs(lam - 1.0)))
    rest = np.delete(lam, k)
    return Floquet(
        lam, complex(lam[k]), float(np.abs(rest).max()) if rest.size else 0.0, tuple(steps), agree
    )


def loop_integral(tr: Trajectory, f: np.ndarray, t0: float, T: float) -> float:
    """∫ f dt over [t0, t0 + T] from per-tick samples (trapezoid, ends interpolated)."""
    t = tr.t_ticks
    tt = np.linspace(t0, t0 + T, 4001)
    return float(np.trapezoid(np.interp(tt, t, f), tt))
