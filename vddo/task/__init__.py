"""Task layer: constraint primitives, the constraint map x(q) and the null-space snapshot."""

from vddo.task.coordinates import PhaseCoordinateMap, PhaseCoordinateState
from vddo.task.orientation import FrameAxis, FrameOrientation
from vddo.task.state import ConstraintMap, TaskState
from vddo.task.terms import (
    ConstraintTerm,
    FramePlanarAngle,
    FramePosition,
    JointOffset,
    UserTerm,
    check_user_term,
)

__all__ = [
    "ConstraintMap",
    "ConstraintTerm",
    "FrameAxis",
    "FrameOrientation",
    "FramePlanarAngle",
    "FramePosition",
    "JointOffset",
    "PhaseCoordinateMap",
    "PhaseCoordinateState",
    "TaskState",
    "UserTerm",
    "check_user_term",
]
