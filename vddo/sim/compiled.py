"""The closed loop in the compiled core: which runs qualify, and running one.

``ClosedLoop`` (``vddo/core/loop.hpp``) is the twin of :meth:`Simulator.run` for the built-in
parts: a sampled :class:`~vddo.control.TaskController` with :class:`ConstraintPD` and a
:class:`PhaseNullSpaceLaw` (ZDA-VDDO, VDDO-IR or VDDO on an ellipse, super-ellipse or spiric
section, a built-in phase coordinate) or an :class:`EnergyLaw` with a joint or task-coordinate
potential, built-in constraint terms, optional mid-interval
prediction; or the per-joint :class:`JointPhaseController` with such laws and the built-in
friction compensation; on a :class:`Plant` with saturation, friction, external torques and
holds, velocity noise, "hold" or "stop" at incomputable ticks, step doubling and divergence
detection. Anything else (a Python-defined term, law or potential, a formula orbit, additive
torques) runs on the Python path; :func:`plan` says why in one line. The Python path is
the reference: ``tests/test_core.py`` compares the two on the example scenarios.

The run goes to the core in chunks (all of it at once unless an observer or a progress bar
wants to see ticks), with the GIL released, so runs on several threads proceed in parallel.
"""

from __future__ import annotations

import time

import numpy as np

from vddo.control import logs
from vddo.control.constraint import ConstraintPD
from vddo.control.joint_space import JointPhaseController
from vddo.control.nullspace import EnergyLaw, PhaseNullSpaceLaw
from vddo.control.potentials import JointPotential, TaskCoordinatePotential
from vddo.control.task_controller import TaskController
from vddo.core import core, unavailable
from vddo.dynamics.friction import Friction
from vddo.phase.laws import VDDO, VDDOIR, ZDAVDDO
from vddo.phase.orbits import Ellipse, SpiricSection, SuperEllipse
from vddo.plant.plant import Plant
from vddo.sim.trajectory import Trajectory

# the log arrays ClosedLoop.run fills, per controller: the core's own names (_core.LOG_NAMES,
# vddo/core/loop.hpp), which tests/test_core.py checks are the schema's (control/logs.py)
LOG_NAMES: dict[str, tuple[str, ...]] = dict(core.LOG_NAMES) if core is not None else {}
_DUMMY_TERM = (1, 0, -1, [0, 0, 0, 0], [0.0] * 4)
CHUNK = 500  # ticks per call when a progress bar is shown


def _term_spec(term, row: int):
    spec = term.kernel_spec()
    if spec is None:
        return None
    kind, fid, ti, tf = spec
    return (kind, row, -1 if fid is None else fid, (ti + [0] * 4)[:4], (tf + [0.0] * 4)[:4])


def _law(law) -> dict | str:
    o = law.orbit
    if type(o) is Ellipse:
        kind, consts = 0, [o.a, o.b, 0.0]
    elif type(o) is SuperEllipse:
        kind, consts = 1, [o.n, 0.0, 0.0]
    elif type(o) is SpiricSection:
        kind, consts = 2, [o.C1, o.C2, o.C3]
    else:
        return f"the orbit {type(o).__name__}"
    if type(law) is ZDAVDDO:
        code, w, u0 = 0, law.w_F, law.u0
    elif type(law) is VDDOIR:
        code, w, u0 = 1, law.w_u, 0.0
    elif type(law) is VDDO:
        code, w, u0 = 2, 0.0, 0.0
    else:
        return f"the law {type(law).__name__}"
    n = o.norm
    return {
        "orbit": kind,
        "orbit_constants": consts,
        "norm": [n.alpha_theta, n.alpha_omega, n.theta_c, n.omega_c],
        "gain": 0 if law.gain.kind == "omega_squared" else 1,
        "K_omega": law.gain.K_omega,
        "law": code,
        "w": w,
        "u0": u0,
        "cancelled": bool(getattr(law, "cancelled", False)),
    }


def _plant(plant) -> dict | str:
    if type(plant) is not Plant:
        return f"the plant {type(plant).__name__} is not built into the core"
    if type(plant.friction) is not Friction:
        return "the plant's friction is not the built-in model"
    f = plant.friction
    n = plant.model.nv
    return dict(
        plant_model=plant.model,
        limit=np.asarray(plant.limit, float) if plant._clip else np.full(n, np.inf),
        clip=bool(plant._clip),
        viscous=f._bv,
        coulomb=f._bc,
        eps=float(f.eps),
        friction=bool(f.active),
        interaction={
            "external": [(t0, t1, np.asarray(tau, float)) for t0, t1, tau in plant._ext],
            "holds": [
                (h.t_start, h.t_end, [int(i) for i in sel], float(h.omega))
                for h, sel in zip(plant.holds, plant._hold_sel, strict=True)
            ],
        },
    )


def _joint_plan(ctrl, plant) -> tuple[dict | None, str | None]:
    laws = [_law(law) for law in ctrl.laws]
    bad = next((x for x in laws if isinstance(x, str)), None)
    if bad:
        return None, f"{bad} is not built into the core"
    fc = ctrl.fc
    if fc is not None and type(fc) is not Friction:
        return None, "the friction compensation is not the built-in model"
    p = _plant(plant)
    if isinstance(p, str):
        return None, p
    n = plant.model.nv
    joint = {
        "laws": laws,
        "iq": [int(i) for i in ctrl.iq],
        "iv": [int(i) for i in ctrl.iv],
        "free": [int(i) for i in ctrl.free],
        "kp": float(ctrl.kp),
        "kd": float(ctrl.kd),
        "q_hold": np.asarray(ctrl.q_hold, float),
        "fc": bool(fc is not None and fc.active),
        "fc_viscous": fc._bv if fc is not None else np.zeros(n),
        "fc_coulomb": fc._bc if fc is not None else np.zeros(n),
        "fc_eps": float(fc.eps) if fc is not None else 1.0,
    }
    args = dict(
        ctrl_model=ctrl.robot.model,
        terms=[],
        cond_max=1.0,
        coordinate=(1, 0, -1, [0, 0, 0, 0], [0.0] * 4),
        K_x=np.zeros((0, 0)),
        D_x=np.zeros((0, 0)),
        law=laws[0],
        sigma_min=0.0,
        predict_dt=0.0,
        joint=joint,
        **p,
    )
    return args, None


_DUMMY_LAW = {
    "orbit": 0,
    "orbit_constants": [1.0, 1.0, 0.0],
    "norm": [1.0, 1.0, 0.0, 0.0],
    "gain": 0,
    "K_omega": 1.0,
    "law": 1,
    "w": 1.0,
    "u0": 0.0,
    "cancelled": False,
}


def plan(sim) -> tuple[dict | None, str | None]:
    """(the ClosedLoop's arguments, None) where the run qualifies, else (None, why not)."""
    if core is None:
        return None, unavailable
    ctrl, plant = sim.controller, sim.plant
    if type(ctrl) is JointPhaseController and ctrl.laws:
        return _joint_plan(ctrl, plant)
    if type(ctrl) is not TaskController:
        return None, f"the controller {type(ctrl).__name__} is not built into the core"
    if not ctrl.sampled or ctrl.additive:
        return None, "the controller is continuous or has additive torques"
    if type(ctrl.constraint) is not ConstraintPD:
        return None, f"the constraint law {type(ctrl.constraint).__name__} is not built in"
    ns = ctrl.nullspace
    energy = None
    if type(ns) is EnergyLaw:
        energy = _energy(ns)
        if isinstance(energy, str):
            return None, energy
    elif type(ns) is not PhaseNullSpaceLaw:
        return None, f"the null-space law {type(ns).__name__} is not built into the core"
    if ctrl.ts.backend != "compiled":
        return None, "the task state runs on NumPy"
    terms = [
        _term_spec(t, sl.start) for t, sl in zip(ctrl.cmap.terms, ctrl.cmap.slices, strict=True)
    ]
    coord = _term_spec(ns.coord, 0) if energy is None else _DUMMY_TERM
    if any(t is None for t in terms) or coord is None:
        return None, "a constraint term or the phase coordinate is defined in Python"
    law = _law(ns.law) if energy is None else _DUMMY_LAW
    if isinstance(law, str):
        return None, f"{law} is not built into the core"
    p = _plant(plant)
    if isinstance(p, str):
        return None, p
    args = dict(
        ctrl_model=ctrl.robot.model,
        terms=terms,
        cond_max=ctrl.cmap.cond_max,
        coordinate=coord,
        K_x=np.asarray(ctrl.constraint.K_x, float),
        D_x=np.asarray(ctrl.constraint.D_x, float),
        law=law,
        sigma_min=ns.sigma_min if energy is None else 0.0,
        predict_dt=ctrl.predict_dt,
        energy=energy,
        **p,
    )
    return args, None


def _energy(ns) -> dict | str:
    pot = ns.potential
    out = {"d_n": ns.d_n, "H_d": ns.H_d, "coupling": bool(ns.coupling)}
    if type(pot) is JointPotential:
        return {**out, "k_n": pot.k_n, "potential": "joint", "q_d": np.asarray(pot.q_d, float)}
    if type(pot) is TaskCoordinatePotential:
        spec = _term_spec(pot.term, 0)
        if spec is None:
            return "the potential's term is defined in Python"
        return {**out, "k_n": pot.k_n, "potential": "task", "term": spec}
    return f"the potential {type(pot).__name__} is not built into the core"


def run(sim, args: dict, T, Q, V, TAU, meta: dict, observer, observe_every: int, bar):
    """One run on the core into the simulator's arrays (T, Q, V with rows 0 … K, state at row 0
    set; TAU with K rows); the same Trajectory (or DivergenceError) as the Python loop."""
    from vddo.exceptions import DivergenceError

    plant = sim.plant
    n = plant.model.nv
    loop = core.ClosedLoop(
        **args,
        dt=sim.dt,
        substeps=sim.substeps,
        check_every=sim.check_every,
        stop=sim.incomputable == "stop",
        vector_space=sim._integrate is np.add,
        same_model=bool(args["ctrl_model"] == args["plant_model"]),
    )
    start = time.perf_counter()
    K = len(TAU)
    joint = args.get("joint")
    if joint is not None:  # the per-joint controller logs s, ṡ, u, ξ per law: (K, k)
        k_laws = len(joint["laws"])
        arrays = {c: np.full((K, k_laws), np.nan) for c in LOG_NAMES["joint"]}
    else:
        m = args["K_x"].shape[0]
        names = LOG_NAMES["energy" if args.get("energy") else "task"]
        arrays = {c: np.full((K, m) if c in (logs.X, logs.X_DOT) else K, np.nan) for c in names}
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
    while k < K:
        k1 = min(K, k + every)
        done, status, inc, msg = loop.run(k, k1, Q, V, TAU, noise, arrays, checks, tau)
        n_incomp += inc
        k += done
        if k > 0:
            tau = TAU[k - 1].copy()
        if bar is not None:
            bar.update(done)
        if status == 1:
            stopped = float(T[k])
            break
        if status == 2:
            traj = _trajectory(T, Q, V, TAU, arrays, checks, k, meta, n_incomp, start, sim)
            if msg == "non-finite torque":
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
        if status == 3:
            return None  # a snapshot refused the state: the Python path says precisely why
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
