"""The closed loop in the compiled core: which runs qualify, and running one.

``ClosedLoop`` (``vddo/core/loop.hpp``) is the twin of :meth:`Simulator.run` for the built-in
parts. Each built-in Python class answers its own ``core_spec()`` (a typed spec of
``vddo/core/specs.hpp``, or None for a subclass or a part defined in Python): the controller
(:class:`~vddo.control.TaskController` with its constraint map, :class:`ConstraintPD`, a
:class:`PhaseNullSpaceLaw` or :class:`EnergyLaw` — or, on a :class:`PhaseCoordinateMap`, a
:class:`PhaseCoordinatesLaw` with its coupling — and friction compensations, sampled or
continuous; or the per-joint :class:`JointPhaseController`) and the :class:`Plant`. Where both
answer, the run goes to the core; otherwise :func:`plan` names the part that is not built in,
in one line, and the Python loop runs. The Python path is the reference:
``tests/core/test_core.py`` compares the two.

The run goes to the core in chunks (all of it at once unless an observer or a progress bar
wants to see ticks), with the GIL released, so runs on several threads proceed in parallel.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from vddo.core import core, unavailable
from vddo.sim.trajectory import Trajectory

# the log arrays ClosedLoop.run fills, per controller: the core's own names (_core.LOG_NAMES,
# vddo/core/controller.hpp), which tests/core/test_core.py checks are the schema's (control/logs.py)
LOG_NAMES: dict[str, tuple[str, ...]] = dict(core.LOG_NAMES) if core is not None else {}
CHUNK = 500  # ticks per call when a progress bar is shown


@dataclass
class Plan:
    """What the core runs: the controller's and the plant's specs."""

    controller: object  # _core.TaskControllerSpec or _core.JointControllerSpec
    plant: object  # _core.PlantSpec


def _spec(part):
    return part.core_spec() if hasattr(part, "core_spec") else None


def _python_part(part, seen: set):
    """The innermost part of ``part`` (its attributes and the items of its lists) without a core
    spec, or ``part`` itself: what keeps a run from the core."""
    for value in getattr(part, "__dict__", {}).values():
        items = value if isinstance(value, list | tuple) else (value,)
        for p in items:
            if id(p) in seen or isinstance(p, type):
                continue
            seen.add(id(p))
            if hasattr(p, "core_spec") and p.core_spec() is None:
                return _python_part(p, seen)
            if callable(p) and not hasattr(p, "core_spec") and items is value:
                return p  # a Python callable among the parts (an additive torque)
    return part


def plan(sim) -> tuple[Plan | None, str | None]:
    """(what the core runs, None) where the controller and plant are built in, else (None, why
    not: the part that is not, in one line)."""
    if core is None:
        return None, unavailable
    for role, part in (("controller", sim.controller), ("plant", sim.plant)):
        if _spec(part) is None:
            inner = _python_part(part, {id(part)})
            what = f"the {role} {type(part).__name__}"
            if inner is not part:
                name = getattr(inner, "__qualname__", None) or type(inner).__name__
                what = f"{name} in {what}"
            return None, f"{what} is not built into the core"
    return Plan(sim.controller.core_spec(), sim.plant.core_spec()), None


def run(sim, p: Plan, T, Q, V, TAU, meta: dict, observer, observe_every: int, bar):
    """One run on the core into the simulator's arrays (T, Q, V with rows 0 … K, state at row 0
    set; TAU with K rows); the same Trajectory (or DivergenceError) as the Python loop."""
    from vddo.exceptions import DivergenceError

    n = sim.plant.model.nv
    loop = core.ClosedLoop(
        p.controller,
        p.plant,
        dt=sim.dt,
        substeps=sim.substeps,
        check_every=sim.check_every,
        stop=sim.incomputable == "stop",
        vector_space=sim._integrate is np.add,
    )
    start = time.perf_counter()
    K = len(TAU)
    arrays = {
        name: np.full((K, width) if vector else K, np.nan)
        for name, width, vector in loop.log_columns()
    }
    checks = np.full((-(-K // sim.check_every), 3), np.nan)
    rng = np.random.default_rng(sim.seed)
    noise = rng.normal(0.0, sim.noise_std, (K, n)) if sim.noise_std > 0 else np.empty((0, n))
    tau = np.zeros(n)
    every = K
    if observer is not None:
        every = observe_every
        observer(0.0, Q[0])
    elif bar is not None:
        every = CHUNK
    k, n_incomp, stopped = 0, 0, None
    status = core.RunStatus
    while k < K:
        k1 = min(K, k + every)
        res = loop.run(k, k1, Q, V, TAU, noise, arrays, checks, tau)
        n_incomp += res.incomputable
        k += res.ticks
        if k > 0:
            tau = TAU[k - 1].copy()
        if bar is not None:
            bar.update(res.ticks)
        if res.status == status.stopped:
            stopped = float(T[k])
            break
        if res.status in (status.torque_not_finite, status.diverged):
            traj = _trajectory(T, Q, V, TAU, arrays, checks, k, meta, n_incomp, start, sim)
            if res.status == status.torque_not_finite:
                err = DivergenceError(
                    f"non-finite torque {TAU[k]} at t = {T[k]:.4f} s, q = {Q[k]}, v = {V[k]}",
                    float(T[k]),
                    Q[k].copy(),
                    V[k].copy(),
                )
            else:
                err = DivergenceError(
                    f"simulation diverged at t = {T[k + 1]:.4f} s: q = {Q[k + 1]}, "
                    f"v = {V[k + 1]} (last torque {TAU[k]})",
                    float(T[k + 1]),
                    Q[k + 1].copy(),
                    V[k + 1].copy(),
                )
            err.trajectory = traj
            raise err
        if res.status == status.refused:
            return None  # a snapshot refused a state: the Python path says precisely why
        if observer is not None and k % observe_every == 0:
            observer(float(T[k]), Q[k])
    if stopped is not None:
        T, Q, V, TAU = T[: k + 1], Q[: k + 1], V[: k + 1], TAU[:k]
    traj = _trajectory(T, Q, V, TAU, arrays, checks, k, meta, n_incomp, start, sim)
    traj.stopped_incomputable_at = stopped
    return traj


def _trajectory(T, Q, V, TAU, arrays, checks, k, meta, n_incomp, start, sim) -> Trajectory:
    computed = k - n_incomp
    lg = {c: a[:k] for c, a in arrays.items()} if computed > 0 else {}
    n_checks = -(-k // sim.check_every) if k else 0
    return Trajectory(
        t=T[: k + 1],
        q=Q[: k + 1],
        v=V[: k + 1],
        tau=TAU[:k],
        logs=lg,
        meta={**meta, "loop": "compiled"},
        incomputable_ticks=n_incomp,
        wall_seconds=time.perf_counter() - start,
        step_errors=checks[:n_checks],
    )
