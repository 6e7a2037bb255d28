"""The scenario reference (``docs/scenario.md``), generated from the loader itself.

Every key the loader reads is recorded by :class:`~vddo.scenario.table.Table` while the shipped
examples and the variants in :data:`~vddo.scenario.coverage.COVERAGE` are built; each recorded
key must have an entry in :data:`MEANINGS` (unit and meaning) and every entry must be a
recorded key — a test regenerates the page and compares it with the file, so a key added to one
and not the other fails.
Regenerate: ``python -m vddo.scenario.reference > docs/scenario.md``.
"""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np

from vddo.scenario.build import build
from vddo.scenario.coverage import COVERAGE
from vddo.scenario.paths import example_names, examples_dir
from vddo.scenario.table import Table

TOP, R, C, S = "", "robot", "constraint[]", "simulation"
MEANINGS: dict[tuple[str, str], tuple[str, str]] = {
    (TOP, "name"): (
        "",
        "run name: letters, digits, _ - . (results/<name>/); default the file's stem",
    ),
    (TOP, "description"): ("", "free text"),
    (TOP, "robot"): ("", "the robot (table)"),
    (TOP, "controller"): ("", "the controller's own model: inertia scale, friction compensation"),
    (TOP, "simulation"): ("", "run length, control period, start state, plant (table)"),
    (TOP, "joint_orbit"): (
        "",
        "per-joint phase orbits by computed torque (instead of constraints)",
    ),
    (TOP, "constraint"): (
        "",
        "rows of x(q) (m = n − 1 in all; n − k with k [[nullspace.coordinates]]); with [nullspace]",
    ),
    (TOP, "constraint_controller"): (
        "",
        "K_x, D_x explicit, or omega_x/zeta, or omitted (automatic)",
    ),
    (TOP, "nullspace"): ("", "the law along the submanifold: energy or phase"),
    (TOP, "orbit"): ("", "the desired closed curve in the phase plane (phase null-space law)"),
    (TOP, "law"): ("", "the VDDO-family law (phase null-space law)"),
    (TOP, "output"): ("", "reserved; must be empty"),
    (R, "urdf"): ("", "a URDF path (relative to the scenario file); or name"),
    (R, "name"): ("", "a robots/ entry or an example-robot-data name; or urdf"),
    (R, "locked_joints"): ("rad or m", "joint name → value: joints welded at a value"),
    (R, "fixed_base"): (
        "",
        "weld a floating base (free-flyer root) at base_pose; a note where the root is "
        "already fixed",
    ),
    (R, "base_pose"): ("m, quaternion", "x, y, z, qx, qy, qz, qw of the welded base"),
    (R, "ee_frame"): ("", "the end-effector frame: default for frame-less terms and the trace"),
    (R, "q_default"): (
        "rad or m",
        "default configuration (nq; continuous joints as cos, sin; joints that move no mass "
        "are locked at it, with a note, and may be given or left out)",
    ),
    (R, "mimic"): (
        "",
        "build URDF <mimic> joints as Pinocchio mimic joints (followers have no DOF of their "
        "own); otherwise independent, with a note",
    ),
    (R, "package_dirs"): (
        "",
        "folders holding package:// meshes (also ROS_PACKAGE_PATH and the URDF's ancestors); "
        "a missing mesh is a warning and a plain box",
    ),
    ("controller", "inertia_scale"): ("", "the controller's model: masses and inertias × this"),
    ("controller", "friction_compensation"): ("", "the controller's friction model, added as −τ_f"),
    ("controller.friction_compensation", "viscous"): ("N·m·s/rad", "b_v (scalar or per joint)"),
    ("controller.friction_compensation", "coulomb"): ("N·m", "b_c (scalar or per joint)"),
    ("controller.friction_compensation", "eps"): ("rad/s", "tanh smoothing velocity ε"),
    (S, "dt"): ("s", "control period ΔT"),
    (S, "substeps"): ("", "RK4 substeps per ΔT, or 'auto' (docs/stability.md)"),
    (S, "t_final"): ("s", "run length"),
    (S, "q0"): (
        "rad or m",
        "start configuration: nq values, or nv angles for continuous joints; default "
        "q_default projected on the submanifold",
    ),
    (S, "v0"): ("rad/s or m/s", "start velocity (nv)"),
    (S, "sampled"): ("", "zero-order hold at ΔT (true) or evaluated at every RK4 stage"),
    (S, "predict"): (
        "",
        "sampled: evaluate the law at the state predicted half a tick ahead; default true for "
        "the energy law (it removes the zero-order hold's bias on H), false otherwise",
    ),
    (S, "saturate"): ("", "clip the commanded torque at the URDF effort limits"),
    (S, "noise_std"): ("rad/s", "velocity-measurement noise the controller sees"),
    (S, "seed"): ("", "seed of the noise"),
    (S, "incomputable"): ("", "at a tick the law cannot compute: hold the previous torque or stop"),
    (S, "plant"): ("", "the plant's model: inertia scale and friction"),
    (S, "hold"): ("", "a person grabs joints during [t_start, t_end)"),
    (S, "external"): ("", "a constant joint torque during [t_start, t_end)"),
    (S, "engine"): (
        "",
        "the plant's physics: Pinocchio's aba, or MuJoCo's forward dynamics of the same URDF "
        "(with contact; M and c + g checked against Pinocchio's before the run), both "
        "integrated by vddo's RK4; mujoco runs on the Python loop",
    ),
    (S, "mujoco"): ("", "engine = mujoco: MuJoCo's own joint modelling (a model mismatch)"),
    (S, "obstacle"): ("", "engine = mujoco: a static box or plane the robot collides with"),
    ("simulation.mujoco", "armature"): ("kg·m²", "rotor inertia added to M's diagonal (nv)"),
    ("simulation.mujoco", "damping"): ("N·m·s/rad", "MuJoCo joint damping (nv)"),
    ("simulation.mujoco", "frictionloss"): ("N·m", "MuJoCo dry joint friction (nv)"),
    ("simulation.obstacle[]", "type"): ("", "box | plane"),
    ("simulation.obstacle[]", "position"): ("m", "box centre, or a point of the plane"),
    ("simulation.obstacle[]", "size"): ("m", "box: full extents x, y, z"),
    ("simulation.obstacle[]", "quaternion"): ("", "box: orientation x, y, z, w"),
    ("simulation.obstacle[]", "normal"): ("", "plane: its outward normal (solid behind it)"),
    ("simulation.plant", "inertia_scale"): ("", "the plant's masses and inertias × this"),
    ("simulation.plant", "viscous"): ("N·m·s/rad", "plant friction b_v"),
    ("simulation.plant", "coulomb"): ("N·m", "plant friction b_c"),
    ("simulation.plant", "eps"): ("rad/s", "tanh smoothing velocity ε"),
    ("simulation.hold[]", "t_start"): ("s", "grab time"),
    ("simulation.hold[]", "t_end"): ("s", "release time"),
    ("simulation.hold[]", "joints"): ("", "joints held (all if omitted)"),
    ("simulation.hold[]", "omega"): ("rad/s", "the hold's critically damped rate"),
    ("simulation.external[]", "t_start"): ("s", "start"),
    ("simulation.external[]", "t_end"): ("s", "end"),
    ("simulation.external[]", "tau"): ("N·m", "joint torque (nv)"),
    ("joint_orbit[]", "joint"): ("", "the joint whose (q_i, v_i) plane carries the orbit"),
    ("joint_orbit[]", "orbit"): ("", "as [orbit]"),
    ("joint_orbit[]", "law"): ("", "as [law]"),
    (C, "type"): ("", "joint | joints | position | angle | orientation | axis"),
    (C, "target"): (
        "m or rad",
        "the row is value − target; orientation: a unit quaternion [x, y, z, w] of the frame "
        "in the world (3 rows log₃(R_targetᵀR)), default its orientation at q_default",
    ),
    (C, "joint"): ("", "joint: q_i − target (continuous joints wrapped to (−π, π])"),
    (C, "joints"): ("", 'joints: a list, or "*" for every 1-DOF joint but except'),
    (C, "except"): ("", 'joints: names left out of "*"'),
    (C, "targets"): ("rad or m", "joints: one per joint; default their q_default values"),
    (C, "frame"): ("", "position/angle: the frame; default ee_frame, else the longest chain's tip"),
    (C, "axis"): ("", "position: the world axis x|y|z; angle: the rotation axis (default y)"),
    (C, "zero"): ("", "angle: the world axis the angle is measured from (default z; may be −x…)"),
    (C, "frame_axis"): (
        "",
        "angle: the frame axis whose planar angle is taken; axis: the frame axis kept along "
        "direction (default z)",
    ),
    (C, "direction"): ("", "axis: the world direction of frame_axis (2 rows), default [0, 0, −1]"),
    ("constraint_controller", "K_x"): (
        "N/m or N·m/rad",
        "number, diagonal entries or matrix (rows), positive definite",
    ),
    ("constraint_controller", "D_x"): ("N·s/m or N·m·s/rad", "as K_x"),
    ("constraint_controller", "omega_x"): (
        "rad/s",
        "automatic gains K_x = ω²Λ_x(q*), D_x = 2ζωΛ_x(q*); default 0.08/ΔT",
    ),
    ("constraint_controller", "zeta"): ("", "damping ratio of the automatic gains"),
    ("nullspace", "type"): ("", "energy | phase"),
    ("nullspace", "potential"): ("", "energy: joint (½k_n|q − q_d|²) | task (½k_n(x_task)²)"),
    ("nullspace", "k_n"): ("N·m/rad or N/m", "energy: potential stiffness (or period)"),
    ("nullspace", "q_d"): (
        "rad",
        "energy, joint potential: its centre; default q* (on the submanifold)",
    ),
    ("nullspace", "task"): ("", "energy, task potential: a one-row term (as [[constraint]])"),
    ("nullspace", "d_n"): ("1/(J·s)", "energy: damping of H − H_d; default Λ_n(q*)/(H_d T)"),
    ("nullspace", "period"): (
        "s",
        "energy: instead of k_n, the period T of the linearised null-space motion at q* "
        "(k_n = Λ_n(2π/T)²/σ²)",
    ),
    ("nullspace", "H_d"): ("J", "energy: desired energy"),
    ("nullspace", "coupling"): (
        "",
        "energy: the power-conserving −Γ_xnᵀẋ (G29); phase with coordinates: the table "
        "[nullspace.coupling] (pairs, phase_offset, gain)",
    ),
    ("nullspace", "coordinates"): (
        "",
        "phase: k ≥ 2 phase coordinates, each with its own orbit and law, on the "
        "submanifold of n − k constraint rows (docs/phase_coordinates.md)",
    ),
    ("nullspace.coordinates[]", "coordinate"): (
        "",
        "a one-row term (as [[constraint]], no target)",
    ),
    ("nullspace.coordinates[]", "orbit"): ("", "as [orbit]"),
    ("nullspace.coordinates[]", "law"): ("", "as [law]"),
    ("nullspace.coupling", "pairs"): (
        "",
        "[i, j] index pairs (0-based, in the coordinates' order) kept at a phase offset",
    ),
    ("nullspace.coupling", "phase_offset"): (
        "rad",
        "Δ, the target of φ_j − φ_i (φ = atan2(−ω̄, θ̄), the phase on the orbit): one, or one "
        "per pair",
    ),
    ("nullspace.coupling", "gain"): (
        "1/s",
        "κ: each orbit's speed factor λ = 1 + (κ/Ω)Σ sin(e); a pair locks at 2κ; at most "
        "Ω/(2 × the coordinate's pairs)",
    ),
    ("nullspace", "coordinate"): ("", "phase: the phase coordinate, a one-row term (no target)"),
    ("orbit", "type"): (
        "",
        "circle | ellipse | superellipse | spiric | formula | fourier | data (README: Orbits "
        "from a demonstration)",
    ),
    ("orbit", "alpha_theta"): ("1/rad", "θ̄ = α_θ(θ − θ_c)"),
    ("orbit", "alpha_omega"): ("s/rad", "ω̄ = α_ω(ω − ω_c)"),
    ("orbit", "theta_c"): (
        "rad or m",
        "centre θ_c; default the coordinate's value at the home posture, moved to keep a "
        "joint orbit inside the joint's limits",
    ),
    ("orbit", "omega_c"): ("rad/s", "centre ω_c"),
    ("orbit", "a"): ("", "circle/ellipse: θ̄ semi-axis"),
    ("orbit", "b"): ("", "circle/ellipse: ω̄ semi-axis"),
    ("orbit", "n"): ("", "superellipse: |θ̄|ⁿ + |ω̄|ⁿ = 1, n > 1"),
    ("orbit", "C1"): ("", "spiric: (θ̄² + ω̄²)² − 2C₁θ̄² − 2C₂ω̄² + C₃"),
    ("orbit", "C2"): ("", "spiric"),
    ("orbit", "C3"): ("", "spiric"),
    ("orbit", "formula"): (
        "",
        "formula: ξ in theta_bar, omega_bar (tb, wb), + − * / **, sin cos tan exp log sqrt "
        "abs sign tanh sinh cosh arctan, pi, e",
    ),
    ("orbit", "cosine"): (
        "",
        "fourier: [c₀, a₁ … a_N] of g(φ) = 1/r(φ)² = c₀ + Σ a_k cos kφ + b_k sin kφ, "
        "ξ = ρ̄²g(φ) − 1 (ρ̄, φ polar in θ̄, ω̄); written by vddo orbit fit",
    ),
    ("orbit", "sine"): ("", "fourier: [b₁ … b_N] (default zeros: a curve even in ω̄)"),
    ("orbit", "file"): (
        "",
        "data: a CSV (header row) or .npz of theta, omega or of t, q (ω = dq/dt), or a "
        "trajectory.npz of vddo run (its last 3 periods); relative to the scenario file",
    ),
    ("orbit", "order"): (
        "",
        "data: the harmonics N of the fitted g(φ), or auto (5-fold cross-validation); the fit "
        "is a note at load and in vddo check",
    ),
    ("orbit", "extent"): (
        "",
        "formula: half-width of the square |θ̄|, |ω̄| ≤ 1.3·extent the curve is checked in",
    ),
    ("law", "type"): ("", "zda (ZDA-VDDO) | vddo | vddo_ir"),
    ("law", "K_omega"): ("1/s", "gain K_ω; default 20 α_θ/α_ω (the orbit's rate ×20)"),
    ("law", "gain"): ("", "omega_squared (K = K_ω(α_ω ω)², M13) | constant (K = K_ω)"),
    ("law", "w_F"): ("", "zda: smoother weight"),
    ("law", "u0"): ("rad/s²", "zda: u₋₁; default α_θ/α_ω², the orbit's peak acceleration"),
    ("law", "w_u"): ("", "vddo_ir: input weight"),
}
ALIASES = {
    "joint_orbit[].orbit": "orbit",
    "joint_orbit[].law": "law",
    "nullspace.coordinates[].orbit": "orbit",
    "nullspace.coordinates[].law": "law",
    "nullspace.coordinates[].coordinate": C,
    "nullspace.coordinate": C,
    "nullspace.task": C,
}
COMPUTED = {  # defaults that depend on the robot, the orbit, dt or the context
    (TOP, "name"): "the file's stem",
    (TOP, "output"): "—",
    (TOP, "orbit"): "required with a phase null space",
    (TOP, "law"): "required with a phase null space",
    (TOP, "nullspace"): "required with [[constraint]]",
    ("nullspace.coupling", "pairs"): "the chain [[0, 1], [1, 2] …]",
    ("nullspace", "coupling"): "energy: true; phase: none (uncoupled)",
    (R, "name"): "give name or urdf",
    (R, "urdf"): "give name or urdf",
    (S, "q0"): "q_default projected",
    (S, "v0"): "zeros",
    (R, "q_default"): (
        "the SRDF posture, else neutral, kept 1 % of each range inside the joint limits"
    ),
    ("nullspace", "q_d"): "q*",
    ("law", "K_omega"): "20 α_θ/α_ω",
    ("orbit", "alpha_theta"): "1; data: 2/(θ_max − θ_min) of the samples",
    ("orbit", "alpha_omega"): "0.2; data: 2/(ω_max − ω_min) of the samples",
    ("orbit", "theta_c"): "home (see meaning); data: the samples' mean θ",
    ("law", "u0"): "α_θ/α_ω²",
    ("constraint_controller", "omega_x"): "0.08/ΔT",
    ("nullspace", "d_n"): "Λ_n/(H_d T)",
    ("nullspace", "k_n"): "give k_n or period",
    ("nullspace", "period"): "give k_n or period",
    (C, "frame"): "ee_frame",
    (C, "targets"): "q_default values",
}


def _sources():
    for name in example_names():
        raw = tomllib.loads((examples_dir() / f"{name}.toml").read_text())
        yield name, raw
        for i, variant in enumerate(COVERAGE.get(name, [])):
            yield f"{name}~{i}", _merge(raw, variant)


def _merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        if k.endswith("!"):  # replace the table instead of merging into it
            out[k[:-1]] = copy.deepcopy(v)
        elif v is None:
            out.pop(k, None)
        elif isinstance(v, dict) and isinstance(out.get(k), dict) and k not in ("constraint",):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def recorded() -> dict[tuple[str, str], dict]:
    """(table, key) → {kind, default, choices} for every key the loader read."""
    out: dict[tuple[str, str], dict] = {}
    Table.recorder = rec = []
    try:
        for name, raw in _sources():
            build(raw, str(examples_dir() / f"{name.split('~')[0]}.toml"))
    finally:
        Table.recorder = None
    for table, key, kind, default, choices in rec:
        table = ALIASES.get(table, table)
        entry = out.setdefault((table, key), {"kind": kind, "defaults": set(), "choices": choices})
        entry["defaults"].add(_show(default))
    return out


def _show(x) -> str:
    if x is ...:
        return "required"
    if x is None:
        return "—"
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, float) and math.isfinite(x):
        return f"{x:g}"
    if isinstance(x, dict | list) and not x:
        return "—"
    return repr(x) if isinstance(x, str) else str(x)


def generate() -> str:
    rec = recorded()
    missing = sorted(set(rec) - set(MEANINGS))
    extra = sorted(set(MEANINGS) - set(rec))
    if missing or extra:
        raise AssertionError(f"reference out of step: no meaning for {missing}; not read: {extra}")
    lines = [
        "# Scenario reference",
        "",
        "Generated by `python -m vddo.scenario.reference` from the loader itself (every key it",
        "reads while building the shipped examples and their variants); a test keeps this page and",
        "the loader in step. Units: where a row may be a length or an angle, m or rad.",
        "",
    ]
    tables = []
    for t, _ in rec:
        if t not in tables:
            tables.append(t)
    for t in tables:
        lines += [f"## `[{t or 'top level'}]`" if t else "## top level", ""]
        lines += ["| key | type | default | unit | meaning |", "|---|---|---|---|---|"]
        for (tt, key), e in rec.items():
            if tt != t:
                continue
            unit, meaning = MEANINGS[(t, key)]
            d = COMPUTED.get((t, key))
            if d is None:
                ds = (
                    sorted(e["defaults"] - {"required"})
                    if len(e["defaults"]) > 1
                    else e["defaults"]
                )
                d = ", ".join(sorted(ds)) if len(ds) == 1 else "depends on the table's type"
            ch = e["choices"]
            kind = e["kind"] + (f" ({', '.join(map(str, ch))})" if ch and len(ch) <= 8 else "")
            if ch and len(ch) > 8:
                kind += " (a joint of the robot)"
            cells = [f"`{key}`", kind, d, unit, meaning]
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        lines.append("")
    lines += [
        "Joints without a `[[joint_orbit]]` in a per-joint scenario are held at q_default by a",
        "PD (k_p = 100 1/s², k_d = 20 1/s) inside the computed torque. Continuous joints take two",
        "q slots, (cos θ, sin θ), and one v slot; `vddo inspect ROBOT` lists every joint's slots.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(generate(), end="")
