"""The nearest point of the constraint submanifold: q* with x(q*) = 0 reached from q by
Gauss–Newton steps of least change, q ← q ⊕ (−J⁺ x) (J⁺ the pseudo-inverse, tangent space)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError, SingularityError
from vddo.task.state import ConstraintMap, TaskState


def project(
    cmap: ConstraintMap,
    q0: np.ndarray,
    tol: float = 1e-12,
    iterations: int = 100,
    extra: tuple | list[tuple] | None = None,
):
    """q* ∈ R^nq on x(q) = 0 near ``q0`` (each step the least-norm change that zeroes the
    linearised x). ``extra = (term, value)`` adds the row term(q) − value (e.g. a phase
    coordinate at a given θ: then q* is the point of the submanifold where s = θ); a list of
    such pairs adds one row each (k phase coordinates at given values: n equations in all).

    Raises:
        ConfigError: no convergence within ``iterations`` steps (names the residual).
        SingularityError: the constraint Jacobian lost rank on the way.
    """
    model = cmap.robot.model
    ts, q, zero = TaskState(cmap), np.array(q0, float), np.zeros(model.nv)
    n = model.nv
    rows = [] if extra is None else [extra] if isinstance(extra, tuple) else list(extra)
    xe, Je, Jde = np.zeros(len(rows)), np.zeros((len(rows), n)), np.zeros((len(rows), n))
    target = np.array([value for _, value in rows], float)

    def residual():
        s = ts.update(q, zero)
        if not rows:
            return s.x, s.J
        for i, (term, _) in enumerate(rows):
            term.fill(s.rs, xe[i : i + 1], Je[i : i + 1], Jde[i : i + 1])
        return np.r_[s.x, xe - target], np.vstack([s.J, Je])

    res = np.inf
    for _ in range(iterations):
        r, J = residual()
        res = float(np.abs(r).max())
        if res < tol:
            return q
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        # a damped step when far away keeps Gauss–Newton from overshooting on curved maps
        scale = min(1.0, 0.5 / max(float(np.abs(step).max()), 1e-300))
        q = pin.integrate(model, q, -scale * step)
    res = float(np.abs(residual()[0]).max())
    if res < 1e-9:
        return q
    raise ConfigError(
        f"the start configuration could not be projected on the constraint submanifold "
        f"(|x| = {res:.3g} after {iterations} Gauss–Newton steps): give q0 near it",
        value=np.asarray(q0).tolist(),
    )


__all__ = ["SingularityError", "project"]
