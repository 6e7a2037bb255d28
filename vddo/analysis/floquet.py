"""The limit cycle of a closed loop: period, Poincaré section, convergence time, and the Floquet
multipliers of the monodromy map by central finite differences of full simulations.

For a continuous controller the map is the time-T flow of the closed loop from a point x* of the
converged orbit, Φ = ∂x(T)/∂x(0) in tangent coordinates (δq through ``pin.integrate``, δv), with
T the measured period: one multiplier is the trivial one (≈ 1, along the flow; its distance to 1
is a self-check), the others say how fast the orbit attracts (|λ| < 1: stable). For a sampled
controller the map is stroboscopic, N = round(T/ΔT) ticks from a tick on the orbit (a law's own
memory, ZDA-VDDO's u_{k−1}, is not perturbed: its multiplier is not among those reported).
Every multiplier is computed with two step sizes, which must agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vddo.control import logs
from vddo.dynamics.rk4 import rk4_step
from vddo.exceptions import ConfigError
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


def monodromy(sim: Simulator, q: np.ndarray, v: np.ndarray, T: float, eps: float) -> np.ndarray:
    """Φ ∈ R^{2n×2n}: central differences of :func:`flow` over T in tangent coordinates, each
    column from perturbations ±eps (scaled by the state's size) of one coordinate."""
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


def floquet(sim: Simulator, q: np.ndarray, v: np.ndarray, T: float, steps=(1e-5, 1e-6)) -> Floquet:
    """The multipliers at (q, v) on the orbit of period T, with two step sizes checked."""
    if not (T and np.isfinite(T) and T > 0):
        raise ConfigError(f"no period to analyse (T = {T!r}): the run shows no limit cycle")
    lams = []
    for eps in steps:
        lam = np.linalg.eigvals(monodromy(sim, q, v, T, eps))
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
