"""[[constraint]] tables of the orientation terms: ``type = "orientation"`` (a frame's whole
orientation, 3 rows) and ``type = "axis"`` (one frame axis along a world direction, 2 rows)."""

from __future__ import annotations

import numpy as np

from vddo.exceptions import RobotError, VddoError
from vddo.model import Robot
from vddo.scenario.table import Table, default_of
from vddo.task.orientation import FrameAxis, FrameOrientation, quaternion_matrix
from vddo.task.terms import ConstraintTerm

ROTATIONS = ("orientation", "axis")
SIGNED = ("x", "y", "z", "-x", "-y", "-z")


def rotation_term(
    t: Table, robot: Robot, kind: str, frame_default: str, target_key: bool = True
) -> ConstraintTerm:
    """The term of a ``type = "orientation"`` or ``"axis"`` table: ``frame`` (default the
    end-effector or the longest chain's tip); orientation: ``target`` a unit quaternion
    [x, y, z, w] of the frame in the world, default its orientation at ``q_default``; axis:
    ``frame_axis`` (default "z") kept along the world ``direction`` (default [0, 0, −1])."""
    frame = t.get("frame", str, default=frame_default)
    try:
        fid = robot.frame_id(frame)
    except RobotError as e:
        t.fail("frame", " ".join(str(e).split()))
    if kind == "orientation":
        if target_key and t.has("target"):
            quat = t.get("target", "vector", size=4, per="a quaternion [x, y, z, w]")
            try:
                R = quaternion_matrix(quat)
            except VddoError as e:
                t.fail("target", str(e))
        else:
            s = robot.update(robot.q_default, np.zeros(robot.nv))
            R = np.array(s.frame_rotation(fid))
        term: ConstraintTerm = FrameOrientation(robot, frame, R)
    else:
        d = FrameAxis
        u = t.get(
            "direction", "vector", default=list(default_of(d, "direction")), size=3, per="xyz"
        )
        if not np.linalg.norm(u) > 1e-9:
            t.fail("direction", "must be a nonzero world vector")
        b = t.get("frame_axis", str, default=default_of(d, "frame_axis"), choices=SIGNED)
        term = FrameAxis(robot, frame, u, b)
    t.done()
    return term
