"""The joint torques that the ideal motion along a phase orbit needs, and the default orbit speed
that keeps them inside the effort limits.

On the submanifold the phase coordinate θ fixes the posture, q = q(θ) (the projection with the
extra row s(q) = θ), so the motion along the orbit is

    q̇ = q′(θ) ω,    q̈ = q″(θ) ω² + q′(θ) ω̇,    ω̇ = −ω ξ_θ / ξ_ω            (ξ̇ = 0, θ̇ = ω)

and the torque it needs, held joints' reactions included, is τ = RNEA(q, q̇, q̈) = g(q) + τ_d.
Run at a speed factor s along the same path (ω → sω, ω̇ → s²ω̇), τ_d scales by s² and g not:
the default speed is the largest s ≤ 1 with s²|τ_d,i| ≤ share·(τ_max,i − |g_i|) at every
sample, the motion taking at most ``share`` of what holding the posture leaves.
q′, q″ are central differences of q(θ) on a grid (a default's estimate, not an identity: 2 %
on the planar arm against the exact joint-space values, tests/scenario/test_orbit_effort.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from vddo.exceptions import VddoError
from vddo.task.projection import project

EFFORT_SHARE = 0.5
"""Share of each joint's effort limit the default orbit speed lets the ideal motion take (the
rest is for the constraint law's transients and the hold's error: the first-try survey's Kinova
and TIAGo saturate at full speed and converge at this share)."""


@dataclass(frozen=True)
class OrbitEffort:
    """Peak effort of the ideal motion along an orbit: ``ratio`` = max |τ_i|/τ_max,i at the
    orbit's own speed, at joint (velocity index) ``joint`` and phase point (``theta``,
    ``omega``); ``scale`` = the largest speed factor s ≤ 1 with s²|τ_d,i| ≤ share·(τ_max,i −
    |g_i|) everywhere (0 where gravity alone exceeds a limit)."""

    ratio: float
    joint: int
    theta: float
    omega: float
    scale: float


def _curve(orbit, samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(θ, ω, ω̇) [rad or m, per s, per s²] at points of ξ = 0, moving as θ̇ = ω."""
    n = orbit.norm
    pts = np.vstack(orbit.curve_bar(samples))
    th, om = n.theta(pts[:, 0]), n.omega(pts[:, 1])
    with np.errstate(all="ignore"):
        _, xt, xw = (np.asarray(a, float) + 0 * th for a in orbit.partials(th, om))
        omd = -om * xt / xw
        if orbit.even_in_omega and n.omega_c == 0:  # ξ_ω = 2α_ω²ω ∂ξ/∂(ω̄²): exact at ω = 0
            d2 = np.asarray(orbit.dxi_domega_sq(pts[:, 0], pts[:, 1]), float) + 0 * th
            omd = -xt / (2 * n.alpha_omega**2 * d2)
    ok = np.isfinite(omd)
    return th[ok], om[ok], omd[ok]


def _dgw(orbit, tb: float, wb: float, h: float) -> float:
    """|∂ξ_ω̄/∂ω̄| at (θ̄, ω̄) by a central difference of step h."""
    up, dn = (float(np.asarray(orbit.grad_bar(tb, wb + e)[1], float)) for e in (h, -h))
    return abs(up - dn) / (2 * h)


def bounded_flow(orbit, samples: int = 801) -> bool:
    """Whether the orbit's own flow has a bounded ω̇. At a θ-extreme of the curve on ω̄₀ (the
    image of ω = 0; ξ_ω̄ = 0 there) ω̇ = lim −ω ξ_θ/ξ_ω is finite iff ∂ξ_ω̄/∂ω̄ ≠ 0: not on a
    super-ellipse's flat extremes (n > 2: ξ_ω̄ ∝ ω̄^{n−1}), which no motion follows exactly and
    the law smooths. Singular points of the curve (∇ξ = 0, a spiric's pinch) are left out.
    ``samples``: the contour grid of :func:`vddo.phase.orbits.vertical_tangent_problem`, whose
    curve the orbit then holds already."""
    wb0 = float(orbit.norm.omega_bar(0.0))
    h = 1e-2 * orbit.extent_bar()
    with np.errstate(all="ignore"):
        for c in orbit.curve_bar(samples):
            gt, gw = (np.asarray(g, float) + 0 * c[:, 0] for g in orbit.grad_bar(c[:, 0], c[:, 1]))
            big = float(np.nanmax(np.hypot(gt, gw)))
            for k in np.nonzero(np.sign(c[:-1, 1] - wb0) * np.sign(c[1:, 1] - wb0) < 0)[0]:
                f = (wb0 - c[k, 1]) / (c[k + 1, 1] - c[k, 1])
                tb = float(c[k, 0] + f * (c[k + 1, 0] - c[k, 0]))
                g_t = float(np.asarray(orbit.grad_bar(tb, wb0)[0], float))
                if abs(g_t) < 0.05 * big:  # a singular point of the curve
                    continue
                d = [_dgw(orbit, tb, wb0, e) for e in (h, 0.1 * h)]
                if not d[1] >= 0.5 * d[0]:  # ∂ξ_ω̄/∂ω̄ → 0 at the extreme (it is ∝ |ω̄|^{n−2})
                    return False
    return True


def _postures(cmap, coord, q_start, grid: np.ndarray) -> np.ndarray | None:
    """q(θ) at each grid value by continuation from ``q_start`` (None if one is unreachable)."""
    Q = np.zeros((len(grid), cmap.robot.nq))
    x, J, Jd = np.zeros(1), np.zeros((1, cmap.robot.nv)), np.zeros((1, cmap.robot.nv))
    coord.fill(cmap.robot.update(q_start, np.zeros(cmap.robot.nv)), x, J, Jd)
    k0 = int(np.argmin(np.abs(grid - x[0])))
    for order in (range(k0, len(grid)), range(k0 - 1, -1, -1)):
        q = q_start
        for k in order:
            try:
                q = project(cmap, q, tol=1e-11, iterations=60, extra=(coord, float(grid[k])))
            except VddoError:
                return None
            Q[k] = q
    return Q


def orbit_effort(
    cmap, coord, orbit, q_start: np.ndarray, share: float = EFFORT_SHARE, points: int = 25
) -> OrbitEffort | None:
    """The peak effort along ``orbit`` of the phase coordinate ``coord`` on the submanifold of
    ``cmap`` (posture branch through ``q_start``, nq), and its speed factor (module docstring);
    None where the coordinate cannot reach the orbit's range, no joint has an effort limit or
    the orbit's own acceleration is unbounded (:func:`bounded_flow`)."""
    robot = cmap.robot
    model, data = robot.model, robot.model.createData()
    lim = np.asarray(robot.effort_limit, float)
    th, om, omd = _curve(orbit, 240)
    if th.size == 0 or not bounded_flow(orbit):
        return None
    lo, hi = float(th.min()), float(th.max())
    h = (hi - lo) / (points - 1) or 1e-3
    grid = np.linspace(lo - h, hi + h, points + 2)
    Q = _postures(cmap, coord, q_start, grid)
    if Q is None:
        return None
    D = np.array([pin.difference(model, Q[k], Q[k + 1]) for k in range(len(grid) - 1)]) / h
    d1 = 0.5 * (D[1:] + D[:-1])  # q′ at the interior grid points
    d2 = (D[1:] - D[:-1]) / h  # q″
    # the Pinocchio calls per curve point, then the ratios over all points at once
    tau, g = np.empty((len(th), robot.nv)), np.empty((len(th), robot.nv))
    for i, (t, w, wd) in enumerate(zip(th, om, omd, strict=True)):
        f = float(np.clip((t - grid[1]) / h, 0.0, points - 1 - 1e-9))
        k, a = int(f), f - int(f)
        q = pin.interpolate(model, Q[k + 1], Q[k + 2], a)
        dq = (1 - a) * d1[k] + a * d1[min(k + 1, points - 1)]
        ddq = (1 - a) * d2[k] + a * d2[min(k + 1, points - 1)]
        tau[i] = pin.rnea(model, data, q, dq * w, ddq * w**2 + dq * wd)
        g[i] = pin.computeGeneralizedGravity(model, data, q)
    ok = np.isfinite(lim) & (lim > 0)
    r = np.where(ok, np.abs(tau) / np.where(ok, lim, 1.0), 0.0)
    peak, where = 0.0, (0, 0.0, 0.0)
    rmax = r.max(axis=1)
    i = int(np.argmax(np.where(np.isnan(rmax), -np.inf, rmax)))  # the first largest ratio
    if r[i].max() > peak:
        peak, where = float(r[i].max()), (int(np.argmax(r[i])), float(th[i]), float(om[i]))
    d = np.abs(tau - g)  # ∝ s²
    with np.errstate(divide="ignore", invalid="ignore"):
        room = share * (lim - np.abs(g)) / d
    room = np.where(ok & (d > 1e-12 * np.maximum(lim, 1.0)), room, np.inf)
    per_point = room.min(axis=1)
    need = float(per_point[~np.isnan(per_point)].min(initial=np.inf))
    if not np.isfinite(lim).any():
        return None
    scale = float(np.sqrt(np.clip(need, 0.0, 1.0)))
    return OrbitEffort(peak, *where, scale=scale)


def orbit_speed(cmap, coord, orbit, q_start, given: bool, notes: list) -> OrbitEffort | None:
    """The default orbit speed: where ``[orbit] alpha_omega`` is not ``given`` and the ideal
    motion would take more than :data:`EFFORT_SHARE` of what gravity leaves of a joint's effort
    limit, α_ω is raised by 1/s (the same path, slower: ω and the period scale by s) and a note
    says so. Returns the effort at the speed the run uses (None where not computed)."""
    e = orbit_effort(cmap, coord, orbit, q_start)
    n = orbit.norm
    if e is None or given or n.omega_c != 0 or not 0 < e.scale < 1:
        return e
    orbit.norm = dataclasses.replace(n, alpha_omega=n.alpha_omega / e.scale)
    joint = cmap.robot.joint_of_v(e.joint)
    notes.append(
        f"orbit alpha_omega = {orbit.norm.alpha_omega:.4g} (slower by {e.scale:.3g}): at "
        f"alpha_omega = {n.alpha_omega:.4g} the motion along the orbit needs {e.ratio:.3g}× "
        f"joint {joint}'s effort limit; [orbit] alpha_omega sets it"
    )
    return orbit_effort(cmap, coord, orbit, q_start)
