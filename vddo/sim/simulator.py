"""Closed loop of a controller and a plant: zero-order-hold (or continuous) control, RK4 sub-steps,
step doubling, divergence detection, logs."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from vddo.control.base import Controller
from vddo.dynamics.rk4 import Held, integrator, rk4_step
from vddo.exceptions import ConfigError, DivergenceError, IncomputableError
from vddo.plant.plant import Plant
from vddo.sim import compiled
from vddo.sim.stability import CHECK_EVERY, Analysis, analyse
from vddo.sim.trajectory import Trajectory

MAX_RUN_BYTES = 4 * 2**30
"""Memory a run's arrays may take [bytes]; longer runs are refused before anything is allocated."""
_LOG_COLUMNS_PER_DOF, _LOG_COLUMNS_FIXED = 4, 32  # allowance for the controllers' logs


class Simulator:
    """Closed loop of a :class:`Controller` and a :class:`Plant`.

    Args:
        plant: the simulated robot.
        controller: the torque law; sampled ones run once per ``dt`` with zero-order hold,
            continuous ones at each RK4 stage.
        dt: control period ΔT [s] (> 0).
        substeps: RK4 steps per control period: an integer ≥ 1, or ``"auto"`` (the default):
            the fewest that keep h·λ within the margin of RK4's stability region for the
            closed loop's fastest rates at the start state (:mod:`vddo.sim.stability`).
        noise_std: standard deviation of the velocity-measurement noise [rad/s] the controller
            sees (drawn once per tick, seeded).
        seed: seed of the noise generator.
        incomputable: ``"stop"`` ends the run at the first incomputable tick (recorded in the
            trajectory), ``"hold"`` keeps the previous torque and counts the tick.
        loop: ``"auto"`` runs the whole loop in the compiled core where the controller, laws
            and plant are built-in ones (:mod:`vddo.sim.compiled`; the trajectory's
            ``meta["loop"]`` and :attr:`loop_note` say which ran and why), ``"python"`` always
            the Python loop below, the reference.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        dt: float = 0.002,
        substeps: int | str = "auto",
        noise_std: float = 0.0,
        seed: int = 0,
        incomputable: str = "hold",
        loop: str = "auto",
    ) -> None:
        if loop not in ("auto", "python"):
            raise ConfigError(f"loop must be 'auto' or 'python', got {loop!r}")
        self.loop = loop
        self.loop_note: str | None = None
        if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt must be a positive number of seconds, got {dt!r}")
        if substeps != "auto" and not (
            isinstance(substeps, int) and not isinstance(substeps, bool) and substeps >= 1
        ):
            raise ConfigError(f"substeps must be an integer ≥ 1 or 'auto', got {substeps!r}")
        if not noise_std >= 0:
            raise ConfigError(f"noise_std must be ≥ 0, got {noise_std!r}")
        if incomputable not in ("stop", "hold"):
            raise ConfigError(f"incomputable must be 'stop' or 'hold', got {incomputable!r}")
        self.plant = plant
        self.controller = controller
        self.dt = float(dt)
        self.substeps_requested = substeps
        self.substeps = 1 if substeps == "auto" else substeps  # "auto" is resolved per run
        self.check_every = CHECK_EVERY
        self.noise_std = float(noise_std)
        self.seed = seed
        self.incomputable = incomputable
        self._integrate = integrator(plant.model)

    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray | None,
        t_final: float,
        progress: bool = False,
        observer: Callable[[float, np.ndarray], None] | None = None,
        observe_every: int = 1,
        analysis: Analysis | None = None,
    ) -> Trajectory:
        """Simulate from (q0, v0) for ``t_final`` seconds.

        ``observer(t, q)``, if given, is called with the state at t = 0 and after every
        ``observe_every``-th tick (a live viewer streams from it while the run goes on).
        ``analysis`` is :meth:`analyse` of (q0, v0) if already done (it fixes the substeps).
        One tick in :attr:`check_every` is integrated again with twice the substeps; the
        differences go to the trajectory's ``step_errors`` (step doubling).

        Raises:
            ConfigError: t_final is not a positive number of control periods, or the run's
                arrays would not fit in :data:`MAX_RUN_BYTES`.
            DivergenceError: the state or torque became non-finite (names time and state; its
                ``trajectory`` is the run up to the last finite state).
        """
        robot = self.plant.robot
        q = robot.check_q(q0, "q0").copy()
        v = np.zeros(robot.nv) if v0 is None else robot.check_v(v0, "v0").copy()
        K = self.ticks(t_final)
        n, nq = robot.nv, robot.nq
        if analysis is None:
            analysis = self.analyse(q, v)
        self.substeps = analysis.substeps
        checks: list[tuple[float, float, float]] = []
        T = np.arange(K + 1) * self.dt
        Q = np.empty((K + 1, nq))
        V = np.empty((K + 1, n))
        TAU = np.empty((K, n))
        logs: dict[str, np.ndarray] = {}
        ctrl, plant = self.controller, self.plant
        ctrl.reset()
        plant.reset()
        rng = np.random.default_rng(self.seed)
        h = self.dt / self.substeps
        noise = self.noise_std > 0
        tau = np.zeros(n)
        n_incomp, stopped = 0, None
        Q[0], V[0] = q, v
        bar = None
        start = time.perf_counter()
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=K, unit="tick", leave=False, mininterval=0.5)
        meta = {
            "robot": robot.name,
            "dt": self.dt,
            "substeps": self.substeps,
            "sampled": ctrl.sampled,
            "integration": analysis.as_dict(),
        }
        args, why = compiled.plan(self) if self.loop == "auto" else (None, "loop = 'python'")
        self.loop_note = why
        if args is not None:
            try:
                tr = compiled.run(self, args, T, Q, V, TAU, meta, observer, observe_every, bar)
            except BaseException:
                if bar is not None:
                    bar.close()
                raise
            if tr is not None:
                if bar is not None:
                    bar.close()
                return tr
            if bar is not None:
                bar.reset()
            self.loop_note = "a state the compiled snapshot refused; rerun on the Python path"
            ctrl.reset()
            plant.reset()
        meta["loop"] = "python"
        dv = np.zeros(n)  # this tick's velocity-measurement noise, held across its RK4 stages

        def control(ts: float, qs: np.ndarray, vs: np.ndarray) -> np.ndarray:
            return ctrl.compute(ts, qs, vs + dv if noise else vs)

        def actuated(ts: float, qs: np.ndarray, vs: np.ndarray) -> np.ndarray:
            return plant.saturated(control(ts, qs, vs))

        k = 0
        t = T[0]
        if observer is not None:
            observer(0.0, q)

        def partial_run(k_last: int) -> Trajectory:
            """The run up to tick k_last's start (its state is the last finite one)."""
            return Trajectory(
                t=T[: k_last + 1],
                q=Q[: k_last + 1],
                v=V[: k_last + 1],
                tau=TAU[:k_last],
                logs={name: arr[:k_last] for name, arr in logs.items()},
                meta=meta,
                incomputable_ticks=n_incomp,
                wall_seconds=time.perf_counter() - start,
                step_errors=np.array(checks, float).reshape(-1, 3),
            )

        try:
            # overflow/invalid arithmetic anywhere in the loop means the run diverged
            with np.errstate(over="raise", invalid="raise"):
                for k in range(K):
                    t = T[k]
                    plant.begin_tick(t, q)
                    if noise:
                        dv[:] = rng.normal(0.0, self.noise_std, n)
                    try:
                        tau_k = control(t, q, v)
                    except IncomputableError:
                        n_incomp += 1
                        if self.incomputable == "stop":
                            stopped = float(t)
                            break
                        tau_k = tau  # previous torque, held; the law's logs stay NaN here
                    else:
                        ctrl.commit()
                        for name, val in ctrl.log().items():
                            arr = logs.get(name)
                            if arr is None:
                                val = np.asarray(val, float)
                                arr = logs[name] = np.full((K, *val.shape), np.nan)
                            arr[k] = val
                    tau = np.array(tau_k, float)
                    TAU[k] = tau
                    if not np.isfinite(tau).all():
                        raise DivergenceError(
                            f"non-finite torque {tau} at t = {t:.4f} s, q = {q}, v = {v}", t, q, v
                        )
                    # saturation is the actuator's: once per tick for a held torque, per stage
                    # otherwise
                    tau_app = plant.saturated(tau)
                    held = Held(tau_app) if ctrl.sampled else actuated
                    q_k, v_k = q, v
                    for s in range(self.substeps):
                        q, v = rk4_step(
                            plant,
                            t + s * h,
                            q,
                            v,
                            h,
                            held,
                            self._integrate,
                            tau1=tau_app if s == 0 else None,
                        )
                    if k % self.check_every == 0:  # step doubling: the same tick at h/2
                        q2, v2 = q_k, v_k
                        for s in range(2 * self.substeps):
                            q2, v2 = rk4_step(
                                plant,
                                t + 0.5 * s * h,
                                q2,
                                v2,
                                0.5 * h,
                                held,
                                self._integrate,
                                tau1=tau_app if s == 0 else None,
                            )
                        dq = (
                            q - q2
                            if self._integrate is np.add
                            else pin.difference(plant.model, q2, q)
                        )
                        checks.append((t, float(np.abs(dq).max()), float(np.abs(v - v2).max())))
                    # NaN fails both comparisons; 1e6 rad/s is no physical state either
                    if not (np.abs(v).max() < 1e6 and np.isfinite(q).all()):
                        raise DivergenceError(
                            f"simulation diverged at t = {T[k + 1]:.4f} s: q = {q}, v = {v} "
                            f"(last torque {tau})",
                            float(T[k + 1]),
                            q,
                            v,
                        )
                    Q[k + 1], V[k + 1] = q, v
                    if observer is not None and (k + 1) % observe_every == 0:
                        observer(float(T[k + 1]), q)
                    if bar is not None:
                        bar.update(1)
        except (OverflowError, FloatingPointError, np.linalg.LinAlgError) as e:
            err = DivergenceError(
                f"simulation diverged at t = {t:.4f} s ({type(e).__name__}: {e}); q = {q}, v = {v}",
                float(t),
                q,
                v,
            )
            err.trajectory = partial_run(k)
            raise err from None
        except DivergenceError as e:
            if e.t is None:
                e.t = float(t)
            e.trajectory = partial_run(k)
            raise
        finally:
            if bar is not None:  # a cleared bar: an error message then starts on a fresh line
                bar.close()
        if stopped is not None:
            T, Q, V, TAU = T[: k + 1], Q[: k + 1], V[: k + 1], TAU[:k]
            logs = {name: arr[:k] for name, arr in logs.items()}
        return Trajectory(
            t=T,
            q=Q,
            v=V,
            tau=TAU,
            logs=logs,
            meta=meta,
            incomputable_ticks=n_incomp,
            stopped_incomputable_at=stopped,
            wall_seconds=time.perf_counter() - start,
            step_errors=np.array(checks, float).reshape(-1, 3),
        )

    def analyse(
        self, q0: np.ndarray, v0: np.ndarray | None = None, progress: bool | None = None
    ) -> Analysis:
        """Stability margins of this simulator's steps at (q0, v0), the substeps to use, and
        warnings (:func:`vddo.sim.stability.analyse`; ``progress``: a bar on stderr once it
        has taken a second, None: where stderr is a terminal)."""
        return analyse(self, q0, v0, progress)

    def ticks(self, t_final: float) -> int:
        """The number K of control ticks of a run of ``t_final`` seconds, checked: at least one
        control period, and the run's arrays (state, torque and a generous allowance for the
        logs) within :data:`MAX_RUN_BYTES`.

        Raises:
            ConfigError: t_final is not finite, shorter than dt, or the run would not fit.
        """
        if not (isinstance(t_final, int | float) and np.isfinite(t_final) and t_final > 0):
            raise ConfigError(f"t_final must be a positive number of seconds, got {t_final!r}")
        if t_final < self.dt * (1.0 - 1e-9):
            raise ConfigError(
                f"t_final = {t_final:g} s is shorter than one control period dt = {self.dt:g} s"
            )
        ratio = t_final / self.dt
        if not ratio < 1e15:
            raise ConfigError(f"t_final = {t_final:g} s is {ratio:.3g} control periods; too long")
        K = int(round(ratio))
        m = self.plant.robot
        columns = m.nq + 2 * m.nv + _LOG_COLUMNS_PER_DOF * m.nv + _LOG_COLUMNS_FIXED
        need = 8.0 * (K + 1) * columns
        if need > MAX_RUN_BYTES:
            raise ConfigError(
                f"a run of {t_final:g} s at dt = {self.dt:g} s is {K:.3g} ticks and needs about "
                f"{need / 2**30:.3g} GiB for its arrays (limit {MAX_RUN_BYTES / 2**30:g} GiB): "
                "use a larger dt or a shorter t_final"
            )
        return K
