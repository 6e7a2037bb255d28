"""Scheduled interaction with the simulated robot: external torques and holds (a person grabbing
chosen joints), switched at control ticks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass
class ExternalTorque:
    """A constant joint torque τ_ext ∈ R^n [N·m] applied on the ticks starting in
    [t_start, t_end) (like holds, the schedule switches at control ticks)."""

    t_start: float
    t_end: float
    tau: Sequence[float]


@dataclass
class Hold:
    """A person stops the robot during [t_start, t_end): chosen joints (all if ``joints`` is
    None) are grabbed by a critically damped spring-damper anchored where they were at t_start.

    Matrix gains K = ω² Λ_h, D = 2ω Λ_h with Λ_h = [(M⁻¹)_hh]⁻¹ the inertia the held joints h
    show at the grab while the other joints stay free (M itself when all are held), so the held
    joints settle like a critically damped pair of poles at −ω, ω = ``omega`` [rad/s]: stiff
    enough to stop the robot against the controller, within RK4's stability region for steps
    up to ~2.7/ω.
    """

    t_start: float
    t_end: float
    joints: Sequence[str] | None = None
    omega: float = 100.0


def _within(t: float, t0: float, t1: float) -> bool:
    """t ∈ [t0, t1) up to 1 ns, so that k·ΔT round-off does not move an event by a tick."""
    return t0 - 1e-9 <= t < t1 - 1e-9
