"""Closed-loop simulator: zero-order-hold (or continuous) control, RK4 plant on the manifold.

The plant is ``pin.aba`` of a (possibly different) :class:`~vddo.model.Robot`, integrated with
RK4 sub-steps; positions advance with ``pin.integrate`` so nq ≠ nv robots work. The plant adds
smooth viscous + Coulomb friction, torque saturation at the URDF effort limits, scheduled external
torques and *holds* — intervals in which a person grabs chosen joints (a stiff, critically damped
spring-damper anchored where the joints were at the grab).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import pinocchio as pin

from vddo.controllers.base import Controller
from vddo.exceptions import ConfigError, DivergenceError, IncomputableError, NotSupportedError
from vddo.model import Robot
from vddo.stability import CHECK_EVERY, Analysis, analyse

try:  # optional C extensions (setup.py); without them the NumPy branches run
    from vddo import _rk4
except ImportError:  # pragma: no cover - depends on the install
    _rk4 = None
try:
    from vddo import _phase
except ImportError:  # pragma: no cover
    _phase = None


@dataclass
class Friction:
    """Smooth friction torque τ_f = −(b_v ⊙ v + b_c ⊙ tanh(v / ε)) [N·m].

    Args:
        viscous: b_v ∈ R^n [N·m·s/rad] (scalar broadcasts).
        coulomb: b_c ∈ R^n [N·m].
        eps: smoothing velocity ε [rad/s].
    """

    viscous: float | Sequence[float] = 0.0
    coulomb: float | Sequence[float] = 0.0
    eps: float = 0.01

    def torque(self, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.multiply(self._bv, v, out=out)
        out += self._bc * np.tanh(v / self.eps)
        np.negative(out, out=out)
        return out

    def bind(self, n: int) -> Friction:
        self._bv = np.broadcast_to(np.asarray(self.viscous, float), (n,)).copy()
        self._bc = np.broadcast_to(np.asarray(self.coulomb, float), (n,)).copy()
        if np.any(self._bv < 0) or np.any(self._bc < 0) or not self.eps > 0:
            raise ConfigError(
                f"friction needs viscous ≥ 0, coulomb ≥ 0, eps > 0; got {self.viscous}, "
                f"{self.coulomb}, {self.eps}"
            )
        self._active = bool(self._bv.any() or self._bc.any())
        return self

    @property
    def active(self) -> bool:
        """Whether any friction coefficient is non-zero (fixed by :meth:`bind`)."""
        return self._active


@dataclass
class ExternalTorque:
    """A constant joint torque τ_ext ∈ R^n [N·m] applied on the ticks starting in
    [t_start, t_end) (like holds, the schedule switches at control ticks)."""

    t_start: float
    t_end: float
    tau: Sequence[float]


@dataclass
class Hold:
    """A person stops the robot during [t_start, t_end): chosen joints (all if ``joints`` is
    None) are grabbed by a critically damped spring-damper anchored where they were at t_start.

    Matrix gains K = ω² Λ_h, D = 2ω Λ_h with Λ_h = [(M⁻¹)_hh]⁻¹ the inertia the held joints h
    show at the grab while the other joints stay free (M itself when all are held), so the held
    joints settle like a critically damped pair of poles at −ω, ω = ``omega`` [rad/s]: stiff
    enough to stop the robot against the controller, within RK4's stability region for steps
    up to ~2.7/ω.
    """

    t_start: float
    t_end: float
    joints: Sequence[str] | None = None
    omega: float = 100.0


@dataclass
class Trajectory:
    """A simulated run. K ticks of period dt.

    t ∈ R^{K+1} [s]; q ∈ R^{(K+1)×nq}; v ∈ R^{(K+1)×nv}; tau ∈ R^{K×n} (torque the controller
    commanded at tick k, before saturation); logs: name → array with K rows (controller
    quantities at t[k]). ``incomputable_ticks`` counts ticks the law could not compute;
    ``stopped_incomputable_at`` is the time the run stopped because of one (None if it did not).
    ``step_errors`` ∈ R^{C×3}: (t [s], |δq|∞, |δv|∞) of the simulator's step-doubling checks.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    incomputable_ticks: int = 0
    stopped_incomputable_at: float | None = None
    wall_seconds: float = 0.0
    step_errors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def t_ticks(self) -> np.ndarray:
        return self.t[: len(self.tau)]

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` atomically (a temporary file renamed in place)."""
        path = Path(path)
        tmp = path.with_suffix(".tmp.npz")
        meta = dict(
            self.meta,
            incomputable_ticks=self.incomputable_ticks,
            stopped_incomputable_at=self.stopped_incomputable_at,
            wall_seconds=self.wall_seconds,
        )
        arrays = {f"log__{k}": v for k, v in self.logs.items()}
        np.savez_compressed(
            tmp,
            t=self.t,
            q=self.q,
            v=self.v,
            tau=self.tau,
            step_errors=self.step_errors,
            meta=json.dumps(meta),
            **arrays,
        )
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`save`.

        Raises:
            ConfigError: the file is missing or is not a vddo trajectory.
        """
        try:
            return cls._load(path)
        except (OSError, ValueError, KeyError) as e:
            raise ConfigError(
                f"cannot read trajectory {str(path)!r}: {e} (expected a "
                "trajectory.npz written by vddo run)"
            ) from None

    @classmethod
    def _load(cls, path: str | Path) -> Trajectory:
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            logs = {k[5:]: f[k] for k in f.files if k.startswith("log__")}
            return cls(
                t=f["t"],
                q=f["q"],
                v=f["v"],
                tau=f["tau"],
                logs=logs,
                meta=meta,
                incomputable_ticks=int(meta.pop("incomputable_ticks", 0)),
                stopped_incomputable_at=meta.pop("stopped_incomputable_at", None),
                wall_seconds=float(meta.pop("wall_seconds", 0.0)),
                step_errors=f["step_errors"] if "step_errors" in f.files else np.zeros((0, 3)),
            )


class Plant:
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
    ):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        n = self.model.nv
        self.friction = (friction or Friction()).bind(n)
        self.saturate = saturate
        self.limit = robot.effort_limit
        self._clip = saturate and bool(np.isfinite(self.limit).any())
        self.external = list(external)
        for e in self.external:
            e.tau = np.asarray(e.tau, float)
            if e.tau.shape != (n,):
                raise ConfigError(
                    f"external torque has {e.tau.size} entries, the robot has nv = {n}"
                )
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
        # the C RK4 stages' storage (vector-space models only take that path; nq = nv there)
        self._rk4_ws = _RK4Workspace(n) if _rk4 is not None else None
        self.reset()

    def reset(self) -> None:
        self._anchor: dict[int, tuple] = {}
        self._ext_now, self._holds_now = None, []
        # nothing but the actuator torque acts: the RK4 stages call pin.aba directly
        self._quiet = not self.friction.active

    def saturated(self, tau: np.ndarray) -> np.ndarray:
        """The actuators' output: the commanded torque clipped at the effort limits [N·m]."""
        return np.clip(tau, -self.limit, self.limit) if self._clip else tau

    def begin_tick(self, t: float, q: np.ndarray) -> None:
        """Switch the schedule at a tick start: external torques and holds act on the ticks whose
        start time lies in their interval (the controller's clock), and a hold anchors the
        grab at its first tick."""
        ext = None
        for e in self.external:
            if _within(t, e.t_start, e.t_end):
                ext = e.tau.copy() if ext is None else ext + e.tau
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
        tt = self._tau
        np.copyto(tt, tau)
        if self.friction.active:
            tt += self.friction.torque(v, self._tf)
        if self._ext_now is not None:
            tt += self._ext_now
        for sel, q_a, K, D in self._holds_now:
            dq = pin.difference(self.model, q_a, q)[sel]
            tt[sel] -= K @ dq + D @ v[sel]
        return pin.aba(self.model, self.data, q, v, tt)


_VECTOR_JOINTS = {
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelRevoluteUnaligned",
    "JointModelPrismaticUnaligned",
}


def integrator(model: pin.Model):
    """q ⊕ dq for ``model``: ``np.add`` where all joints are revolute or prismatic (their
    configurations form a vector space, and :func:`rk4_step` then takes its fast path),
    ``pin.integrate`` otherwise (continuous joints, free flyers, spherical joints)."""
    if model.nq == model.nv and all(j.shortname() in _VECTOR_JOINTS for j in model.joints[1:]):
        return np.add
    return partial(pin.integrate, model)


class _RK4Workspace:
    """Storage of one RK4 step in C (see ``vddo/_rk4.c``): qs, vs are the stage state handed to
    the torque and to aba, overwritten stage by stage."""

    def __init__(self, n: int):
        self.buf = np.zeros(14 * n)
        self.qs, self.vs = self.buf[2 * n : 3 * n], self.buf[3 * n : 4 * n]
        self.bound = _rk4.bind(self.buf, n)


def _within(t: float, t0: float, t1: float) -> bool:
    """t ∈ [t0, t1) up to 1 ns, so that k·ΔT round-off does not move an event by a tick."""
    return t0 - 1e-9 <= t < t1 - 1e-9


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
            closed loop's fastest rates at the start state (:mod:`vddo.stability`).
        noise_std: standard deviation of the velocity-measurement noise [rad/s] the controller
            sees (drawn once per tick, seeded).
        seed: seed of the noise generator.
        incomputable: ``"stop"`` ends the run at the first incomputable tick (recorded in the
            trajectory), ``"hold"`` keeps the previous torque and counts the tick.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        dt: float = 0.002,
        substeps: int | str = "auto",
        noise_std: float = 0.0,
        seed: int = 0,
        incomputable: str = "stop",
    ):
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
        dv = np.zeros(n)  # this tick's velocity-measurement noise, held across its RK4 stages

        def control(ts, qs, vs):
            return ctrl.compute(ts, qs, vs + dv if noise else vs)

        def actuated(ts, qs, vs):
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

        meta = {
            "robot": robot.name,
            "dt": self.dt,
            "substeps": self.substeps,
            "sampled": ctrl.sampled,
            "integration": analysis.as_dict(),
        }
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
                    # saturation is the actuator's: once per tick for a held torque, per stage otherwise
                    tau_app = plant.saturated(tau)
                    held = _constant(tau_app) if ctrl.sampled else actuated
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

    def analyse(self, q0: np.ndarray, v0: np.ndarray | None = None) -> Analysis:
        """Stability margins of this simulator's steps at (q0, v0), the substeps to use, and
        warnings (:func:`vddo.stability.analyse`)."""
        return analyse(self, q0, v0)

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


def rk4_step(plant: Plant, t, q, v, h, torque, integrate, tau1=None):
    """One RK4 step of length h [s] on the configuration manifold.

    ``torque(t, q, v)`` gives the actuator torque at each stage (a held value for a sampled
    controller); ``tau1``, when given, is the first stage's torque already computed.
    ``integrate(q, dq)`` is q ⊕ dq (``np.add`` for vector-space models, which then step the
    stacked state x = (q, v) in fewer array operations). Returns (q, v) at t + h.
    """
    acc = plant.acceleration
    if integrate is np.add and _rk4 is not None:
        # the stage arithmetic in C (vddo/_rk4.c), bit for bit the NumPy branch below
        ws = plant._rk4_ws
        bound, qs, vs, th = ws.bound, ws.qs, ws.vs, t + 0.5 * h
        _rk4.begin(bound, q, v)
        _rk4.stage(bound, 0, acc(t, qs, vs, torque(t, qs, vs) if tau1 is None else tau1), h)
        _rk4.stage(bound, 1, acc(th, qs, vs, torque(th, qs, vs)), h)
        _rk4.stage(bound, 2, acc(th, qs, vs, torque(th, qs, vs)), h)
        _rk4.stage(bound, 3, acc(t + h, qs, vs, torque(t + h, qs, vs)), h)
        return qs.copy(), vs.copy()
    if integrate is np.add:
        n = v.size
        x = np.concatenate((q, v))
        k1 = np.concatenate((v, acc(t, q, v, torque(t, q, v) if tau1 is None else tau1)))
        x2 = x + (0.5 * h) * k1
        q2, v2 = x2[:n], x2[n:]
        k2 = np.concatenate((v2, acc(t + 0.5 * h, q2, v2, torque(t + 0.5 * h, q2, v2))))
        x3 = x + (0.5 * h) * k2
        q3, v3 = x3[:n], x3[n:]
        k3 = np.concatenate((v3, acc(t + 0.5 * h, q3, v3, torque(t + 0.5 * h, q3, v3))))
        x4 = x + h * k3
        q4, v4 = x4[:n], x4[n:]
        k4 = np.concatenate((v4, acc(t + h, q4, v4, torque(t + h, q4, v4))))
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return x[:n], x[n:]
    a1 = acc(t, q, v, torque(t, q, v) if tau1 is None else tau1)
    q2, v2 = integrate(q, 0.5 * h * v), v + 0.5 * h * a1
    a2 = acc(t + 0.5 * h, q2, v2, torque(t + 0.5 * h, q2, v2))
    q3, v3 = integrate(q, 0.5 * h * v2), v + 0.5 * h * a2
    a3 = acc(t + 0.5 * h, q3, v3, torque(t + 0.5 * h, q3, v3))
    q4, v4 = integrate(q, h * v3), v + h * a3
    a4 = acc(t + h, q4, v4, torque(t + h, q4, v4))
    return (
        integrate(q, (h / 6.0) * (v + 2.0 * (v2 + v3) + v4)),
        v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4),
    )


def _constant(tau: np.ndarray):
    def held(*_):
        return tau

    return held


def _phase_columns_known(laws) -> bool:
    """Whether ``vddo/_phase.c`` evaluates every law's orbit (the built-in ones, not
    subclasses or formulas)."""
    from vddo.orbits import INT_POWER_MAX, Ellipse, SpiricSection, SuperEllipse

    def known(o) -> bool:
        if type(o) is SuperEllipse:  # whole exponents n, n − 1, n − 2: orbits.power's products
            return o.n == int(o.n) and 2 <= o.n <= INT_POWER_MAX
        return type(o) in (Ellipse, SpiricSection)

    return all(known(law.orbit) for law in laws)


def _phase_columns(laws, col_of: dict, B: int, w, wm, div, canc) -> tuple[np.ndarray, np.ndarray]:
    """Per-column parameters of ``_phase.run`` (layout in its header), with the Python-side
    constants computed exactly as the NumPy branch computes them; w, w_m and the VDDO and
    cancelled-form masks are the set-up's per-column arrays."""
    from vddo.orbits import Ellipse, SuperEllipse

    ci, cf = np.zeros((B, 4), np.int64), np.zeros((B, 16))
    for i, law in enumerate(laws):
        o, g, nm = law.orbit, law.gain, law.orbit.norm
        if isinstance(o, Ellipse):
            kind, consts = 0, [o.a, o.b, o.a**2, o.b**2, 1.0 / o.b**2]
        elif isinstance(o, SuperEllipse):
            n = o.n
            kind, consts = 1, [n, n - 1, 0.5 * o.n, o.n - 2.0]
        else:
            kind, consts = 2, [o.C1, o.C2, o.C3, 2 * o.C1, 2 * o.C2]
        sl = col_of[i]
        ci[sl, :2] = [kind, 0 if g.kind == "omega_squared" else 1]
        row = [nm.alpha_theta, nm.alpha_omega, nm.theta_c, nm.omega_c, g.K_omega]
        cf[sl, :5] = row
        cf[sl, 7 : 8 + len(consts)] = [2.0 * nm.alpha_omega, *consts]
    # the laws' weights and forms, as the NumPy branch's set-up encoded them
    ci[:, 2], ci[:, 3], cf[:, 5], cf[:, 6] = div, canc, w, wm
    return ci, cf


@dataclass
class PhaseBatch:
    """Result of :func:`simulate_phase_batch`: B trials, K ticks.

    theta, omega ∈ R^{(K+1)×B} (states at t_k; a trial frozen after it became incomputable keeps
    its last state and is NaN afterwards); u ∈ R^{K×B}; incomputable_at ∈ R^B (tick index or −1).
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    incomputable_at: np.ndarray

    @property
    def computable(self) -> np.ndarray:
        return self.incomputable_at < 0

    @property
    def still(self) -> np.ndarray:
        """Computable trials that never moved from their initial state."""
        moved = (np.abs(self.theta - self.theta[0]) > 1e-12) | (
            np.abs(self.omega - self.omega[0]) > 1e-12
        )
        return self.computable & ~np.any(moved, axis=0)


def one_dof_inertia(robot: Robot, samples: int = 8) -> float:
    """Joint inertia I [kg·m²] of a 1-DOF robot whose M is constant and whose gravity torque is
    zero (e.g. ``vertical_1dof``) — the case where a batch of trials vectorises exactly.

    Raises:
        ConfigError: the robot is not 1-DOF, or M varies, or gravity acts on it.
    """
    if robot.nv != 1:
        raise ConfigError(
            f"batch phase simulation needs a 1-DOF robot; {robot.name!r} has nv = {robot.nv}"
        )
    rng = np.random.default_rng(0)
    Is, gs = [], []
    for _ in range(samples):
        q, v = robot.random_state(rng)
        s = robot.update(q, v, with_dJ=False)
        Is.append(s.M[0, 0])
        gs.append(abs(s.g[0]) + abs(s.C[0, 0]))
    if np.ptp(Is) > 1e-12 * Is[0] or max(gs) > 1e-12:
        raise ConfigError(
            f"robot {robot.name!r}: inertia varies or gravity acts; the batch "
            "simulator needs a constant-inertia, gravity-free joint"
        )
    return float(Is[0])


@np.errstate(over="ignore", invalid="ignore", divide="ignore")  # diverging VDDO trials overflow
def simulate_phase_batch(
    laws,
    theta0,
    omega0,
    robot: Robot,
    dt: float = 0.002,
    t_final: float = 5.0,
    I_hat: float | None = None,
    friction: Friction | None = None,
    b_hat=None,
    backend: str = "auto",
):
    """Vectorised closed loop of VDDO-family laws on a 1-DOF robot, one column per trial.

    ``laws`` is one law or a sequence; each runs from every initial state (θ₀ᵢ, ω₀ᵢ). All trials
    of all laws advance together: per tick the orbit terms (ξ, a = ξ_ω, b = ξ_θω + Kξ) are
    evaluated once per distinct (orbit, gain) and the laws are one elementwise formula,
    u = (w_m u_{k−1} − a b)/(w + a²) with (w, w_m) = (w_u, 0) for VDDO-IR (M6), (w_F, w_F) for
    ZDA-VDDO (M8), and u = −b/a (M4, cancelled form where it applies) for VDDO.

    Zero-order hold at ``dt``; the controller applies τ = Î·u + b̂(ω) (M20); the plant is
    I θ̈ = τ + τ_f(ω) with I from Pinocchio (:func:`one_dof_inertia`). Without friction the
    held-torque step is integrated exactly; with friction by one RK4 step per tick. With Î = I
    and no friction this is the letter's ideal plant M1. A trial whose law becomes incomputable
    is frozen from that tick.

    ``backend``: ``"numpy"`` (the per-tick array loop below), ``"compiled"`` (``vddo/_phase.c``,
    the same arithmetic bit for bit; for the exact step, no b̂, built-in orbits with a whole
    super-ellipse exponent) or ``"auto"`` (compiled where it applies).

    Returns a :class:`PhaseBatch` (one law) or a list of them in the order of ``laws``.
    """
    from vddo.controllers.vddo import VDDO, VDDOIR, ZDAVDDO, cancelled_from, normalised_terms

    if backend not in ("auto", "compiled", "numpy"):
        raise ConfigError(
            f"unknown batch backend {backend!r}; choices: 'auto', 'compiled', 'numpy'"
        )

    single = not isinstance(laws, list | tuple)
    laws = [laws] if single else list(laws)
    I = one_dof_inertia(robot)
    I_hat = I if I_hat is None else float(I_hat)
    th0 = np.array(theta0, float).ravel()
    om0 = np.array(omega0, float).ravel()
    n0, L = th0.size, len(laws)
    # columns grouped by (orbit, gain) so each group's terms are one slice
    keys = []
    for law in laws:
        key = (id(law.orbit), law.gain)
        if key not in keys:
            keys.append(key)
    order = sorted(range(L), key=lambda i: keys.index((id(laws[i].orbit), laws[i].gain)))
    B = n0 * L
    w, wm, div, canc_col = np.zeros(B), np.zeros(B), np.zeros(B, bool), np.zeros(B, bool)
    u_prev = np.zeros(B)
    groups: list[tuple] = []
    col_of = {}
    for pos, i in enumerate(order):
        law, sl = laws[i], slice(pos * n0, (pos + 1) * n0)
        col_of[i] = sl
        if isinstance(law, ZDAVDDO):
            w[sl] = wm[sl] = law.w_F
            u_prev[sl] = law.u0
        elif isinstance(law, VDDOIR):
            w[sl] = law.w_u
        elif isinstance(law, VDDO):
            div[sl] = True
        else:
            raise ConfigError(f"simulate_phase_batch does not know the law {type(law).__name__}")
        cancelled = isinstance(law, VDDO) and law.cancelled
        canc_col[sl] = cancelled
        if groups and groups[-1][0] is law.orbit and groups[-1][1] == law.gain:
            o, g, gsl, canc = groups[-1]
            groups[-1] = (o, g, slice(gsl.start, sl.stop), canc + ([sl] if cancelled else []))
        else:
            groups.append((law.orbit, law.gain, sl, [sl] if cancelled else []))
    th, om = np.tile(th0, L), np.tile(om0, L)
    K = int(round(t_final / dt))
    TH = np.full((K + 1, B), np.nan)
    OM = np.full((K + 1, B), np.nan)
    U = np.full((K, B), np.nan)
    inc = np.full(B, -1, int)
    alive = np.ones(B, bool)
    TH[0], OM[0] = th, om
    a, b = np.empty(B), np.empty(B)
    fr = friction.bind(1) if friction is not None else None
    exact = fr is None or not fr.active
    any_div = bool(div.any())

    def acc(wv, tau):
        return (tau - fr._bv[0] * wv - fr._bc[0] * np.tanh(wv / fr.eps)) / I

    applies = exact and b_hat is None and _phase is not None and _phase_columns_known(laws)
    if backend == "compiled" and not applies:
        raise NotSupportedError(
            "the compiled phase batch needs vddo._phase built, no friction, no b̂ and built-in "
            "orbits with a whole super-ellipse exponent; use backend='numpy'"
        )
    if applies and backend != "numpy":
        ci, cf = _phase_columns(laws, col_of, B, w, wm, div, canc_col)
        c2 = 0.5 * dt * dt
        _phase.run(ci, cf, th, om, u_prev, TH, OM, U, inc, K, float(dt), c2, I, float(I_hat))
        K_loop = 0  # done in C, bit for bit the loop below (tested)
    else:
        K_loop = K
    for k in range(K_loop):
        for orbit, gain, sl, canc in groups:
            tb, wb, xi, gt, a[sl], b[sl] = normalised_terms(orbit, gain, th[sl], om[sl])
            for vs in canc:  # column ranges relative to the group
                r = slice(vs.start - sl.start, vs.stop - sl.start)
                a[vs], b[vs] = cancelled_from(orbit, gain, tb[r], wb[r], xi[r], gt[r])
        u = (wm * u_prev - a * b) / (w + a * a)
        if any_div:
            u = np.where(div, -b / a, u)
        ok = np.isfinite(u)
        if not ok.all():
            newly = alive & ~ok
            if newly.any():
                inc[newly] = k
                alive &= ok
                om[newly] = 0.0  # frozen: zero velocity and input keep θ exactly where it is
        if inc_any := (inc >= 0).any():
            u = np.where(alive, u, 0.0)
        tau = I_hat * u + (b_hat(om) if b_hat is not None else 0.0)
        if exact:  # constant acceleration over the hold: the step is exact
            acc0 = tau / I
            if inc_any:
                acc0[~alive] = 0.0  # b̂(0) may be non-zero
            th = th + dt * om + (0.5 * dt * dt) * acc0
            om = om + dt * acc0
        else:  # RK4 with a held torque
            a1 = acc(om, tau)
            w2 = om + 0.5 * dt * a1
            a2 = acc(w2, tau)
            w3 = om + 0.5 * dt * a2
            a3 = acc(w3, tau)
            w4 = om + dt * a3
            a4 = acc(w4, tau)
            th_new = th + (dt / 6.0) * (om + 2.0 * (w2 + w3) + w4)
            om_new = om + (dt / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
            th, om = (
                (np.where(alive, th_new, th), np.where(alive, om_new, om))
                if inc_any
                else (th_new, om_new)
            )
        u_prev = u
        U[k] = u
        TH[k + 1] = th
        OM[k + 1] = om
    # after a trial became incomputable at tick k its record stops: input from k, state from k+1
    dead = inc >= 0
    if dead.any():
        rows = np.arange(K + 1)[:, None]
        TH[(rows > inc) & dead] = np.nan
        OM[(rows > inc) & dead] = np.nan
        U[(rows[:-1] >= inc) & dead] = np.nan
    t = np.arange(K + 1) * dt
    out = [
        PhaseBatch(t, TH[:, col_of[i]], OM[:, col_of[i]], U[:, col_of[i]], inc[col_of[i]])
        for i in range(L)
    ]
    return out[0] if single else out
