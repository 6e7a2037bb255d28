"""The log schema: every quantity a controller logs per tick, with its shape, unit and writer.

The simulator stores ``Controller.log()`` per tick under these names (K rows each, NaN at ticks
where the law was incomputable); metrics, figures and reproductions read them through the
constants here, never through bare strings. Shapes: ``"m"`` one entry per constraint row,
``"k"`` one per phase orbit (per-joint controllers), ``()`` a scalar.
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

SCHEMA: dict[str, LogField] = {
    f.name: f
    for f in (
        LogField(X, "m", "m or rad (per row)", ("TaskController",), "constraint error x(q)"),
        LogField(X_DOT, "m", "m/s or rad/s", ("TaskController",), "ẋ = J v"),
        LogField(NU, (), "null-space velocity", ("TaskController",), "ν = N v"),
        LogField(V_X, (), "J", ("ConstraintPD",), "V_x = ½ẋᵀΛ_xẋ + ½xᵀK_x x"),
        LogField(H, (), "J", ("EnergyLaw",), "H = ½Λ_nν² + U(q)"),
        LogField(H_TILDE, (), "J", ("EnergyLaw",), "H − H_d"),
        LogField(S, "k", "rad or m", ("PhaseNullSpaceLaw", "JointPhaseController"), "θ = s(q)"),
        LogField(
            S_DOT, "k", "rad/s or m/s", ("PhaseNullSpaceLaw", "JointPhaseController"), "ω = ṡ"
        ),
        LogField(
            U, "k", "(rad or m)/s²", ("PhaseNullSpaceLaw", "JointPhaseController"), "u = s̈_des"
        ),
        LogField(SIGMA, (), "1", ("PhaseNullSpaceLaw",), "σ = ∂s/∂q Zᵀ"),
        LogField(
            XI, "k", "1", ("PhaseNullSpaceLaw", "JointPhaseController"), "ξ(θ, ω), orbit error"
        ),
    )
}
