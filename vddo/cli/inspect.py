"""``vddo inspect`` (what a robot is) and ``vddo check`` (will a scenario work, without running it).

Both print a short report; ``check`` returns its blocking problems and warnings so the command
can exit 2 on the first blocking one.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError, VddoError
from vddo.model import Robot
from vddo.scenario import Scenario
from vddo.sim.stability import analyse
from vddo.task.projection import project
from vddo.task.state import TaskState


def _joint_rows(robot: Robot) -> list[str]:
    m = robot.model
    rows = [
        f"  {'joint':28s} {'type':22s} {'q':7s} {'v':3s} {'limits':>20s} {'effort':>8s} {'vel':>7s}"
    ]
    for j in range(1, m.njoints):
        iq, nq, iv, nv = m.idx_qs[j], m.nqs[j], m.idx_vs[j], m.nvs[j]
        kind = m.joints[j].shortname().replace("JointModel", "")
        qs = f"{iq}" if nq == 1 else f"{iq}:{iq + nq}"
        if nq == 1:
            lim = f"[{m.lowerPositionLimit[iq]:.3g}, {m.upperPositionLimit[iq]:.3g}]"
        else:
            lim = "(cos, sin)" if nv == 1 else "—"
        eff = m.effortLimit[iv] if nv == 1 else float("nan")
        vel = m.velocityLimit[iv] if nv == 1 else float("nan")
        rows.append(
            f"  {m.names[j]:28s} {kind:22s} {qs:7s} {iv:<3d} {lim:>20s} {eff:8.3g} {vel:7.3g}"
        )
    return rows


def inspect_robot(robot: Robot, q=None, sc: Scenario | None = None) -> str:
    m = robot.model
    q = robot.q_default if q is None else robot.check_q(q, "--q")
    mass = sum(Y.mass for Y in m.inertias)
    lines = [
        f"robot {robot.name!r}: nq = {m.nq}, nv = {m.nv}, total mass {mass:.3g} kg, "
        f"{'floating' if robot.floating_base else 'fixed'} base, ee_frame = {robot.ee_frame!r}",
        "joints:",
        *_joint_rows(robot),
    ]
    ee = robot.tip_frames()
    lines.append(f"frames ({len(m.frames)}): likely end effectors first: {', '.join(ee[:8])}")
    d = m.createData()
    M = pin.crba(m, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(m, d, q)
    lines.append(f"at q = {np.round(q, 4).tolist()}:")
    lines.append(f"  cond(M) = {np.linalg.cond(M):.3g}; |g|max = {np.abs(g).max():.3g} N·m")
    lim = robot.effort_limit
    ratio = np.abs(g) / lim
    j = int(np.argmax(ratio))
    lines.append(
        f"  gravity holding torque: max {ratio[j]:.2%} of the effort limit (joint {robot.joint_names[j] if j < len(robot.joint_names) else j})"
    )
    if sc is not None and sc.cmap is not None:
        q_star = project(sc.cmap, q)
        L = TaskState(sc.cmap).update(q_star, np.zeros(m.nv)).Lambda_x
        lines.append(
            f"  scenario constraints at q* (q projected): Λ_x diagonal {np.round(np.diag(L), 5).tolist()}"
        )
        if sc.gains.get("mode") == "auto":
            w = sc.gains["omega_x"]
            lines.append(
                f"  automatic gains: ω_x = {w:.3g} rad/s, K_x diagonal "
                f"{np.round(w**2 * np.diag(L), 4).tolist()}"
            )
    return "\n".join(lines)


def _orbit_range(sc: Scenario) -> tuple[float, float] | None:
    if not sc.orbits:
        return None
    o = sc.orbits[0]
    poly = np.vstack(o.curve_bar(400))
    th = o.norm.theta(poly[:, 0])
    return float(th.min()), float(th.max())


def _reach(sc: Scenario, theta: float, q0: np.ndarray) -> tuple[np.ndarray | None, float]:
    """The point of the submanifold where the phase coordinate is θ, and cond(J) there."""
    try:
        q = project(
            sc.cmap, q0, tol=1e-10, iterations=60, extra=(sc.controller.nullspace.coord, theta)
        )
    except VddoError:
        return None, float("nan")
    s = TaskState(sc.cmap).update(q, np.zeros(sc.cmap.robot.nv))
    return q, float(np.linalg.cond(s.J))


def check_scenario(sc: Scenario) -> tuple[list[str], list[str], list[str]]:
    """(report lines, blocking problems, warnings) of a dry analysis — nothing is simulated."""
    lines, blocking, warns = [], [], []
    robot = sc.simulator.plant.robot
    lines.append(f"scenario {sc.name!r}: robot {robot.name!r} (nq = {robot.nq}, nv = {robot.nv})")
    gains = sc.gains
    if gains.get("mode") == "auto":
        gains = f"automatic, ω_x = {gains['omega_x']:.3g} rad/s (ω_x·ΔT = {gains['omega_x_dt']:.3g}), ζ = {gains['zeta']:g}"
    else:
        gains = gains.get("mode")
    lines.append(f"  gains: {gains}")
    if sc.cmap is not None:
        try:
            q_star = project(sc.cmap, sc.q0)
        except VddoError as e:
            blocking.append(f"the start cannot be projected on the submanifold: {e}")
            return lines, blocking, warns
        s = TaskState(sc.cmap).update(q_star, np.zeros(robot.nv))
        cond = float(np.linalg.cond(s.J))
        lines.append(f"  constraints: m = {sc.cmap.m}, cond(J) at q* = {cond:.3g}")
        rng = _orbit_range(sc) if hasattr(sc.controller.nullspace, "coord") else None
        if rng is not None:
            conds, unreachable = [], []
            q = q_star
            for th in np.linspace(*rng, 9):
                qq, c = _reach(sc, th, q)
                if qq is None:
                    unreachable.append(th)
                else:
                    conds.append(c)
                    q = qq
            lines.append(
                f"  along the orbit's range θ ∈ [{rng[0]:.3g}, {rng[1]:.3g}]: "
                f"max cond(J) = {max(conds) if conds else float('nan'):.3g}"
            )
            if unreachable:
                blocking.append(
                    f"the projection cannot reach θ = {', '.join(f'{t:.3g}' for t in unreachable)}"
                    " of the orbit on the submanifold"
                )
            if conds and max(conds) > 1e4:
                warns.append(f"cond(J) reaches {max(conds):.3g} along the orbit (near-singular)")
    else:
        q_star = sc.q0
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q_star)
    ratio = float(np.max(np.abs(g) / robot.effort_limit))
    lines.append(f"  gravity at the start needs {ratio:.1%} of the tightest effort limit")
    if ratio > 1:
        blocking.append(f"holding the start against gravity needs {ratio:.3g}× the effort limits")
    elif ratio > 0.8:
        warns.append(f"holding the start against gravity already needs {ratio:.0%} of the limits")
    a = analyse(sc.simulator, sc.q0, sc.v0)
    lines.append(
        f"  integration: {a.substeps} RK4 substep(s), h·|λ|max = {a.h_lambda:.3g}"
        + (
            f"; sampled constraint loop: ZOH ρ = {a.zoh_rho:.4g}, limit ΔT = {a.zoh_dt_limit:.3g} s"
            if a.zoh_rho is not None
            else ""
        )
    )
    warns += a.warnings
    lines.append(f"  orbit(s): {', '.join(type(o).__name__ for o in sc.orbits) or 'none'} (valid)")
    return lines, blocking, warns


def parse_q(text: str | None):
    if text is None:
        return None
    try:
        return np.array([float(x) for x in text.replace(",", " ").split()])
    except ValueError:
        raise ConfigError(f"--q {text!r}: give numbers separated by commas or spaces") from None
