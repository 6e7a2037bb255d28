"""``vddo inspect`` (what a robot is) and ``vddo check`` (will a scenario work, without running it).

Both print a short report; ``check`` returns its blocking problems and warnings so the command
can exit 2 on the first blocking one.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.scenario import Scenario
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
    from vddo.viz.overlays import traced_frame

    traced = traced_frame(robot)
    why = "its ee_frame" if robot.ee_frame else "the longest chain's tip: no [robot] ee_frame"
    lines.append(f"traced in the recording: {traced} ({why})")
    lines += [f"note: {n}" for n in robot.notes]  # what loading chose or could not read
    if m.nv == 0:  # a Robot built by hand can have no DOF; Robot.load refuses one
        lines.append("no degree of freedom: nothing to control")
        return "\n".join(lines)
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
        f"  gravity holding torque: max {ratio[j]:.2%} of the effort limit (joint "
        f"{robot.joint_of_v(j)})"
    )
    if sc is not None and sc.cmap is not None:
        q_star = project(sc.cmap, q)
        L = TaskState(sc.cmap).update(q_star, np.zeros(m.nv)).Lambda_x
        lines.append(
            "  scenario constraints at q* (q projected): Λ_x diagonal "
            f"{np.round(np.diag(L), 5).tolist()}"
        )
        if sc.gains.get("mode") == "auto":
            w = sc.gains["omega_x"]
            lines.append(
                f"  automatic gains: ω_x = {w:.3g} rad/s, K_x diagonal "
                f"{np.round(w**2 * np.diag(L), 4).tolist()}"
            )
    return "\n".join(lines)


def check_scenario(sc: Scenario) -> tuple[list[str], list[str], list[str]]:
    """(report lines, blocking problems, warnings): the pre-run analysis ``vddo run`` does
    (:func:`vddo.scenario.preflight.preflight`) plus the meshes' check; nothing is simulated."""
    from vddo.scenario.preflight import preflight

    pf = preflight(sc)
    return pf.lines, pf.blocking, pf.warnings + sc.robot.check_meshes()


def parse_q(text: str | None):
    if text is None:
        return None
    try:
        return np.array([float(x) for x in text.replace(",", " ").split()])
    except ValueError:
        raise ConfigError(f"--q {text!r}: give numbers separated by commas or spaces") from None
