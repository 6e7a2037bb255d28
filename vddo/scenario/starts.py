"""Where a run starts when the scenario does not say: on the orbit at rest (phase laws), on the
energy level (the energy law), and the phase coordinate's value the orbit's centre follows."""

from __future__ import annotations

import numpy as np

from vddo.control.nullspace import EnergyLaw
from vddo.model import Robot
from vddo.task.state import ConstraintMap, TaskState


def orbit_start(orbit, largest: bool = True) -> float:
    """θ [rad or m] where the orbit crosses ω = 0 at its largest θ̄ (a point of the orbit at
    rest; ``largest = False``: its smallest), from its contour refined by Newton steps of ξ̄
    in θ̄."""
    wb0 = float(orbit.norm.omega_bar(0.0))
    poly = np.vstack(orbit.curve_bar(400))
    near = poly[np.abs(poly[:, 1] - wb0) <= max(0.05, np.abs(poly[:, 1] - wb0).min() * 1.01)]
    tb = float(near[:, 0].max() if largest else near[:, 0].min())
    for _ in range(20):
        gt, _ = orbit.grad_bar(tb, wb0)
        if not gt:
            break
        tb -= float(orbit.xi_bar(tb, wb0)) / float(gt)
    return float(orbit.norm.theta(tb))


def value(term, robot: Robot, q: np.ndarray) -> float:
    """The one-row term's value s(q) (its target is 0)."""
    x, J, Jd = np.zeros(1), np.zeros((1, robot.nv)), np.zeros((1, robot.nv))
    term.fill(robot.update(q, np.zeros(robot.nv)), x, J, Jd)
    return float(x[0])


def on_energy_level(law: EnergyLaw, cmap: ConstraintMap, q0, notes) -> np.ndarray:
    """v0 = Zᵀν₀ with ½Λ_nν₀² + U(q0) = H_d: the start on the desired energy level, moving along
    the submanifold (ẋ = J Zᵀ ν₀ = 0); at rest where U(q0) ≥ H_d already."""
    ts = TaskState(cmap).update(q0, np.zeros(cmap.robot.nv))
    U = float(law.potential.value_grad(ts)[0])
    if U >= law.H_d:
        return np.zeros(cmap.robot.nv)
    nu0 = float(np.sqrt(2.0 * (law.H_d - U) / ts.Lambda_n))
    notes.append(
        f"v0 = Zᵀν₀ with ν₀ = {nu0:.4g}: the start on the energy level H = H_d "
        "(give [simulation] v0 or q0 to start elsewhere)"
    )
    return np.asarray(ts.Z, float).ravel() * nu0


def worst_row(cmap: ConstraintMap, q: np.ndarray) -> str:
    """ " (largest residual: [[constraint]] i (name) = x)" of the constraint rows at q, for
    the messages that refuse a start which cannot be projected."""
    robot = cmap.robot
    rs = robot.update(q, np.zeros(robot.nv))
    best = (0.0, "")
    for i, term in enumerate(cmap.terms):
        x = np.zeros(term.dim)
        term.fill(rs, x, np.zeros((term.dim, robot.nv)), np.zeros((term.dim, robot.nv)))
        k = int(np.argmax(np.abs(x)))
        if abs(x[k]) >= best[0]:
            best = (
                abs(x[k]),
                f" (largest residual: [[constraint]] {i} ({term.name}) = {x[k]:.3g} {term.unit})",
            )
    return best[1]
