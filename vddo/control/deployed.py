"""A vddo controller for a loop of yours: ``compute(q, v) -> τ`` once per control tick, as a
robot's 1 kHz callback or another simulator calls it (:func:`vddo.load_controller` makes one
from a scenario).

Where the controller and all its parts are built into the compiled core (each answers
``core_spec()``), the tick runs in C++ (``vddo/core/compiled_controller.hpp``): the GIL is
released and nothing is allocated per call; τ and the task quantities are written into arrays
made once, which this object hands out as read-only views. Otherwise the Python controller runs
(the reference, same results to round-off). :meth:`DeployedController.spec` writes the
controller as JSON for the C++ library (``vddo/core/include/vddo/controller.hpp``).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from vddo.control import logs
from vddo.control.base import Controller
from vddo.core import core as _core
from vddo.dynamics.rk4 import integrator
from vddo.exceptions import ConfigError, IncomputableError


class DeployedController:
    """One control tick per :meth:`compute` call, for a loop that owns the state.

    Args:
        controller: a vddo controller (``TaskController``, ``JointPhaseController`` or any
            :class:`~vddo.control.base.Controller`); the simulator takes this very object
            (``Simulator(plant, deployed.controller)``), and runs it compiled too where it is
            built in.
        dt: the control period ΔT [s]: the time ``t`` of the k-th call since :meth:`reset` is
            k·ΔT unless given (only a Python controller's law may read it).
        compiled: None (default) runs in the core where the controller is built in; False
            always the Python controller; True requires the core (ConfigError where not).

    A sampled controller computes once per call as one tick and then commits its memory (the
    ZDA-VDDO u_{k−1}); a continuous one is a function of the state. The task quantities of the
    last call (the names of :mod:`vddo.control.logs`: ``x``, ``x_dot``, ``nu``, ``V_x``, ``s``
    = θ, ``s_dot`` = ω, ``u``, ``sigma``, ``xi`` = ξ, ``H``, ``H_tilde``, as the controller
    logs them) are attributes and :attr:`quantities`, read-only views that the next call
    overwrites. One object serves one loop: calls from several threads at once are not safe.
    """

    def __init__(
        self, controller: Controller, dt: float = 0.002, compiled: bool | None = None
    ) -> None:
        if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt must be a positive number of seconds, got {dt!r}", value=dt)
        self.controller = controller
        self.dt = float(dt)
        robot: Any = getattr(controller, "robot", None)
        self.nq: int | None = None if robot is None else robot.nq
        self.nv: int | None = None if robot is None else robot.nv
        spec = controller.core_spec() if _core is not None and compiled is not False else None
        if compiled and spec is None:
            from vddo.core import unavailable

            why = unavailable or f"{type(controller).__name__} is not built into the core"
            raise ConfigError(f"compiled = True: {why}", value=compiled)
        self._spec = spec
        self._core: Any = None
        if spec is not None:
            if isinstance(spec, _core.TaskControllerSpec):
                vector = integrator(robot.model) is np.add
                self._core = _core.ControllerCore(spec, vector_space=vector)
            else:
                self._core = _core.ControllerCore(spec)
            self._tau = self._core.tau
            self._views: Mapping[str, np.ndarray] = MappingProxyType(dict(self._core.quantities))
        else:
            self._tau = np.zeros(self.nv or 0)
            self._tau.flags.writeable = False
            self._views = MappingProxyType({})
        self._k = 0
        self.reset()

    @property
    def compiled(self) -> bool:
        """Whether the tick runs in the compiled core."""
        return self._core is not None

    @property
    def sampled(self) -> bool:
        """Zero-order hold, once per tick (True), or a function of the state (False)."""
        return bool(self.controller.sampled)

    @property
    def tau(self) -> np.ndarray:
        """The last call's τ (nv) [N·m], a read-only view."""
        return self._tau

    @property
    def quantities(self) -> Mapping[str, np.ndarray]:
        """The task quantities of the last call by the log schema's names (read-only views;
        NaN before the first call of a compiled controller)."""
        return self._views

    def __getattr__(self, name: str) -> np.ndarray:
        if name in logs.SCHEMA and not name.startswith("_"):
            views = self.__dict__.get("_views", {})
            if name in views:
                return views[name]
            raise AttributeError(
                f"{type(self.controller).__name__} does not log {name!r}; it logs {sorted(views)}"
            )
        raise AttributeError(name)

    def reset(self) -> None:
        """Forget the controller's memory (ZDA-VDDO's u_{k−1}, the prediction's torque) and
        restart the tick count."""
        self._k = 0
        self.controller.reset()
        if self._core is not None:
            self._core.reset()

    def compute(
        self,
        q: np.ndarray,
        v: np.ndarray,
        t: float | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """τ ∈ R^nv [N·m] at the measured (q ∈ R^nq, v ∈ R^nv), as one control tick.

        Returns the controller's own read-only array (:attr:`tau`; compiled, a view into the
        core's buffer, the same object every call and overwritten by the next: copy it to keep
        it), or ``out`` (a writeable float64 array of nv entries) with τ written into it.
        ``t`` [s] defaults to k·ΔT for the k-th call since :meth:`reset`.

        Raises:
            IncomputableError: the law cannot be computed at this state (VDDO where ξ_ω = 0);
                the previous torque is the caller's to hold, as the simulator does.
            SingularityError: the constraint Jacobian lost rank at q.
            ConfigError: q or v has the wrong size.
        """
        k = self._k
        if self._core is not None:
            try:
                if out is None:
                    tau = self._core.compute(q, v)
                else:
                    self._core.compute_into(q, v, out)
                    tau = out
            except ValueError as e:
                raise ConfigError(str(e), q=q, v=v) from None
            except (_core.IncomputableTick, _core.RefusedState):
                self._explain(q, v, k)
            self._k = k + 1
            return tau
        t_k = k * self.dt if t is None else float(t)
        q, v = np.asarray(q, float), np.asarray(v, float)
        tau_py = np.asarray(self.controller.compute(t_k, q, v))
        self.controller.commit()
        self._k = k + 1
        self._tau = tau_py.copy()
        self._tau.flags.writeable = False
        views = {}
        for name, val in self.controller.log().items():
            a = np.array(val, float)
            a.flags.writeable = False
            views[name] = a
        self._views = MappingProxyType(views)
        if out is not None:
            out[...] = tau_py
            return out
        return self._tau

    def _explain(self, q: np.ndarray, v: np.ndarray, k: int) -> None:
        """The Python controller's own error at the state the core refused (its message names
        why); a generic one where it computes there (its memory may differ)."""
        self.controller.compute(k * self.dt, np.asarray(q, float), np.asarray(v, float))
        raise IncomputableError(
            f"{type(self.controller).__name__}: incomputable at q = {np.asarray(q)}, "
            f"v = {np.asarray(v)}",
            law=type(self.controller).__name__,
        )

    def spec(self) -> str:
        """The controller as strict JSON for the C++ library (``vddo::Controller::from_json``,
        ``vddo/core/include/vddo/controller.hpp``): the robot model (its URDF, the locked
        joints, the inertias and a check of M at q_default) and the typed specs of
        ``vddo/core/specs.hpp`` by their field names.

        Raises:
            ConfigError: the controller is not built into the core (no typed spec), or its
                robot was not loaded from a URDF the C++ side can read.
        """
        from vddo.control.spec_json import spec_json

        if self._spec is None:
            spec = self.controller.core_spec() if _core is not None else None
            if spec is None:
                raise ConfigError(
                    f"{type(self.controller).__name__} is not built into the compiled core: "
                    "it has no spec for the C++ library (its Python object runs here)"
                )
        else:
            spec = self._spec
        return spec_json(self.controller, spec, self.dt)
