"""The log schema: every quantity a controller logs per tick, with its shape, unit and writer.

The simulator stores ``Controller.log()`` per tick under these names (K rows each, NaN at ticks
where the law was incomputable); metrics, figures and reproductions read them through the
constants here, never through bare strings. Shapes: ``"m"`` one entry per constraint row,
``"k"`` one per phase orbit (per-joint controllers, k phase coordinates; a scalar for one
coordinate on the submanifold), ``"p"`` one per coupled pair of phase coordinates, ``()`` a
scalar.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LogField:
    name: str
    shape: str | tuple
    unit: str
    writers: tuple[str, ...]
    meaning: str


X, X_DOT, NU, V_X = "x", "x_dot", "nu", "V_x"
H, H_TILDE = "H", "H_tilde"
S, S_DOT, U, SIGMA, XI = "s", "s_dot", "u", "sigma", "xi"
PHASE, SPEED = "phase", "speed_factor"
PHASE_DIFFERENCE, PHASE_ERROR = "phase_difference", "phase_error"
_PHASE_WRITERS = ("PhaseNullSpaceLaw", "JointPhaseController", "PhaseCoordinatesLaw")

SCHEMA: dict[str, LogField] = {
    f.name: f
    for f in (
        LogField(X, "m", "m or rad (per row)", ("TaskController",), "constraint error x(q)"),
        LogField(X_DOT, "m", "m/s or rad/s", ("TaskController",), "ẋ = J v"),
        LogField(NU, "k", "null-space velocity", ("TaskController",), "ν = N v"),
        LogField(V_X, (), "J", ("ConstraintPD",), "V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x"),
        LogField(H, (), "J", ("EnergyLaw",), "H = ½Λ_nν² + U(q)"),
        LogField(H_TILDE, (), "J", ("EnergyLaw",), "H − H_d"),
        LogField(S, "k", "rad or m", _PHASE_WRITERS, "θ = s(q)"),
        LogField(S_DOT, "k", "rad/s or m/s", _PHASE_WRITERS, "ω = ṡ"),
        LogField(U, "k", "(rad or m)/s²", _PHASE_WRITERS, "u = s̈_des"),
        LogField(SIGMA, (), "1", ("PhaseNullSpaceLaw",), "σ = ∂s/∂q Zᵀ"),
        LogField(XI, "k", "1", _PHASE_WRITERS, "ξ(θ, ω), orbit error"),
        LogField(
            PHASE, "k", "rad", ("PhaseCoordinatesLaw",), "φ = atan2(−ω̄, θ̄), phase on the orbit"
        ),
        LogField(
            SPEED, "k", "1", ("PhaseCoordinatesLaw",), "λ, the coupling's time scale of the orbit"
        ),
        LogField(
            PHASE_DIFFERENCE, "p", "rad", ("PhaseCoordinatesLaw",), "wrap(φ_j − φ_i) per pair"
        ),
        LogField(PHASE_ERROR, "p", "rad", ("PhaseCoordinatesLaw",), "wrap(φ_j − φ_i − Δ) per pair"),
    )
}
