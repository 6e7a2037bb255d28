"""The vddo exception hierarchy.

Every error vddo raises on purpose derives from :class:`VddoError`, so a caller (and the CLI) can
catch one class. Messages name the bad value and, where there is a finite set, the valid choices.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: the exceptions import nothing of vddo at run time
    import numpy as np

    from vddo.sim.trajectory import Trajectory


class VddoError(Exception):
    """Base class of every vddo error.

    Keyword arguments become attributes (the fields each subclass documents: the offending
    value, the valid choices, the state and time), so callers and tests read fields, not the
    message text."""

    def __init__(self, message: str = "", **fields: Any) -> None:
        super().__init__(message)
        for k, v in fields.items():
            setattr(self, k, v)


class RobotError(VddoError):
    """A robot could not be loaded or a joint/frame name is unknown (fields where known:
    ``name``, the name asked for; ``choices``, the valid ones)."""


class ConfigError(VddoError, ValueError):
    """A parameter, gain, shape or scenario entry is invalid (fields where known: ``key``,
    ``value``, ``choices``)."""


class ScenarioError(ConfigError):
    """A TOML scenario file is malformed (fields: ``file``, ``key``, the key path as
    ``table.key``, and ``value`` where there is one)."""


class OutputError(ConfigError):
    """An output path vddo must not or cannot write (``path`` is the path as the user gave it).
    Nothing has been written when it is raised."""

    path: str | None

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(message, path=path)


class SingularityError(VddoError):
    """The constraint Jacobian lost rank (a singular configuration; fields where known: ``q``,
    ``cond`` and ``cond_max``)."""


class IncomputableError(VddoError):
    """A control law divides by zero at this state (e.g. VDDO where ξ_ω = 0; fields of a phase
    law: ``law``, ``theta``, ``omega``, and ``joint`` for a per-joint controller)."""

    law: str
    theta: float
    omega: float
    joint: str


class DivergenceError(VddoError):
    """A non-finite state or torque: a simulation diverged, or a controller was handed a
    non-finite state.

    Fields (None where not known): ``t`` [s] the time of the divergence, ``q``/``v`` the last
    finite state, and ``trajectory`` the run simulated up to the divergence (a
    :class:`vddo.sim.Trajectory`, set by the simulator) so that it can be written and looked at.
    """

    t: float | None
    q: np.ndarray | None
    v: np.ndarray | None
    trajectory: Trajectory | None

    def __init__(
        self,
        message: str,
        t: float | None = None,
        q: np.ndarray | None = None,
        v: np.ndarray | None = None,
        trajectory: Trajectory | None = None,
    ) -> None:
        super().__init__(message, t=t, q=q, v=v, trajectory=trajectory)


class NotSupportedError(VddoError):
    """A valid request the current version does not implement."""


def choices(names: Iterable[str], limit: int = 40) -> str:
    """Format a list of valid names for an error message."""
    names = list(names)
    shown = ", ".join(repr(n) for n in names[:limit])
    if len(names) > limit:
        shown += f", ... ({len(names) - limit} more)"
    return shown
