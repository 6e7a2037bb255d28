"""k VDDO-family laws, each along its own phase coordinate of a k-D constraint submanifold, with
an optional coupling between them (derivation: docs/phase_coordinates.md).

On a :class:`~vddo.task.coordinates.PhaseCoordinateMap` the null-space base has S Zᵀ = I_k, so
ṡ = ν + S J^{+M} ẋ and Σ̇ = 0. The law asks ν̇_des = u ∈ R^k with u_i from coordinate i's own
law at (θ_i, ω_i) = (s_i, ṡ_i) — with a coupling (:class:`~vddo.phase.coupling.PhaseCoupling`)
in its orbit's time scale λ_i: u_i = λ_i² u'_i(θ_i, ω_i/λ_i) + λ̇_i ω_i/λ_i — and returns

    τ_n = Λ_n u − Γ_xnᵀ ẋ + Γ_n ν + Z g ∈ R^k,

which with τ = Jᵀτ_x + Nᵀτ_n makes ν̇ = u exactly in continuous time (the null-space row
Λ_n ν̇ + Γ_nx ẋ + Γ_n ν + Z g = τ_n, Γ_nx = −Γ_xnᵀ). Where the constraint holds (x = ẋ = 0)
that is s̈_i = u_i: k planar VDDO loops, decoupled without a coupling.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from vddo.control import logs
from vddo.control.nullspace import NullSpaceLaw
from vddo.core import core as _core
from vddo.exceptions import ConfigError, IncomputableError
from vddo.phase.coupling import PhaseCoupling, phase_angles
from vddo.phase.laws import PhaseLaw
from vddo.task.coordinates import PhaseCoordinateMap, PhaseCoordinateState
from vddo.task.state import TaskState


class PhaseCoordinatesLaw(NullSpaceLaw):
    """One VDDO-family law per phase coordinate of ``cmap`` (in its order), coupled by
    ``coupling`` where given; τ_n ∈ R^k (see the module docstring). Laws with memory (ZDA-VDDO)
    keep their own previous input u' (in their orbit's time scale), not the coupled u.

    Raises:
        ConfigError: not one law per coordinate, or a coupling of another number of
            coordinates.
        IncomputableError: from :meth:`tau_n`, where the coordinates do not parametrise the
            submanifold (cond([J; S]) too large) or a law is incomputable.
    """

    u_prev: list[float | None]

    def __init__(
        self,
        cmap: PhaseCoordinateMap,
        laws: Sequence[PhaseLaw],
        coupling: PhaseCoupling | None = None,
    ) -> None:
        self.laws = list(laws)
        k = cmap.null_dim
        if not isinstance(cmap, PhaseCoordinateMap) or len(self.laws) != k:
            raise ConfigError(
                f"a phase-coordinates law needs one law per phase coordinate of a "
                f"PhaseCoordinateMap (k = {k}), got {len(self.laws)}"
            )
        if coupling is not None and coupling.k != k:
            raise ConfigError(f"the coupling couples {coupling.k} coordinates; the map has {k}")
        self.names = cmap.coordinate_names()
        self.orbits = [law.orbit for law in self.laws]
        self.coupling = coupling
        self.has_memory = any(law.has_memory for law in self.laws)
        self.reset()

    def reset(self) -> None:
        self.u_prev = [law.initial_input() if law.has_memory else None for law in self.laws]
        self._u: np.ndarray | None = None
        self._log: dict[str, float | np.ndarray] = {}

    def commit(self) -> None:
        if self._u is not None:
            for i, law in enumerate(self.laws):
                if law.has_memory:
                    self.u_prev[i] = float(self._u[i])

    def tau_n(self, ts: TaskState) -> np.ndarray:  # type: ignore[override]
        if not isinstance(ts, PhaseCoordinateState):
            raise ConfigError("a phase-coordinates law needs the task state of its map")
        if not ts.coordinates_ok:
            raise IncomputableError(
                f"the phase coordinates {self.names} do not parametrise the submanifold here "
                f"(cond([J; S]) = {ts.coordinate_cond:.3g})",
                law="PhaseCoordinatesLaw",
                cond=ts.coordinate_cond,
            )
        theta, omega = ts.s, ts.s_dot
        scaled = None
        if self.coupling is not None:  # each law in its orbit's time scale λ (module docstring)
            scaled = self.coupling.scales(theta, omega)
        w = omega if scaled is None else omega / scaled[0]
        u = np.array([law.u(theta[i], w[i], self.u_prev[i]) for i, law in enumerate(self.laws)])
        self._u = u  # the laws' own u', remembered by those with memory
        self._log = self._measured(ts, scaled)
        if scaled is not None:
            lam, lam_dot = scaled[0], scaled[1]
            u = lam * lam * u + lam_dot * w
        self._log[logs.U] = u
        return ts.Lambda_n @ u - ts.Gamma_xn.T @ ts.xd + ts.Gamma_n @ ts.nu + ts.Z @ ts.g

    def _measured(
        self, ts: PhaseCoordinateState, scaled: tuple[np.ndarray, ...] | None = None
    ) -> dict[str, float | np.ndarray]:
        theta, omega = ts.s.copy(), ts.s_dot.copy()
        xi = np.array([float(law.orbit.xi(theta[i], omega[i])) for i, law in enumerate(self.laws)])
        out: dict[str, float | np.ndarray] = {logs.S: theta, logs.S_DOT: omega, logs.XI: xi}
        if self.coupling is None:
            out[logs.PHASE] = phase_angles(self.orbits, theta, omega)
            return out
        lam, _, phi, e = scaled if scaled is not None else self.coupling.scales(theta, omega)
        out[logs.PHASE], out[logs.SPEED] = phi, lam
        out[logs.PHASE_DIFFERENCE], out[logs.PHASE_ERROR] = self.coupling.differences(phi), e
        return out

    def log(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        return self._log

    def measure(self, ts: TaskState) -> dict[str, float | np.ndarray]:
        if not isinstance(ts, PhaseCoordinateState):
            return {}
        return self._measured(ts)

    def core_spec(self) -> Any:
        """``_core.PhaseCoordinatesSpec`` (each law's spec, the coupling's) for the compiled loop
        (``vddo/core/coordinates_law.hpp``); None for a subclass, a law or coupling defined in
        Python, or a coupling of orbits normalised otherwise than the laws' (the core takes
        the coupling's θ̄, ω̄ from the laws' orbits).
        """
        if type(self) is not PhaseCoordinatesLaw or _core is None:
            return None
        laws = [law.core_spec() for law in self.laws]
        if any(s is None for s in laws):
            return None
        coupling = None
        if self.coupling is not None:
            coupling = self.coupling.core_spec()
            same = all(
                c.norm == o.norm for c, o in zip(self.coupling.orbits, self.orbits, strict=True)
            )
            if coupling is None or not same:
                return None
        return _core.PhaseCoordinatesSpec(laws=laws, coupling=coupling)
