"""A parsed scenario → robot, controller, plant, simulator: one small function per table.

Defaults are read from the constructors the tables feed (:func:`~vddo.scenario.table.default_of`),
so each is defined once, where the object is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from vddo.control.base import Controller
from vddo.control.constraint import ConstraintPD
from vddo.control.gains import OMEGA_X_DT, ZETA, inertia_shaped
from vddo.control.joint_space import JointPhaseController
from vddo.control.nullspace import EnergyLaw, NullSpaceLaw, PhaseNullSpaceLaw
from vddo.control.potentials import JointPotential, TaskCoordinatePotential
from vddo.control.task_controller import TaskController
from vddo.dynamics.friction import Friction
from vddo.exceptions import ConfigError, VddoError
from vddo.model import Robot
from vddo.outputs import check_name
from vddo.plant.interaction import ExternalTorque, Hold
from vddo.plant.plant import Plant
from vddo.scenario import coordinates, engine, readers, starts
from vddo.scenario.orbit_effort import orbit_speed
from vddo.scenario.scenario import Scenario
from vddo.scenario.table import Table, check_document, default_of, nonnegative, positive
from vddo.sim.simulator import Simulator
from vddo.task.projection import project
from vddo.task.state import ConstraintMap, TaskState
from vddo.task.terms import JointOffset


def _after(t0):
    return lambda x: None if x > t0 else "must be > t_start"


# 4 × the most "auto" ever picks (MAX_SUBSTEPS = 256): finer steps buy nothing, and cost: 10⁴
# substeps take 10 s per simulated 0.1 s of planar_3dof, 10⁸ would take a day
SUBSTEPS_MAX = 1024
SUBSTEPS = f"an integer in [1, {SUBSTEPS_MAX}] or 'auto'"
SEED_MAX = 2**63 - 1  # NumPy seeds are ≥ 0; int64 keeps the seed a C integer in every record


def _substeps_ok(x):
    ok = x == "auto" or (isinstance(x, int) and not isinstance(x, bool) and x >= 1)
    return None if ok else f"must be {SUBSTEPS}"


@dataclass
class _Sim:
    """[simulation] as read: the simulator's and the plant's settings."""

    dt: float
    substeps: int | str
    t_final: float
    q0: np.ndarray
    v0: np.ndarray
    sampled: bool
    predict: bool | None
    saturate: bool
    noise_std: float
    seed: int
    incomputable: str
    plant_scale: float
    plant_friction: Friction
    holds: list
    external: list
    q0_given: bool = True
    v0_given: bool = True
    gains: dict | None = None
    notes: list = field(default_factory=list)
    effort: object = None
    engine: object = None


def build(raw: dict, file: str) -> Scenario:
    """Validate ``raw`` (a parsed TOML document) and build the scenario it describes."""
    check_document(raw, file)  # here, not in the loader: a sweep builds its points directly
    top = Table(raw, "", file)
    name = top.get("name", str, default=Path(file).stem, check=check_name)
    desc = top.get("description", str, default="")
    robot, robot_spec = readers.robot(top.table("robot"), file)
    ctrl_robot, fcomp = _controller(top.table("controller", default={}), robot)
    st = top.table("simulation")
    s = _simulation(st, robot)
    s.notes += robot.notes
    orbits, coords, cmap = [], [], None
    if top.has("joint_orbit"):
        if top.has("constraint") or top.has("nullspace"):
            top.fail(
                "joint_orbit",
                "per-joint orbits are computed torque; they do not combine "
                "with [[constraint]]/[nullspace]",
            )
        if not s.sampled:
            st.fail("sampled", "per-joint VDDO-family controllers are sampled by nature")
        controller: Controller = _joint_orbits(top, ctrl_robot, fcomp, orbits, coords, s.notes)
        if not s.q0_given and not s.v0_given:  # no start given: on each orbit, at rest
            for iq, law in zip(controller.iq, controller.laws, strict=True):
                s.q0[iq] = starts.orbit_start(law.orbit)
            s.notes.append(
                f"q0 = the home posture with each orbit's joint at its point at rest: "
                f"{np.round(s.q0, 4)} (give [simulation] q0 to start elsewhere)"
            )
    else:
        controller, cmap = _task_controller(top, ctrl_robot, fcomp, s, orbits, coords)
    if top.has("output"):
        top.table("output").done()
    top.done()
    plant_robot = robot.scaled(s.plant_scale) if s.plant_scale != 1.0 else robot
    plant, Sim = engine.plant(s.engine, plant_robot, s)  # [simulation] engine's plant
    sim = Sim(
        plant,
        controller,
        dt=s.dt,
        substeps=s.substeps,
        noise_std=s.noise_std,
        seed=s.seed,
        incomputable=s.incomputable,
    )
    return Scenario(
        name,
        file,
        robot,
        controller,
        sim,
        s.q0,
        s.v0,
        s.t_final,
        cmap,
        orbits,
        coords,
        desc,
        raw,
        robot_source=robot_spec,
        gains=s.gains or {"mode": "per-joint computed torque"},
        notes=s.notes,
        orbit_effort=s.effort,
    )


def _controller(ct: Table, robot: Robot) -> tuple[Robot, Friction | None]:
    """[controller]: the controller's model (inertia scale) and its friction compensation."""
    inertia_scale = ct.get("inertia_scale", float, default=1.0, check=positive)
    fc_t = ct.table("friction_compensation", default=None)
    fcomp = readers.friction(fc_t, robot.nv) if fc_t is not None else None
    ct.done()
    return (robot.scaled(inertia_scale) if inertia_scale != 1.0 else robot), fcomp


def _simulation(st: Table, robot: Robot) -> _Sim:
    dt = st.get("dt", float, default=default_of(Simulator, "dt"), check=positive)
    substeps = st.get(
        "substeps",
        (int, str),
        default=default_of(Simulator, "substeps"),
        check=_substeps_ok,
        desc=SUBSTEPS,
        bounds=(1, SUBSTEPS_MAX),
    )
    t_final = st.get("t_final", float, check=positive, desc="the run length [s]")
    q0_given = st.has("q0")
    q0 = st.get("q0", "vector", default=robot.q_default.copy())
    v0 = st.get("v0", "vector", default=np.zeros(robot.nv))
    if q0.shape == (robot.nv,) and robot.nq != robot.nv:
        # one angle per joint: continuous joints' (cos, sin) pairs formed here
        q0 = pin.integrate(robot.model, pin.neutral(robot.model), q0)
    if q0.shape != (robot.nq,):
        st.fail(
            "q0", f"has {q0.size} entries; robot {robot.name!r} needs {readers.q_layout(robot)}"
        )
    if v0.shape != (robot.nv,):
        st.fail("v0", f"has {v0.size} entries; robot {robot.name!r} needs nv = {robot.nv}")
    sampled = st.get("sampled", bool, default=True)
    predict = st.get("predict", bool, default=None)  # None: on for sampled energy laws
    if predict and not sampled:
        st.fail("predict", "applies to sampled controllers only (sampled = false here)")
    saturate = st.get("saturate", bool, default=default_of(Plant, "saturate"))
    noise = st.get(
        "noise_std", float, default=default_of(Simulator, "noise_std"), check=nonnegative
    )
    seed = st.get("seed", int, default=default_of(Simulator, "seed"), bounds=(0, SEED_MAX))
    incomputable = st.get(
        "incomputable", str, default=default_of(Simulator, "incomputable"), choices=("hold", "stop")
    )
    pt = st.table("plant", default={})
    plant_scale = pt.get("inertia_scale", float, default=1.0, check=positive)
    plant_friction = readers.friction(pt, robot.nv, allow=("inertia_scale",))
    holds = [_hold(h, robot) for h in st.tables("hold")]
    external = [_external(e, robot) for e in st.tables("external")]
    eng = engine.read(st, robot, notes := [])
    st.done()
    s = _Sim(
        dt,
        substeps,
        t_final,
        q0,
        v0,
        sampled,
        predict,
        saturate,
        noise,
        seed,
        incomputable,
        plant_scale,
        plant_friction,
        holds,
        external,
    )
    s.q0_given, s.engine = q0_given, eng
    s.notes += notes
    s.v0_given = st.has("v0")
    return s


def _hold(h: Table, robot: Robot) -> Hold:
    t0 = h.get("t_start", float, check=nonnegative)
    t1 = h.get("t_end", float, check=_after(t0))
    joints = h.get(
        "joints", list, default=default_of(Hold, "joints"), desc="an array of joint names"
    )
    for j in joints or ():
        if not isinstance(j, str) or j not in robot.joint_names:
            h.fail("joints", f"unknown joint {j!r}; joints: {', '.join(robot.joint_names)}")
    omega = h.get("omega", float, default=default_of(Hold, "omega"), check=positive)
    h.done()
    return Hold(t0, t1, joints, omega)


def _external(e: Table, robot: Robot) -> ExternalTorque:
    t0 = e.get("t_start", float, check=nonnegative)
    t1 = e.get("t_end", float, check=_after(t0))
    tau = e.get("tau", "vector", size=robot.nv, per=f"one per joint: nv = {robot.nv}")
    e.done()
    return ExternalTorque(t0, t1, tau)


def _joint_orbits(
    top: Table, robot: Robot, fcomp, orbits: list, coords: list, notes: list
) -> Controller:
    laws = {}
    for jt in top.tables("joint_orbit"):
        j = jt.get("joint", str, choices=robot.joint_names)
        if j in laws:
            jt.fail("joint", f"joint {j!r} already has a [[joint_orbit]] (one per joint)")
        orbit = readers.orbit(
            jt.table("orbit"), readers.joint_value(robot, j), notes, readers.limits(robot, j)
        )
        laws[j] = readers.law(jt.table("law"), orbit)
        jt.done()
        orbits.append(orbit)
        coords.append(f"joint {j}")
    return JointPhaseController(robot, laws, fcomp)


def _task_controller(top: Table, robot: Robot, fcomp, s: _Sim, orbits: list, coords: list):
    terms = [x for t in top.tables("constraint") for x in readers.terms(t, robot, s.notes)]
    if coordinates.given(top):  # k phase coordinates, [[nullspace.coordinates]]
        cmap, law_n, q_star = coordinates.phase_coordinates(top, robot, terms, s, orbits, coords)
        return _composed(top, robot, fcomp, s, cmap, law_n, q_star)
    if not terms:
        top.fail(
            "constraint", "give [[constraint]] terms (with [nullspace]) or [[joint_orbit]] entries"
        )
    cmap = ConstraintMap(robot, terms)
    st = top.table("simulation")
    try:  # the home posture: q_default projected on the submanifold
        q_home = project(cmap, robot.q_default)
    except VddoError as e:
        if not s.q0_given:
            top.fail(
                "constraint",
                "the home posture q_default cannot be projected on the submanifold the "
                f"constraints define{starts.worst_row(cmap, robot.q_default)} (a target out "
                f"of reach?): {' '.join(str(e).split())}; check the targets, or give "
                "[simulation] q0 near the submanifold",
            )
        q_home = None
    if not s.q0_given:  # the start: at home
        s.q0 = q_home.copy()
        s.notes.append(f"q0 = q_default projected on the submanifold: {np.round(s.q0, 4)}")
    try:
        q_star = project(cmap, s.q0)
    except VddoError as e:
        st.fail("q0", str(e))
    nt = top.table("nullspace")
    kind = nt.get("type", str, choices=("energy", "phase"))
    if kind == "energy":
        q_d = q_home if q_home is not None else q_star
        law_n: NullSpaceLaw = _energy(nt, robot, q_d, cmap, s.notes)
        if top.has("orbit") or top.has("law"):
            top.fail("orbit", "an energy null-space law has no phase orbit; drop [orbit]/[law]")
        if not s.q0_given and not s.v0_given:
            s.v0 = starts.on_energy_level(law_n, cmap, s.q0, s.notes)
        if s.predict is None and s.sampled:
            s.predict = True
            s.notes.append(
                "energy law: predict = true by default (the law at the mid-interval state: the "
                "zero-order hold's steady bias on H, 2.6e-3 H_d on the planar arm, drops to 3e-5)"
            )
    else:
        coord = readers.term(nt.table("coordinate"), robot, target_key=False)
        home = starts.value(coord, robot, q_home) if q_home is not None else None
        joint = isinstance(coord, JointOffset) and not coord.continuous
        lim = readers.q_limits(robot, coord.iq) if joint else None
        ot = top.table("orbit")
        orbit = readers.orbit(ot, home, s.notes, lim)
        if not s.q0_given and not s.v0_given:  # no start given: on the orbit, at rest
            try:
                s.q0 = project(cmap, s.q0, extra=(coord, starts.orbit_start(orbit)))
                q_star = s.q0
                s.notes.append(
                    "q0 = the home posture moved to the orbit's point at rest, "
                    f"{coord.name.removesuffix(' - 0')} = {starts.orbit_start(orbit):.4g} "
                    "(give [simulation] q0 to start elsewhere)"
                )
            except VddoError:  # unreachable there: the home posture (the pre-run check says)
                pass
        s.effort = orbit_speed(cmap, coord, orbit, s.q0, ot.has("alpha_omega"), s.notes)
        law_n = PhaseNullSpaceLaw(robot, coord, readers.law(top.table("law"), orbit))
        orbits.append(orbit)
        coords.append(coord.name)
    nt.done()
    return _composed(top, robot, fcomp, s, cmap, law_n, q_star)


def _composed(top: Table, robot: Robot, fcomp, s: _Sim, cmap, law_n, q_star):
    # the gains where the run starts (the phase law's default start moved it onto the orbit):
    # Λ_x there, not at the home posture (1 rad away on the Kinova, Λ_x 18× apart)
    constraint, s.gains = _constraint_gains(
        top.table("constraint_controller", default={}), cmap, q_star, s
    )
    controller = TaskController(
        robot,
        cmap,
        constraint,
        law_n,
        additive=[readers.fc_term(fcomp, robot.nv)] if fcomp is not None else [],
        sampled=s.sampled,
        predict_dt=0.5 * s.dt if s.predict else 0.0,
    )
    return controller, cmap


def _constraint_gains(cc: Table, cmap: ConstraintMap, q_star: np.ndarray, s: _Sim):
    """[constraint_controller]: explicit K_x, D_x, or (omitted, or only omega_x/zeta) the
    inertia-shaped K_x = ω_x²Λ_x(q*), D_x = 2ζω_xΛ_x(q*) at the projected start q*."""
    if cc.has("K_x") or cc.has("D_x"):
        if cc.has("omega_x") or cc.has("zeta"):
            cc.fail("omega_x", "give K_x and D_x, or omega_x/zeta for automatic gains, not both")
        per = f"a number, {cmap.m} diagonal entries or {cmap.m}×{cmap.m}: m = {cmap.m} rows"
        K_x = cc.get("K_x", "gain", size=cmap.m, per=per)
        D_x = cc.get("D_x", "gain", size=cmap.m, per=per)
        try:
            law = ConstraintPD(cmap.m, K_x, D_x)
        except ConfigError as e:  # not symmetric positive definite: spd() names the gain
            cc.fail("D_x" if str(e).startswith("D_x") else "K_x", str(e).split(" ", 1)[1])
        cc.done()
        return law, {"mode": "explicit"}
    omega = cc.get("omega_x", float, default=OMEGA_X_DT / s.dt, check=positive)
    zeta = cc.get("zeta", float, default=ZETA, check=positive)
    cc.done()
    L = TaskState(cmap).update(q_star, np.zeros(cmap.robot.nv)).Lambda_x
    K_x, D_x = inertia_shaped(L, omega, zeta)
    gains = {
        "mode": "auto",
        "omega_x": omega,
        "zeta": zeta,
        "omega_x_dt": omega * s.dt,
        "Lambda_x_diag": np.diag(L).tolist(),
    }
    s.notes.append(
        f"gains: K_x = ω²Λ_x(q*), D_x = 2ζωΛ_x(q*) with ω_x = {omega:.3g} rad/s "
        f"(ω_x·ΔT = {omega * s.dt:.3g}), ζ = {zeta:g}"
    )
    return ConstraintPD(cmap.m, K_x, D_x), gains


def _energy(nt: Table, robot: Robot, q_star, cmap: ConstraintMap, notes) -> EnergyLaw:
    """[nullspace] type = "energy": k_n directly, or ``period = T`` [s], from which
    k_n = Λ_n(q*)(2π/T)² / σ² (σ = 1 for the joint potential, σ = ∂x_task/∂q·Zᵀ for a task
    one), so the linearised null-space motion has period T; d_n defaults to Λ_n/(H_d T), which
    takes |H − H_d| down by about e⁻¹ per period (Ḣ = −d_n H̃ ν², ∮ν² ≈ H_d T/Λ_n)."""
    pot_kind = nt.get("potential", str, choices=("joint", "task"))
    if nt.has("k_n") == nt.has("period"):
        nt.fail("k_n", "give exactly one of k_n or period")
    H_d = nt.get("H_d", float, check=positive)
    ts = TaskState(cmap).update(q_star, np.zeros(robot.nv))
    task = readers.term(nt.table("task"), robot) if pot_kind == "task" else None
    sigma = 1.0
    if task is not None:
        x, J, Jd = np.zeros(1), np.zeros((1, robot.nv)), np.zeros((1, robot.nv))
        task.fill(ts.rs, x, J, Jd)
        sigma = float(J[0] @ ts.Z)
        if abs(sigma) < 1e-9 and nt.has("period"):
            nt.fail("period", "the task coordinate does not move along the submanifold at q*")
    if nt.has("period"):
        T = nt.get("period", float, check=positive)
        k_n = ts.Lambda_n * (2 * np.pi / T) ** 2 / sigma**2
        notes.append(
            f"energy law: k_n = {k_n:.4g} from period = {T:g} s (Λ_n(q*) = {ts.Lambda_n:.4g})"
        )
    else:
        k_n = nt.get("k_n", float, check=positive)
        T = 2 * np.pi * np.sqrt(ts.Lambda_n / (k_n * sigma**2)) if sigma else None
    if pot_kind == "joint":
        # the home posture, on the submanifold (Garofalo et al., Remark 3: x(q_d) = 0); not
        # the start, so that the potential's centre does not move with q0
        q_d = nt.get("q_d", "vector", default=q_star, size=robot.nq, per=f"nq = {robot.nq}")
        pot = JointPotential(robot, k_n, q_d)
    else:
        pot = TaskCoordinatePotential(robot, k_n, task)
    if nt.has("d_n") or T is None:
        d_n = nt.get("d_n", float, check=positive)
    else:
        d_n = ts.Lambda_n / (H_d * T)
        notes.append(f"energy law: d_n = Λ_n/(H_d T) = {d_n:.4g}")
    return EnergyLaw(
        pot,
        d_n,
        H_d,
        coupling=nt.get("coupling", bool, default=default_of(EnergyLaw, "coupling")),
    )
