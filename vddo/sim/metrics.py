"""Metrics of a run and its verdict: orbit RMSE (M10), orbit distance, energy and constraint errors
over a final window, effort and joint-limit excursions.

Logged quantities are NaN at the ticks where the law was incomputable; every windowed metric
ignores those samples (they are counted in ``incomputable_ticks``) and is None when no sample is
left. :func:`summarize` gathers everything into one strict-JSON-ready dict with a ``verdict``:

- ``"diverged"``    the simulation blew up (the summary holds the time and the state);
- ``"incomputable"`` the law could not be computed at any tick, or the metrics the verdict needs
  are undefined;
- ``"unresolved"``  the integration step was too coarse for the run's dynamics: the step-doubling
  error or the q–v trapezoid inconsistency exceeds :data:`vddo.sim.stability.TOLERANCE` (what is
  stored is not the model's motion, so no convergence claim is made);
- ``"not_converged"`` a criterion of :class:`Criteria` failed (each failure is a reason);
- ``"converged"``   every criterion held.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from vddo.control import logs
from vddo.sim.motion import joint_travel, tick_oscillation
from vddo.sim.orbit_distance import (
    distance_to_curve,  # noqa: F401 (its former home)
    distance_to_orbit,
)
from vddo.sim.phase_metrics import orbit_distances, phase_pairs, worst_label
from vddo.sim.stability import TOLERANCE, consistency
from vddo.sim.windows import (
    final_window,
    halves,
    window_max_abs,
    window_mean_abs,
    window_rows,
)

if TYPE_CHECKING:
    from vddo.exceptions import DivergenceError
    from vddo.model import Robot
    from vddo.phase.coupling import PhaseCoupling
    from vddo.phase.orbits import Orbit
    from vddo.sim.trajectory import Trajectory
    from vddo.task.state import ConstraintMap

VERDICTS = ("converged", "not_converged", "unresolved", "diverged", "incomputable")


@dataclass(frozen=True)
class Criteria:
    """What "converged" means (all must hold, over the final ``window`` of the run).

    Attributes:
        window: length of the final window [s].
        constraint_tol: max over the window and the rows of |x_i| [m or rad].
        orbit_tol: RMS distance of the normalised phase point (θ̄, ω̄) to the desired curve.
        energy_tol: mean |H − H_d| / H_d.
        effort_tol: max over ticks (outside holds) and joints of |τ_i| / effort limit_i (1: the
            commanded torque never exceeded a limit).
        joint_limit_tol: largest excursion beyond a URDF position limit [m or rad].
        phase_tol: the largest RMS over the window of a coupled pair's phase error
            wrap(φ_j − φ_i − Δ) [rad] (k phase coordinates with a coupling).
        settle_fraction: the settling test: each error criterion is also evaluated over the
            first and the second half of the final window; the run is still settling (not
            converged) if the two differ by more than ``settle_fraction`` × its tolerance.
            Runs shorter than one window skip the test (``settling.tested`` says so).
        runaway_travel: a joint farther than this from its start [m or rad] anywhere in the
            run makes the verdict ``diverged`` (a state running away without a NaN).
        runaway_effort: so does a commanded torque above this multiple of an effort limit.
    """

    window: float = 2.0
    constraint_tol: float = 1e-3
    orbit_tol: float = 0.05
    energy_tol: float = 0.01
    effort_tol: float = 1.0
    joint_limit_tol: float = 1e-4
    phase_tol: float = 0.05
    settle_fraction: float = 0.1
    runaway_travel: float = 100.0
    runaway_effort: float = 1e3


def orbit_rmse_batch(t: np.ndarray, xi: np.ndarray, mask: np.ndarray, window: float = 2.0) -> float:
    """Letter's M10: per trial mean of ξ² over the last ``window`` seconds, averaged over the
    trials selected by ``mask`` (columns of ``xi`` ∈ R^{(K+1)×B}), square root. NaN if none."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return float("nan")
    w = final_window(t, window)
    per_trial = np.mean(xi[w][:, mask] ** 2, axis=0)
    return float(np.sqrt(per_trial.mean()))


def orbit_rmse(t: np.ndarray, xi: np.ndarray, window: float = 2.0) -> float | None:
    """M10 for one trajectory: sqrt(mean ξ² over the last ``window`` seconds); None if no
    computable tick lies in the window."""
    w = window_rows(t, xi, window)
    return float(np.sqrt(np.mean(w**2))) if w.size else None


def orbit_distance_windows(
    t: np.ndarray, s: np.ndarray, s_dot: np.ndarray, orbit: Orbit, window: float = 2.0
) -> tuple[float | None, float | None, float | None]:
    """RMS distance over the final window, and over its first and second halves (for the
    settling test); the curve is contoured once (None where no computable tick is left)."""
    t = np.asarray(t)
    if not len(t):
        return None, None, None
    span = final_window(t, window)
    P = np.c_[orbit.norm.theta_bar(s), orbit.norm.omega_bar(s_dot)][span]
    ok = np.isfinite(P).all(axis=1)
    if not ok.any():
        return None, None, None
    d = np.full(len(P), np.nan)
    d[ok] = distance_to_orbit(P[ok], orbit)
    late = final_window(t, 0.5 * window)[span]
    out = []
    for m in (np.ones_like(late), ~late, late):
        dm = d[m & ok]
        out.append(float(np.sqrt(np.mean(dm**2))) if dm.size else None)
    return out[0], out[1], out[2]


def effort(tau: np.ndarray, limit: np.ndarray) -> tuple[float | None, float | None]:
    """(max over ticks and joints of |τ_i|/limit_i, fraction of ticks with any |τ_i| > limit_i);
    joints without a limit do not count; None when no joint has one or no tick ran."""
    lim = np.asarray(limit, float)
    has = np.isfinite(lim) & (lim > 0)
    if not has.any() or len(tau) == 0:
        return None, None
    r = np.abs(np.asarray(tau)[:, has]) / lim[has]
    return float(r.max()), float(np.mean((r > 1.0 + 1e-12).any(axis=1)))


def joint_limit_excursions(robot: Robot, q: np.ndarray) -> dict[str, float]:
    """Per 1-DOF joint with finite position limits: max over the run of how far q went beyond
    [lower, upper] [m or rad] (0 when it stayed within)."""
    m = robot.model
    lo, hi = np.asarray(m.lowerPositionLimit), np.asarray(m.upperPositionLimit)
    out = {}
    for j in range(1, m.njoints):
        if m.nqs[j] != 1 or m.nvs[j] != 1:  # continuous and multi-DOF joints have no bounds here
            continue
        i = m.idx_qs[j]
        if not (np.isfinite(lo[i]) and np.isfinite(hi[i]) and hi[i] > lo[i]):
            continue
        qi = q[:, i]
        out[m.names[j]] = float(max(0.0, np.max(lo[i] - qi), np.max(qi - hi[i])))
    return out


def summarize(
    tr: Trajectory,
    robot: Robot,
    cmap: ConstraintMap | None = None,
    orbits: Sequence[Orbit] = (),
    H_d: float | None = None,
    criteria: Criteria | None = None,
    divergence: DivergenceError | None = None,
    holds: Sequence[tuple[float, float]] = (),
    coordinates: Sequence[str] = (),
    coupling: PhaseCoupling | None = None,
) -> dict[str, Any]:
    """The summary of a run with its verdict (see the module docstring).

    Args:
        tr: the trajectory (for a diverged run, the part simulated before the divergence).
        robot: the plant's robot (effort and position limits).
        cmap: the constraint map, or None for per-joint controllers (no constraint error).
        orbits: the desired orbits, one per phase coordinate (logs "s", "s_dot" columns).
        H_d: the desired energy of an energy null-space law.
        criteria: the thresholds (defaults of :class:`Criteria`).
        divergence: the :class:`~vddo.exceptions.DivergenceError` that ended the run, if any.
        holds: (t_start, t_end) [s] of the holds; their ticks do not count for the effort
            criterion (``max_effort_ratio`` still covers every tick).
        coordinates: the phase coordinates' names, one per orbit (``orbit_distances``).
        coupling: the coupling of k phase coordinates, if any (``phase_pairs`` and the
            ``phase_tol`` criterion).
    """
    c = criteria or Criteria()
    t, L, w = tr.t_ticks, tr.logs, c.window
    K = len(t)
    span = min(w, float(tr.t[-1]))  # what "the last w seconds" covers in a shorter run
    out: dict = {"verdict": None, "converged": None, "reasons": []}
    reasons = out["reasons"]
    halves_of: dict = {}  # each error criterion over the two halves of the final window
    orbit_what = "orbit distance (RMS, normalised)"
    if logs.XI in L and K:
        out["orbit_rmse"] = orbit_rmse(t, L[logs.XI], w)
        S = L[logs.S].reshape(K, -1)
        Sd = L[logs.S_DOT].reshape(K, -1)
        dd = [orbit_distance_windows(t, S[:, i], Sd[:, i], o, w) for i, o in enumerate(orbits)]
        d = [x[0] for x in dd]
        out["orbit_distance_rms"] = _max_or_none(d)
        out["orbit_distances"] = orbit_distances(coordinates, d)  # each phase coordinate's
        orbit_what += worst_label(coordinates, d)
        halves_of["orbit_distance_rms"] = (
            _max_or_none([x[1] for x in dd]),
            _max_or_none([x[2] for x in dd]),
        )
    else:
        out["orbit_rmse"] = None
        if orbits:
            out["orbit_distance_rms"] = None
    if coupling is not None and K:  # the phase errors of the coupled pairs
        pp = phase_pairs(t, L, coupling, coordinates, w)
        out["phase_pairs"], out["phase_error_rms"], halves_of["phase_error_rms"] = pp
    if cmap is not None:
        x = L.get(logs.X)  # absent when no tick was computable
        xw = x.reshape(K, cmap.m) if x is not None else np.full((K, cmap.m), np.nan)
        rows, units = [], []
        for term, sl in zip(cmap.terms, cmap.slices, strict=True):
            for r in range(sl.start, sl.stop):
                rows.append(window_max_abs(t, xw[:, r], w) if K else None)
                units.append(term.unit)
        out["constraint_error_final"] = _max_or_none(rows)
        halves_of["constraint_error_final"] = halves(t, xw, w, window_max_abs)
        out["constraint_errors"] = [
            {"row": nm, "unit": u, "final": e}
            for nm, u, e in zip(_row_names(cmap), units, rows, strict=True)
        ]
    else:
        out["constraint_error_final"] = None
    if logs.H_TILDE in L:
        e = window_mean_abs(t, L[logs.H_TILDE], w)
        out["energy_error_final"] = e
        out["energy_error_relative"] = None if e is None or not H_d else e / H_d
        if H_d:
            halves_of["energy_error_relative"] = tuple(
                None if x is None else x / H_d
                for x in halves(t, L[logs.H_TILDE], w, window_mean_abs)
            )
    ratio, frac = effort(tr.tau, robot.effort_limit)
    out["max_effort_ratio"], out["saturated_fraction"] = ratio, frac
    free = np.ones(K, bool)
    for t0, t1 in holds:  # a person holding the robot is not the controller's effort to judge
        free &= ~((t >= t0 - 1e-9) & (t < t1 - 1e-9))
    ratio_free, frac_free = effort(tr.tau[free], robot.effort_limit)
    if holds:
        out["max_effort_ratio_outside_holds"] = ratio_free
    exc = joint_limit_excursions(robot, tr.q)
    out["joint_limit_excursion_max"] = max(exc.values(), default=0.0)
    out["joint_limit_excursions"] = exc
    err, qv = consistency(tr, robot.model, w)
    out["integration_error_max"], out["qv_consistency_max"] = err, qv
    integ = tr.meta.get("integration") or {}
    out["integration"] = {
        k: integ.get(k)
        for k in (
            "substeps",
            "substeps_auto",
            "h_lambda",
            "rk4_safe",
            "zoh_spectral_radius",
            "zoh_dt_limit",
            "warnings",
        )
    }
    # an equilibrium of the law (the letter's "still" trials): the state never left its start
    out["state_moved"] = bool(
        len(tr.q) > 1
        and (np.nanmax(np.abs(tr.q - tr.q[0])) > 1e-12 or np.nanmax(np.abs(tr.v - tr.v[0])) > 1e-12)
    )
    out["incomputable_ticks"] = int(tr.incomputable_ticks)
    out["stopped_incomputable_at"] = tr.stopped_incomputable_at
    out["sim_seconds"] = float(tr.t[-1])
    out["loop"] = tr.meta.get("loop")  # "compiled" or "python" (vddo.sim.compiled)
    out["wall_seconds"] = float(tr.wall_seconds)
    out["engine"] = tr.meta.get("engine", "pinocchio")
    touch = _contacts(out, tr, w)  # a MuJoCo plant's contact logs (vddo.plant.mujoco_plant)

    travel = joint_travel(tr, robot.model)
    out["max_joint_travel"] = travel
    runaway = []
    if travel is not None and travel > c.runaway_travel:
        runaway.append(f"a joint travelled {travel:.3g} m/rad from its start")
    if ratio is not None and ratio > c.runaway_effort:
        runaway.append(f"the commanded torque reached {ratio:.3g}× the effort limit")
    osc = tick_oscillation(tr, w)
    out["tick_oscillation"] = osc
    long_enough = bool(K) and float(tr.t[-1]) >= w - 1e-9
    out["settling"] = {
        "halves": {k: list(v) for k, v in halves_of.items()},
        "tested": long_enough,
    }

    if divergence is not None:
        verdict = "diverged"
        out["divergence"] = {
            "t": divergence.t,
            "q": None if divergence.q is None else np.asarray(divergence.q).tolist(),
            "v": None if divergence.v is None else np.asarray(divergence.v).tolist(),
            "message": " ".join(str(divergence).split()),
        }
        reasons.append(f"the simulation diverged at t = {divergence.t:.4g} s")
    elif runaway:
        verdict = "diverged"
        reasons.append(
            "the state ran away (" + "; ".join(runaway) + "): the law cannot follow this orbit "
            "from this start, or the gains are far too high"
        )
    elif K == 0 or tr.incomputable_ticks >= K:
        verdict = "incomputable"
        reasons.append("the law was incomputable at every tick")
    elif osc is not None:
        verdict = "not_converged"
        limit = out["integration"].get("zoh_dt_limit")
        dt = float(tr.meta.get("dt") or 0.0)
        lim = f" (its zero-order-hold limit is {limit * 1e3:.3g} ms)" if limit else ""
        reasons.append(
            f"a tick-rate oscillation: v of joint {robot.joint_of_v(osc['joint'])!r} alternates "
            f"by ±{osc['amplitude']:.3g} m/s or rad/s every tick — the sampled loop is unstable "
            f"at dt = {dt * 1e3:.3g} ms{lim}: lower "
            "[simulation] dt or the gains (substeps cannot help)"
        )
    elif (err is not None and err > TOLERANCE) or (qv is not None and qv > TOLERANCE):
        verdict = "unresolved"
        reasons.append(
            f"the step is too coarse for the dynamics (step-doubling error {_g(err)}, q–v "
            f"inconsistency {_g(qv)} > {TOLERANCE:g}): raise substeps (or 'auto'), or lower "
            "the gains or dt"
        )
    else:
        needed = []
        if "orbit_distance_rms" in out:
            needed.append(("orbit_distance_rms", c.orbit_tol, orbit_what))
        if "phase_error_rms" in out:
            needed.append(("phase_error_rms", c.phase_tol, "phase error of a pair (RMS) [rad]"))
        if "energy_error_relative" in out:
            needed.append(("energy_error_relative", c.energy_tol, "energy error |H − H_d|/H_d"))
        if cmap is not None:
            needed.append(("constraint_error_final", c.constraint_tol, "constraint error [m/rad]"))
        undefined = [k for k, _, _ in needed if out[k] is None]
        if undefined:
            verdict = "incomputable"
            reasons.append(f"undefined over the last {span:.3g} s: {', '.join(undefined)}")
        else:
            for k, tol, what in needed:
                if not out[k] <= tol:
                    reasons.append(f"{what} {out[k]:.3g} over the last {span:.3g} s > {tol:g}")
                elif long_enough and None not in halves_of.get(k, (None,)):
                    e0, e1 = halves_of[k]
                    if abs(e1 - e0) > c.settle_fraction * tol:
                        reasons.append(
                            f"still settling: {what} changed by {abs(e1 - e0):.3g} (from "
                            f"{e0:.3g} to {e1:.3g}) between the halves of the last {w:g} s, "
                            f"more than {c.settle_fraction:g} × its tolerance {tol:g}: a "
                            "longer t_final tells where it settles"
                        )
            if reasons and not out["state_moved"]:
                reasons.append(
                    "the state never left its start: it is an equilibrium of the law (e.g. plain "
                    "VDDO at rest where ∂ξ/∂ω̄ = 0, or an energy law at rest at its potential's "
                    'minimum): give [simulation] v0, or use [law] type = "zda"'
                )
            if tr.stopped_incomputable_at is not None:
                reasons.append(f"the run stopped at an incomputable tick, t = {tr.t[-1]:.4g} s")
            if ratio_free is not None and frac_free is not None and ratio_free > c.effort_tol:
                reasons.append(
                    f"commanded torque reached {ratio_free:.3g}× the effort limit "
                    f"({100 * frac_free:.2g} % of ticks saturated"
                    f"{' outside the holds' if holds else ''})"
                )
            if out["joint_limit_excursion_max"] > c.joint_limit_tol:
                j = max(exc, key=exc.__getitem__)
                reasons.append(f"joint {j!r} went {exc[j]:.3g} beyond its position limits")
            if touch is not None and touch[1]:  # said here, once
                reasons.append(f"{touch[0]}, within the last {span:.3g} s: an obstacle blocks it")
                touch = None
            verdict = "not_converged" if reasons else "converged"
    if touch is not None and verdict != "converged":
        reasons.append(touch[0])
    out["verdict"] = verdict
    out["converged"] = verdict == "converged"
    out["criteria"] = asdict(c)
    return out


def _contacts(out: dict, tr: Trajectory, w: float) -> tuple[str, bool] | None:
    """contact_ticks, max_contact_force [N] (and the model check) into ``out``; (what the
    contacts were, whether one lies in the final window), or None without contact logs."""
    out.update({k: tr.meta[k] for k in ("model_mismatch",) if k in tr.meta})
    if "contact_count" not in tr.logs:
        return None
    on = np.nan_to_num(tr.logs["contact_count"]) > 0
    out["contact_ticks"] = n = int(on.sum())
    out["max_contact_force"] = f = float(np.nanmax(tr.logs["contact_force"], initial=0.0))
    if not n:
        return None
    late = bool(on[final_window(tr.t_ticks, w)].any())
    return f"the robot touched an obstacle on {n} ticks (contact force up to {f:.3g} N)", late


def _max_or_none(xs: Sequence[float | None]) -> float | None:
    vals = [x for x in xs if x is not None]
    return max(vals) if vals and len(vals) == len(xs) else None


def _g(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def _row_names(cmap: ConstraintMap) -> list[str]:
    names = []
    for term in cmap.terms:
        names += [term.name] if term.dim == 1 else [f"{term.name}[{i}]" for i in range(term.dim)]
    return names
