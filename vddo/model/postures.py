"""Postures a first try can trust: the automatic default configuration moved into the joint
limits, and the joints that move only massless bodies found and locked at it.

Both are choices :meth:`vddo.model.Robot.load` makes for the user and says so in a note.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vddo.exceptions import RobotError
from vddo.model.parsing import reduce_model

MARGIN = 0.01  # of a joint's range: how far inside the nearer bound a moved value lands
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
MASSLESS = 1e-12  # a diagonal entry of M at most this × the largest one: nothing moves


def into_limits(
    model: pin.Model, q: np.ndarray
) -> tuple[np.ndarray, list[tuple[str, float, float]]]:
    """``q`` with each 1-DOF joint that has finite limits (lower < upper) kept at least
    ``MARGIN`` of its range inside them: a value outside [lower + m, upper − m] (m = MARGIN ×
    range; on a bound, or beyond it) moves to the nearer end of that band, so the start stays
    as near the given posture as the limits allow and a joint held there does not brush its
    bound with the first transient. A revolute joint whole turns away from the band (the
    SRDF's −π/2 for a joint limited to [0.33, 5.95]) is turned into it instead: the same
    posture. Joints inside the band are not touched.

    Returns (the new q, [(joint, old value, new value)] of the moved joints)."""
    q = np.array(q, float)
    moved = []
    for j in range(1, model.njoints):
        if model.nqs[j] != 1 or model.nvs[j] != 1:
            continue
        iq = model.idx_qs[j]
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            continue
        lo, hi = lo + MARGIN * (hi - lo), hi - MARGIN * (hi - lo)
        if lo <= q[iq] <= hi:
            continue
        turned = q[iq] + 2 * np.pi * np.ceil((lo - q[iq]) / (2 * np.pi))  # the least ≥ lo
        if model.joints[j].shortname() in _REVOLUTE and turned <= hi:
            new = turned  # whole turns away: the same posture, inside
        else:
            new = lo if q[iq] < lo else hi
        moved.append((model.names[j], float(q[iq]), float(new)))
        q[iq] = new
    return q, moved


def massless_joints(model: pin.Model, q: np.ndarray) -> list[int]:
    """The 1-DOF joints (revolute, prismatic, continuous) whose column of the mass matrix at
    ``q`` is zero: the diagonal entry is at most ``MASSLESS`` × the largest one. Such a joint
    moves only bodies without mass or inertia about its axis (a gripper's fingers a URDF left
    without <inertial>), so M is singular and no torque law can be computed. Joints of more
    DOF are not listed (they are refused later, with the mass matrix's own message)."""
    if model.nv == 0:
        return []
    M = pin.crba(model, model.createData(), np.asarray(q, float))
    diag = np.diag(M).copy()  # crba fills the diagonal in every Pinocchio version
    top = float(diag.max())  # 0 where nothing has mass: every joint is listed
    return [
        j
        for j in range(1, model.njoints)
        if model.nvs[j] == 1 and diag[model.idx_vs[j]] <= MASSLESS * top
    ]


def dependent_joint(model: pin.Model, q: np.ndarray) -> int | None:
    """A 1-DOF joint to lock where M at ``q`` is singular although no column is zero: some
    combination of joints moves no mass (iCub's neck roll and yaw turning its head, a point
    mass without rotational inertia, about the line through it). The joint taking the largest
    part of that motion (of the eigenvector of M's smallest eigenvalue), the deepest on a tie;
    None where the smallest eigenvalue exceeds ``MASSLESS`` × M's largest diagonal entry."""
    if model.nv < 2:
        return None
    M = pin.crba(model, model.createData(), np.asarray(q, float))
    M = np.triu(M) + np.triu(M, 1).T  # Pinocchio < 4 fills the upper triangle only
    w, V = np.linalg.eigh(M)
    if w[0] > MASSLESS * float(np.diag(M).max()):
        return None
    ones = [j for j in range(1, model.njoints) if model.nvs[j] == 1]
    if not ones:
        return None
    share = [abs(V[model.idx_vs[j], 0]) for j in ones]
    best = max(share)
    return [j for j, s in zip(ones, share, strict=True) if s >= best - 1e-9][-1]


def joint_value(model: pin.Model, j: int, q: np.ndarray) -> float:
    """A 1-DOF joint's value in ``q``: its coordinate, or a continuous joint's angle."""
    iq = model.idx_qs[j]
    if model.nqs[j] == 2:  # (cos, sin)
        return float(np.arctan2(q[iq + 1], q[iq]))
    return float(q[iq])


def lock_at(model: pin.Model, ids: list[int], q: np.ndarray) -> tuple[pin.Model, np.ndarray]:
    """The model with joints ``ids`` welded at their values in ``q``, and ``q`` without them."""
    keep = np.ones(model.nq, bool)
    for j in ids:
        keep[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]] = False
    return reduce_model(model, ids, np.asarray(q, float)), np.asarray(q, float)[keep]


def moved_note(name: str, what: str, moved) -> str:
    shown = ", ".join(f"{j} ({a:.4g} → {b:.4g})" for j, a, b in moved[:6])
    more = f" and {len(moved) - 6} more" if len(moved) > 6 else ""
    return (
        f"robot {name!r}: q_default: {what} moved into the limits for joints {shown}{more} "
        f"(each turned by whole turns into its range, or else put {MARGIN:.0%} of the range "
        "inside the nearer bound; give [robot] q_default to choose another)"
    )


def tied_note(name: str, locked: dict[str, float]) -> str:
    shown = ", ".join(f"{j} = {v:.4g}" for j, v in locked.items())
    return (
        f"robot {name!r}: the mass matrix at q_default is singular (a combination of joints "
        "moves no mass, e.g. turning about a line through bodies that are point masses without "
        "rotational inertia): locked "
        f"{', '.join(locked)} at q_default ({shown}) so that the others can be controlled; "
        "give the bodies a rotational inertia to control them all"
    )


def massless_note(name: str, locked: dict[str, float]) -> str:
    shown = ", ".join(f"{j} = {v:.4g}" for j, v in locked.items())
    return (
        f"robot {name!r}: joints {', '.join(locked)} move only massless bodies (a zero column of "
        f"the mass matrix, no torque can move them): locked at q_default ({shown}); give their "
        "links an <inertial> to control them"
    )


def settle(model: pin.Model, name: str, q: np.ndarray, chosen: bool):
    """(model, q_default, moved, massless, tied) once the default posture ``q`` is made one a
    first try can trust: moved into the limits where vddo ``chosen`` it (the neutral or the
    reference posture, not one the user gave; ``moved`` as :func:`into_limits`), then the
    joints that move only massless bodies locked at it (:func:`massless_joints`), then, while
    M is still singular there, one joint of each combination that moves no mass
    (:func:`dependent_joint`). ``massless`` and ``tied`` map the locked joints to their values."""
    moved = []
    if chosen:
        q, moved = into_limits(model, q)
    home = {}
    if massless := massless_joints(model, q):
        home = {model.names[j]: joint_value(model, j, q) for j in massless}
        model, q = lock_at(model, massless, q)
        _some_dof(model, name, home, "(they move only massless bodies)")
    tied = {}
    while (j := dependent_joint(model, q)) is not None:
        tied[model.names[j]] = joint_value(model, j, q)
        model, q = lock_at(model, [j], q)
    return model, q, moved, home, tied


def _some_dof(model: pin.Model, name: str, locked, why: str = "") -> None:
    if model.nv == 0:
        raise RobotError(
            f"robot {name!r} has no degree of freedom left"
            + (f" once {', '.join(map(repr, locked))} are locked" if locked else "")
            + (f" {why}" if why else "")
            + ": nothing to control; lock fewer joints or choose another robot",
            name=name,
        )


def _pose(base_pose) -> np.ndarray:
    p = np.array([0, 0, 0, 0, 0, 0, 1.0]) if base_pose is None else np.asarray(base_pose, float)
    if p.shape != (7,) or not np.isfinite(p).all() or not abs(np.linalg.norm(p[3:]) - 1) < 1e-6:
        raise RobotError(
            f"base_pose must be (x, y, z, qx, qy, qz, qw) with a unit quaternion, got {base_pose!r}"
        )
    return p


def _weld_base(full: pin.Model, base_pose, q_default):
    """The model with its free-flyer root locked at ``base_pose``, and q_default reduced."""
    q = pin.neutral(full) if q_default is None else np.asarray(q_default, float).copy()
    q[:7] = _pose(base_pose)
    model = reduce_model(full, [1], q)
    return model, q[7:]
