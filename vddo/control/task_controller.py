"""The composition τ = Jᵀτ_x + Nᵀτ_n + Σ additive (G11), with the optional mid-interval state
prediction for sampled use (one RK4 step of the controller's own model)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from vddo.control import logs
from vddo.control.base import Controller, ensure_finite
from vddo.control.constraint import ConstraintSpaceLaw
from vddo.control.nullspace import NullSpaceLaw
from vddo.core import core as _core
from vddo.dynamics.rk4 import Held, ModelDynamics, integrator, rk4_step
from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.task.state import ConstraintMap, TaskState


class TaskController(Controller):
    """τ = Jᵀτ_x + Nᵀτ_n + Σ additive(q, v): constraint- and null-space parts designed apart.

    Args:
        robot: the controller's model.
        cmap: the constraint map.
        constraint: τ_x law (e.g. :class:`ConstraintPD`).
        nullspace: τ_n law (:class:`EnergyLaw` or :class:`PhaseNullSpaceLaw`).
        additive: callables (q, v) -> τ ∈ R^n added to the torque (friction compensation).
        sampled: zero-order hold (True) or evaluated at every RK4 stage (False).
        predict_dt: if > 0 (sampled use), evaluate the law at the state predicted with the
            controller's own model ``predict_dt`` seconds ahead under the previous torque —
            half the control period puts it mid-interval.
    """

    # the last accepted torque, held over the prediction step: None before the first tick,
    # when compute does not predict (Any: _predict, called only after it, reads an array)
    _tau_prev: Any
    _measured: tuple[np.ndarray, np.ndarray] | None

    def __init__(
        self,
        robot: Robot,
        cmap: ConstraintMap,
        constraint: ConstraintSpaceLaw,
        nullspace: NullSpaceLaw,
        additive: Sequence[Callable[[np.ndarray, np.ndarray], np.ndarray]] = (),
        sampled: bool = True,
        predict_dt: float = 0.0,
    ) -> None:
        self.robot, self.cmap = robot, cmap
        self.ts = TaskState(cmap)
        self.constraint, self.nullspace = constraint, nullspace
        self.additive = list(additive)
        self.sampled = sampled
        if nullspace.has_memory and not sampled:
            raise ConfigError("a null-space law with memory (ZDA-VDDO) must be sampled")
        self.predict_dt = float(predict_dt)
        if self.predict_dt < 0 or (self.predict_dt > 0 and not sampled):
            raise ConfigError(
                f"predict_dt = {predict_dt!r}: the mid-interval prediction is ≥ 0 and only for a "
                "sampled controller (a continuous one already sees the state at every stage)"
            )
        # the controller's model as frictionless, unsaturated forward dynamics, for the prediction
        self._model_plant = ModelDynamics(robot)
        self._integrate = integrator(robot.model)
        self._ts_measured: TaskState | None = None
        self.reset()

    def reset(self) -> None:
        self.nullspace.reset()
        self._tau_prev = None
        self._measured = None  # (q, v) of the tick when the law ran at a predicted state

    def commit(self) -> None:
        self.nullspace.commit()

    def core_spec(self) -> Any:
        """``_core.TaskControllerSpec`` where the class, its constraint map, both laws and every
        additive torque are built in (each answers its own core_spec), else None."""
        parts = [self.cmap, self.constraint, self.nullspace, *self.additive]
        specs = [getattr(p, "core_spec", lambda: None)() for p in parts]
        if type(self) is not TaskController or any(s is None for s in specs):
            return None
        terms, constraint, law, *additive = specs
        coordinates = []  # k phase coordinates: the map's and the law's specs come together
        if isinstance(terms, _core.PhaseCoordinateMapSpec):
            terms, coordinates = terms.terms, terms.coordinates
        k_law = isinstance(law, _core.PhaseCoordinatesSpec)
        if k_law != bool(coordinates):
            return None  # a 1-D law on a phase-coordinate map (or the reverse): Python only
        return _core.TaskControllerSpec(
            model=self.robot.model,
            terms=terms,
            coordinates=coordinates,
            cond_max=self.cmap.cond_max,
            constraint=constraint,
            phase=law if isinstance(law, _core.PhaseNullSpaceSpec) else None,
            energy=law if isinstance(law, _core.EnergyLawSpec) else None,
            phase_coordinates=law if k_law else None,
            additive=additive,
            sampled=bool(self.sampled),
            predict_dt=self.predict_dt,
        )

    def _predict(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of length predict_dt of the controller's own model under the held τ."""
        return rk4_step(
            self._model_plant, 0.0, q, v, self.predict_dt, Held(self._tau_prev), self._integrate
        )

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        self._measured = None
        if self.predict_dt > 0 and self._tau_prev is not None:
            self._measured = (q, v)
            q, v = self._predict(q, v)
        ts = self.ts.update(q, v)
        tau_x = self.constraint.tau_x(ts)
        tau_n = self.nullspace.tau_n(ts)
        # N ∈ R^n and a scalar τ_n, or N ∈ R^{k×n} and τ_n ∈ R^k (k phase coordinates)
        tau = ts.J.T @ tau_x + (ts.N * tau_n if ts.N.ndim == 1 else ts.N.T @ tau_n)
        for f in self.additive:
            tau = tau + f(q, v)
        self._tau_prev = ensure_finite(tau, q, v, "task-space controller")
        return tau

    def log(self) -> dict[str, float | np.ndarray]:
        """x, ẋ, ν, the constraint law's V_x and the null-space law's quantities, all at the
        *measured* state of the tick: with prediction the law ran at the predicted state, so the
        state quantities are evaluated again at the measured one (the law's output u stays)."""
        law_log = self.nullspace.log(self.ts)
        ts = self.ts
        if self._measured is not None:
            if self._ts_measured is None:
                self._ts_measured = TaskState(self.cmap)
            ts = self._ts_measured.update(*self._measured)
            law_log = {**law_log, **self.nullspace.measure(ts)}
        out: dict[str, float | np.ndarray] = {
            logs.X: ts.x.copy(),
            logs.X_DOT: ts.xd.copy(),
            logs.NU: ts.nu,
        }
        out.update(self.constraint.log(ts))
        out.update(law_log)
        return out
