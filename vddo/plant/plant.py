"""The simulated robot: forward dynamics with friction, saturation, external torques and holds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vddo.core import core as _core
from vddo.dynamics.friction import Friction
from vddo.dynamics.rk4 import ModelDynamics
from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.plant.interaction import ExternalTorque, Hold, _within


class Plant(ModelDynamics):
    """The simulated robot: forward dynamics with friction, saturation, external torques, holds.

    Args:
        robot: the plant's model (may differ from the controller's, see :meth:`Robot.scaled`).
        friction: plant friction (none by default).
        saturate: clip the commanded torque at the URDF effort limits.
        external: scheduled external torques.
        holds: human-interaction holds.
    """

    def __init__(
        self,
        robot: Robot,
        friction: Friction | None = None,
        saturate: bool = True,
        external: Sequence[ExternalTorque] = (),
        holds: Sequence[Hold] = (),
    ) -> None:
        super().__init__(robot)
        n = self.model.nv
        self.friction = (friction or Friction()).bind(n)
        self.saturate = saturate
        self.limit = robot.effort_limit
        self._clip = saturate and bool(np.isfinite(self.limit).any())
        self.external = list(external)
        self._ext = []  # (t_start, t_end, τ ∈ R^n): the caller's objects are left as they are
        for e in self.external:
            tau = np.asarray(e.tau, float)
            if tau.shape != (n,):
                raise ConfigError(f"external torque has {tau.size} entries, the robot has nv = {n}")
            self._ext.append((e.t_start, e.t_end, tau))
        self.holds = sorted(holds, key=lambda h: h.t_start)
        self._hold_sel = []
        for h in self.holds:
            if not h.t_end > h.t_start:
                raise ConfigError(f"hold interval [{h.t_start}, {h.t_end}) is empty")
            if h.joints is None:
                sel = np.arange(n)
            else:
                sel = np.array([robot.joint_v_index(j) for j in h.joints], int)
            self._hold_sel.append(sel)
        self._tau = np.zeros(n)
        self._tf = np.zeros(n)
        self.reset()

    @property
    def quiet(self) -> bool:
        """Nothing but the actuator torque acts in this tick (no friction, external torque or
        hold): the acceleration is aba of it alone."""
        return self._quiet

    def reset(self) -> None:
        # a hold's anchor: (selected joints, q at the grab, K [N·m/rad], D [N·m·s/rad])
        self._anchor: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._ext_now: np.ndarray | None = None
        self._holds_now: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        # nothing but the actuator torque acts: the RK4 stages call pin.aba directly
        self._quiet = not self.friction.active

    def core_spec(self) -> Any:
        """The plant as the compiled loop takes it (``_core.PlantSpec``), or None (a subclass,
        or a friction model defined in Python)."""
        friction = self.friction.core_spec()
        if type(self) is not Plant or friction is None:
            return None
        return _core.PlantSpec(
            model=self.model,
            limit=np.asarray(self.limit, float),
            clip=bool(self._clip),
            friction=friction,
            external=[
                _core.ExternalSpec(t_start=t0, t_end=t1, tau=tau) for t0, t1, tau in self._ext
            ],
            holds=[
                _core.HoldSpec(
                    t_start=h.t_start,
                    t_end=h.t_end,
                    joints=[int(i) for i in sel],
                    omega=float(h.omega),
                )
                for h, sel in zip(self.holds, self._hold_sel, strict=True)
            ],
        )

    def saturated(self, tau: np.ndarray) -> np.ndarray:
        """The actuators' output: the commanded torque clipped at the effort limits [N·m]."""
        return np.clip(tau, -self.limit, self.limit) if self._clip else tau

    def begin_tick(self, t: float, q: np.ndarray) -> None:
        """Switch the schedule at a tick start: external torques and holds act on the ticks whose
        start time lies in their interval (the controller's clock), and a hold anchors the
        grab at its first tick."""
        ext = None
        for t0, t1, tau in self._ext:
            if _within(t, t0, t1):
                ext = tau.copy() if ext is None else ext + tau
        self._ext_now = ext
        self._holds_now = []
        for i, h in enumerate(self.holds):
            if _within(t, h.t_start, h.t_end):
                if i not in self._anchor:
                    sel = self._hold_sel[i]
                    Minv = pin.computeMinverse(self.model, self.data, q)
                    # inertia the held joints show while the others stay free: [(M⁻¹)_hh]⁻¹
                    Lh = np.linalg.inv(Minv[np.ix_(sel, sel)])
                    self._anchor[i] = (sel, q.copy(), h.omega**2 * Lh, 2.0 * h.omega * Lh)
                self._holds_now.append(self._anchor[i])
        self._quiet = not (self.friction.active or ext is not None or self._holds_now)

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ ∈ R^n of the plant under the actuator torque ``tau`` (already saturated, see
        :meth:`saturated`) plus friction, and the external torques and holds of this tick."""
        if self._quiet:
            return pin.aba(self.model, self.data, q, v, tau)
        return pin.aba(self.model, self.data, q, v, self._applied(q, v, tau))

    def _applied(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """τ + friction + external torques − holds' PD of this tick ∈ R^n (a buffer of the
        plant's, valid until the next call)."""
        tt = self._tau
        np.copyto(tt, tau)
        if self.friction.active:
            tt += self.friction.torque(v, self._tf)
        if self._ext_now is not None:
            tt += self._ext_now
        for sel, q_a, K, D in self._holds_now:
            dq = pin.difference(self.model, q_a, q)[sel]
            tt[sel] -= K @ dq + D @ v[sel]
        return tt
