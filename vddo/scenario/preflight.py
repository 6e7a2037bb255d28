"""The pre-run analysis that ``vddo check`` prints and ``vddo run`` does before its first tick.

One function for both, so that whatever ``check`` passes, ``run`` does not refuse, and every
warning of one is a warning of the other. Nothing is simulated; it costs a few projections on
the submanifold and the step analysis (:func:`vddo.sim.stability.analyse`).

What it checks, beyond building the scenario:

- the start q0, the home posture ``q_default`` and every joint a constraint holds at a target
  against the URDF position limits (a hold target outside them is blocking: the run could only
  end off its constraint or beyond a limit); the orbit's joint range against them (a warning:
  the run would report a joint-limit excursion);
- that the start projects on the submanifold and that the phase coordinate reaches the orbit's
  range there (blocking, naming the keys);
- gravity at the start against the effort limits;
- for the energy law: a start at rest at the potential's minimum (an equilibrium: nothing
  moves), and the time the energy needs to reach 1 % of H_d, from the rate
  |dH̃/dt| ≈ (d_n H_d / Λ_n)·|H̃| (Ḣ = −d_n H̃ ν², mean ν² = H_d/Λ_n on the orbit), against
  t_final;
- automatic gains held low by the zero-order hold (ω_x below 2π rad/s: the constraint then
  follows the motion loosely) and the step analysis' warnings (ZOH limit, substeps).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from vddo.exceptions import VddoError
from vddo.scenario.readers import q_limits
from vddo.scenario.scenario import Scenario
from vddo.scenario.starts import worst_row
from vddo.task.coordinates import PhaseCoordinateMap
from vddo.task.orientation import FrameAxis
from vddo.task.projection import project
from vddo.task.state import TaskState
from vddo.task.terms import JointOffset

SETTLE_LEVEL = 0.01
"""The energy criterion's level, |H̃|/H_d, for the predicted settling time."""
OMEGA_X_LOW = 2.0 * np.pi
"""Automatic constraint gains below this bandwidth [rad/s] are warned about."""


@dataclass
class Preflight:
    """What the pre-run analysis found: report ``lines``, ``blocking`` problems (the run is
    refused on the first), ``warnings`` (printed by both commands) and the step ``analysis``
    the run then uses."""

    lines: list[str] = field(default_factory=list)
    blocking: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    analysis: object = None


def _outside(robot, q: np.ndarray, tol: float = 1e-9) -> list[tuple[str, float, float, float]]:
    """(joint, q_i, lower, upper) of the 1-DOF joints of ``q`` outside their limits."""
    m, out = robot.model, []
    for j in range(1, m.njoints):
        if m.nqs[j] != 1:
            continue
        iq = m.idx_qs[j]
        lim = q_limits(robot, iq)
        if lim and not (lim[0] - tol <= q[iq] <= lim[1] + tol):
            out.append((m.names[j], float(q[iq]), *lim))
    return out


def _fmt(found) -> str:
    return ", ".join(f"{n} = {x:.4g} outside [{lo:.4g}, {hi:.4g}]" for n, x, lo, hi in found[:4])


def _check_limits(sc: Scenario, pf: Preflight) -> None:
    robot = sc.robot
    if found := _outside(robot, sc.q0):
        pf.warnings.append(
            f"[simulation] q0: the start has {_fmt(found)}: the run begins beyond a joint limit"
        )
    if found := _outside(robot, robot.q_default):
        pf.warnings.append(f"[robot] q_default: the home posture has {_fmt(found)}")
    if sc.cmap is None:
        return
    for i, term in enumerate(sc.cmap.terms):
        if isinstance(term, JointOffset) and not term.continuous:
            lim = q_limits(robot, term.iq)
            if lim and not (lim[0] - 1e-9 <= term.target <= lim[1] + 1e-9):
                pf.blocking.append(
                    f"[[constraint]] {i} holds joint {robot.joint_of_q(term.iq)} "
                    f"at target = {term.target:.4g}, outside its limits [{lim[0]:.4g}, "
                    f"{lim[1]:.4g}]: give a target inside them"
                )


def _orbit_range(orbit) -> tuple[float, float]:
    poly = np.vstack(orbit.curve_bar(400))
    th = orbit.norm.theta(poly[:, 0])
    return float(th.min()), float(th.max())


def _orbit_joints(sc: Scenario) -> list[tuple[object, int]]:
    """(orbit, q index) of each orbit whose phase coordinate is a joint's position."""
    ctl, out = sc.controller, []
    coord = getattr(getattr(ctl, "nullspace", None), "coord", None)
    if isinstance(coord, JointOffset) and not coord.continuous and sc.orbits:
        out.append((sc.orbits[0], coord.iq))
    if hasattr(ctl, "iq") and hasattr(ctl, "laws"):  # the per-joint controller
        out += [(law.orbit, int(iq)) for law, iq in zip(ctl.laws, ctl.iq, strict=True)]
    if isinstance(sc.cmap, PhaseCoordinateMap):  # k phase coordinates, one orbit each
        for c, orbit in zip(sc.cmap.coordinates, sc.orbits, strict=True):
            if isinstance(c, JointOffset) and not c.continuous:
                out.append((orbit, int(c.iq)))
    return out


def _check_orbit_range(sc: Scenario, pf: Preflight) -> None:
    for orbit, iq in _orbit_joints(sc):
        lo, hi = _orbit_range(orbit)
        lim = q_limits(sc.robot, iq)
        name = sc.robot.joint_of_q(iq)
        pf.lines.append(f"  orbit on joint {name}: θ ∈ [{lo:.3g}, {hi:.3g}] rad")
        if lim and (lo < lim[0] or hi > lim[1]):
            pf.warnings.append(
                f"[orbit] the orbit takes joint {name} over θ ∈ [{lo:.3g}, {hi:.3g}], beyond its "
                f"limits [{lim[0]:.3g}, {lim[1]:.3g}]: move theta_c or raise alpha_theta (a "
                "smaller orbit)"
            )


def _reach(sc: Scenario, theta: float, q0: np.ndarray):
    try:
        q = project(
            sc.cmap, q0, tol=1e-10, iterations=60, extra=(sc.controller.nullspace.coord, theta)
        )
    except VddoError:
        return None, float("nan")
    s = TaskState(sc.cmap).update(q, np.zeros(sc.cmap.robot.nv))
    return q, float(np.linalg.cond(s.J))


def _check_submanifold(sc: Scenario, pf: Preflight):
    """(q*, load): the start on the submanifold (None if it cannot be projected) and, along the
    orbit's range, the largest gravity load (ratio to the effort limit, its velocity index,
    θ), None without a phase orbit."""
    robot = sc.robot
    try:
        q_star = project(sc.cmap, sc.q0)
    except VddoError as e:
        pf.blocking.append(
            "[[constraint]] the start cannot be projected on the submanifold"
            f"{worst_row(sc.cmap, sc.q0)}: {e}"
        )
        return None, None
    s = TaskState(sc.cmap).update(q_star, np.zeros(robot.nv))
    pf.lines.append(f"  constraints: m = {sc.cmap.m}, cond(J) at q* = {np.linalg.cond(s.J):.3g}")
    rs = robot.update(q_star, np.zeros(robot.nv))
    for i, term in enumerate(sc.cmap.terms):
        if isinstance(term, FrameAxis) and term.aligned(rs) < 0:  # x = 0 at d = −u too
            pf.blocking.append(
                f"[[constraint]] {i} ({term.name}): the start projects with the frame axis "
                "against the direction (x = 0 there too): give [simulation] q0 or "
                "[robot] q_default with the axis within 90° of it"
            )
    if isinstance(sc.cmap, PhaseCoordinateMap):
        return q_star, _check_coordinates(sc, pf, q_star)
    if not (hasattr(sc.controller.nullspace, "coord") and sc.orbits):
        return q_star, None
    rng = _orbit_range(sc.orbits[0])
    conds, unreachable, q, load = [], [], q_star, (0.0, None, None)
    data = robot.model.createData()
    for th in np.linspace(*rng, 9):
        qq, c = _reach(sc, th, q)
        if qq is None:
            unreachable.append(th)
        else:
            conds.append(c)
            q = qq
            r = np.abs(pin.computeGeneralizedGravity(robot.model, data, q)) / robot.effort_limit
            if r.max() > load[0]:
                load = (float(r.max()), int(np.argmax(r)), th)
    pf.lines.append(
        f"  along the orbit's range θ ∈ [{rng[0]:.3g}, {rng[1]:.3g}]: "
        f"max cond(J) = {max(conds) if conds else float('nan'):.3g}"
    )
    if unreachable:
        pf.blocking.append(
            "[nullspace] coordinate: on the submanifold of the [[constraint]] rows the phase "
            f"coordinate cannot reach θ = {', '.join(f'{t:.3g}' for t in unreachable)} of the "
            "orbit (is it held by a constraint too, or the orbit larger than the reach?): "
            "release it from the constraints, or make the orbit smaller"
        )
    if conds and max(conds) > 1e4:
        pf.warnings.append(f"cond(J) reaches {max(conds):.3g} along the orbit (near-singular)")
    return q_star, load


def _values(theta) -> str:
    """θ [rad] as printed: one value, or (θ₁, …, θ_k) of k coordinates."""
    if np.ndim(theta) == 0:
        return f"{float(theta):.3g}"
    return "(" + ", ".join(f"{float(t):.3g}" for t in theta) + ")"


def _grid(ranges: list[tuple[float, float]]) -> np.ndarray:
    """The points (rows of k values) at which k coordinates are placed together: the product of
    5 (k = 2), 3 (k = 3) values over each range, or beyond that each coordinate at its two
    ends and the others at their range's middle (2k + 1 points)."""
    k = len(ranges)
    per = {1: 9, 2: 5, 3: 3}.get(k)
    if per is not None:
        axes = [np.linspace(lo, hi, per) for lo, hi in ranges]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, k)
    mid = np.array([0.5 * (lo + hi) for lo, hi in ranges])
    pts = [mid]
    for i, (lo, hi) in enumerate(ranges):
        for end in (lo, hi):
            p = mid.copy()
            p[i] = end
            pts.append(p)
    return np.array(pts)


def _check_coordinates(sc: Scenario, pf: Preflight, q_star: np.ndarray):
    """k phase coordinates: the points of :func:`_grid` over their orbits' θ ranges, each
    projected on the submanifold with every coordinate at its value (n equations); blocking
    where one cannot be reached, a warning where cond([J; S]) > 1e4 (the coordinates hardly
    parametrise the submanifold there). Returns the largest gravity load met (as
    :func:`_check_submanifold`)."""
    cmap, robot = sc.cmap, sc.robot
    ranges = [_orbit_range(o) for o in sc.orbits]
    data, zero, ts = robot.model.createData(), np.zeros(robot.nv), TaskState(cmap)
    conds, unreachable, load = [], [], (0.0, None, None)
    for point in _grid(ranges):
        try:
            extra = list(zip(cmap.coordinates, point, strict=True))
            q = project(cmap, q_star, tol=1e-10, iterations=60, extra=extra)
        except VddoError:
            unreachable.append(point)
            continue
        s = ts.update(q, zero)
        conds.append(float(np.linalg.cond(np.vstack([s.J, s.S]))))
        r = np.abs(pin.computeGeneralizedGravity(robot.model, data, q)) / robot.effort_limit
        if r.max() > load[0]:
            load = (float(r.max()), int(np.argmax(r)), point)
    box = " × ".join(f"[{lo:.3g}, {hi:.3g}]" for lo, hi in ranges)
    pf.lines.append(
        f"  {len(ranges)} phase coordinates over their orbits' ranges θ ∈ {box}: "
        f"max cond([J; S]) = {max(conds) if conds else float('nan'):.3g}"
    )
    if unreachable:
        at = "; ".join(_values(p) for p in unreachable[:3])
        more = f" and {len(unreachable) - 3} more" if len(unreachable) > 3 else ""
        pf.blocking.append(
            "[nullspace] coordinates: on the submanifold of the [[constraint]] rows the phase "
            f"coordinates cannot reach θ = {at}{more} of their orbits together (is one held by "
            "a constraint too, or an orbit larger than the reach?): release it from the "
            "constraints, or make the orbits smaller"
        )
    if conds and max(conds) > 1e4:
        pf.warnings.append(
            f"cond([J; S]) reaches {max(conds):.3g} over the orbits' ranges: the phase "
            "coordinates hardly parametrise the submanifold there"
        )
    return load if load[1] is not None else None


def _check_orbit_effort(sc: Scenario, pf: Preflight) -> None:
    e = sc.orbit_effort
    if e is None:
        return
    joint = sc.robot.joint_of_v(e.joint)
    pf.lines.append(f"  the motion along the orbit needs {e.ratio:.1%} of joint {joint}'s limit")
    if e.ratio > 1.0:
        a_w = sc.orbits[0].norm.alpha_omega
        slower = f"raise [orbit] alpha_omega to {a_w / e.scale:.3g} (slower)" if e.scale else ""
        pf.warnings.append(
            f"the motion along the orbit needs {e.ratio:.3g}× the effort limit of joint {joint} "
            f"(at θ = {e.theta:.3g}, ω = {e.omega:.3g}): {slower or 'make the orbit smaller'}"
        )


def _check_energy(sc: Scenario, pf: Preflight, t_final: float) -> None:
    law = getattr(sc.controller, "nullspace", None)
    if not (hasattr(law, "d_n") and hasattr(law, "H_d") and sc.cmap is not None):
        return
    ts = TaskState(sc.cmap).update(sc.q0, sc.v0)
    H0 = float(law.measure(ts)["H"])
    Lam = float(ts.Lambda_n)
    pf.lines.append(f"  energy at the start H = {H0:.4g} J against H_d = {law.H_d:.4g} J")
    if abs(H0) < 1e-12 * max(1.0, law.H_d) and not np.any(sc.v0):
        pf.warnings.append(
            "the start is at rest at the potential's minimum, an equilibrium of the energy law: "
            "nothing moves; give [simulation] v0 (or q0 away from the potential's centre)"
        )
        return
    rate = law.d_n * law.H_d / Lam  # 1/s
    err = abs(H0 - law.H_d) / law.H_d
    if err > SETTLE_LEVEL:
        t_settle = np.log(err / SETTLE_LEVEL) / rate
        pf.lines.append(f"  the energy settles to 1 % of H_d in about {t_settle:.3g} s")
        if t_settle > t_final - 2.0:
            pf.warnings.append(
                f"the energy needs about {t_settle:.3g} s to reach 1 % of H_d (rate d_n·H_d/Λ_n "
                f"= {rate:.3g}/s, from |H − H_d|/H_d = {err:.3g}), more than t_final = "
                f"{t_final:g} s allows: raise [simulation] t_final or [nullspace] d_n, or start "
                "nearer H_d"
            )


def _check_gains(sc: Scenario, pf: Preflight) -> None:
    g = sc.gains
    if g.get("mode") == "auto":
        pf.lines.append(
            f"  gains: automatic, ω_x = {g['omega_x']:.3g} rad/s (ω_x·ΔT = "
            f"{g['omega_x_dt']:.3g}), ζ = {g['zeta']:g}"
        )
        if g["omega_x"] < OMEGA_X_LOW:
            pf.warnings.append(
                f"the automatic constraint gains reach only ω_x = {g['omega_x']:.3g} rad/s at "
                f"dt = {sc.simulator.dt:g} s (the zero-order hold caps ω_x·ΔT): the constraint "
                "follows the motion loosely; use a smaller [simulation] dt"
            )
    else:
        pf.lines.append(f"  gains: {g.get('mode')}")


def preflight(sc: Scenario, t_final: float | None = None, progress=None) -> Preflight:
    """The pre-run analysis of ``sc`` for a run of ``t_final`` seconds (default: the scenario's)."""
    t_final = t_final or sc.t_final
    pf = Preflight()
    robot = sc.simulator.plant.robot
    pf.lines.append(
        f"scenario {sc.name!r}: robot {robot.name!r} (nq = {robot.nq}, nv = {robot.nv})"
    )
    _check_gains(sc, pf)
    _check_limits(sc, pf)
    q_star, load = _check_submanifold(sc, pf) if sc.cmap is not None else (sc.q0, None)
    if q_star is None:
        return pf
    _check_orbit_range(sc, pf)
    _check_orbit_effort(sc, pf)
    _check_energy(sc, pf, t_final)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q_star)
    r = np.abs(g) / robot.effort_limit
    ratio, worst = float(np.max(r)), int(np.argmax(r))
    pf.lines.append(f"  gravity at the start needs {ratio:.1%} of the tightest effort limit")
    if ratio > 1:
        pf.blocking.append(
            f"holding the start against gravity needs {ratio:.3g}× the effort limits (joint "
            f"{robot.joint_of_v(worst)}: {abs(g[worst]):.3g} N·m or N against "
            f"{robot.effort_limit[worst]:.3g}): start from a posture its joints can hold "
            "([robot] q_default or [simulation] q0)"
        )
    elif load is not None and load[0] > 1.0:  # postures on the orbit it cannot even hold still
        pf.blocking.append(
            f"[orbit] at θ = {_values(load[2])} the orbit passes a posture whose gravity load "
            f"needs {load[0]:.3g}× the effort limit of joint {robot.joint_of_v(load[1])}: make the "
            "orbit smaller (alpha_theta) or move its centre (theta_c)"
        )
    elif ratio > 0.8:
        pf.warnings.append(
            f"holding the start against gravity already needs {ratio:.0%} of the limits"
        )
    a = sc.simulator.analyse(sc.q0, sc.v0, progress)
    pf.analysis = a
    pf.lines.append(
        f"  integration: {a.substeps} RK4 substep(s), h·|λ|max = {a.h_lambda:.3g}"
        + (
            f"; sampled constraint loop: ZOH ρ = {a.zoh_rho:.4g}, limit ΔT = {a.zoh_dt_limit:.3g} s"
            if a.zoh_rho is not None
            else ""
        )
    )
    pf.warnings += a.warnings
    pf.lines.append(
        f"  orbit(s): {', '.join(type(o).__name__ for o in sc.orbits) or 'none'} (valid)"
    )
    for o in sc.orbits:  # an orbit fitted to data: how well (FourierOrbit.fit)
        if getattr(o, "fit", None) is not None:
            pf.lines.append(f"  orbit fit: {o.fit.describe()}")
    return pf
