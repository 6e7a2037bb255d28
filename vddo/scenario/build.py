"""A parsed scenario → robot, controller, plant, simulator: one small function per table.

Defaults are read from the constructors the tables feed (:func:`~vddo.scenario.table.default_of`),
so each is defined once, where the object is.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vddo.control.base import Controller
from vddo.control.constraint import ConstraintPD
from vddo.control.joint_space import JointPhaseController
from vddo.control.nullspace import EnergyLaw, NullSpaceLaw, PhaseNullSpaceLaw
from vddo.control.potentials import JointPotential, TaskCoordinatePotential
from vddo.control.task_controller import TaskController
from vddo.dynamics.friction import Friction
from vddo.exceptions import ScenarioError, VddoError
from vddo.model import Robot
from vddo.outputs import check_name
from vddo.phase.laws import LAWS, VDDO, VDDOIR, ZDAVDDO, Gain, PhaseLaw
from vddo.phase.orbits import (
    ORBITS,
    Ellipse,
    FormulaOrbit,
    Normalisation,
    Orbit,
    SpiricSection,
    SuperEllipse,
    closed_orbit_problem,
)
from vddo.plant.interaction import ExternalTorque, Hold
from vddo.plant.plant import Plant
from vddo.scenario.scenario import Scenario
from vddo.scenario.table import Table, default_of
from vddo.sim.simulator import Simulator
from vddo.task.state import ConstraintMap
from vddo.task.terms import ConstraintTerm, FramePlanarAngle, FramePosition, JointOffset


def _pos(x):
    return None if x > 0 else "must be > 0"


def _nonneg(x):
    return None if np.all(np.asarray(x) >= 0) else "must be ≥ 0"


def _after(t0):
    return lambda x: None if x > t0 else "must be > t_start"


def _substeps_ok(x):
    ok = x == "auto" or (isinstance(x, int) and not isinstance(x, bool) and x >= 1)
    return None if ok else "must be an integer ≥ 1 or 'auto'"


AXES = ("x", "y", "z")
SIGNED_AXES = ("x", "y", "z", "-x", "-y", "-z")


@dataclass
class _Sim:
    """[simulation] as read: the simulator's and the plant's settings."""

    dt: float
    substeps: int | str
    t_final: float
    q0: np.ndarray
    v0: np.ndarray
    sampled: bool
    predict: bool
    saturate: bool
    noise_std: float
    seed: int
    incomputable: str
    plant_scale: float
    plant_friction: Friction
    holds: list
    external: list


def build(raw: dict, file: str) -> Scenario:
    """Validate ``raw`` (a parsed TOML document) and build the scenario it describes."""
    top = Table(raw, "", file)
    name = top.get("name", str, default=Path(file).stem, check=check_name)
    desc = top.get("description", str, default="")
    robot, robot_spec = _robot(top.table("robot"), file)
    ctrl_robot, fcomp = _controller(top.table("controller", default={}), robot)
    st = top.table("simulation")
    s = _simulation(st, robot)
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
        controller: Controller = _joint_orbits(top, ctrl_robot, fcomp, orbits, coords)
    else:
        controller, cmap = _task_controller(top, ctrl_robot, fcomp, s, orbits, coords)
    if top.has("output"):
        top.table("output").done()
    top.done()
    plant_robot = robot.scaled(s.plant_scale) if s.plant_scale != 1.0 else robot
    plant = Plant(
        plant_robot, s.plant_friction, saturate=s.saturate, external=s.external, holds=s.holds
    )
    sim = Simulator(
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
    )


def _robot(rt: Table, file: str) -> tuple[Robot, str]:
    if rt.has("urdf") == rt.has("name"):
        rt.fail("", "give exactly one of name (robots/ or example-robot-data) or urdf (a path)")
    if rt.has("urdf"):
        spec = rt.get("urdf", str)
        if not Path(spec).is_absolute():
            spec = str((Path(file).parent / spec).resolve())
    else:
        spec = rt.get("name", str)
    locked = rt.get("locked_joints", dict, default={})
    rt.done()
    return Robot.load(spec, locked_joints=locked), spec


def _controller(ct: Table, robot: Robot) -> tuple[Robot, Friction | None]:
    """[controller]: the controller's model (inertia scale) and its friction compensation."""
    inertia_scale = ct.get("inertia_scale", float, default=1.0, check=_pos)
    fc_t = ct.table("friction_compensation", default=None)
    fcomp = _friction(fc_t) if fc_t is not None else None
    ct.done()
    return (robot.scaled(inertia_scale) if inertia_scale != 1.0 else robot), fcomp


def _simulation(st: Table, robot: Robot) -> _Sim:
    dt = st.get("dt", float, default=default_of(Simulator, "dt"), check=_pos)
    substeps = st.get(
        "substeps",
        (int, str),
        default=default_of(Simulator, "substeps"),
        check=_substeps_ok,
        desc="an integer ≥ 1 or 'auto'",
    )
    t_final = st.get("t_final", float, check=_pos, desc="the run length [s]")
    q0 = st.get("q0", "vector", default=robot.q_default.copy())
    v0 = st.get("v0", "vector", default=np.zeros(robot.nv))
    if q0.shape != (robot.nq,):
        st.fail(
            "q0",
            f"has {q0.size} entries; robot {robot.name!r} needs nq = {robot.nq} "
            f"({', '.join(robot.joint_names)})",
        )
    if v0.shape != (robot.nv,):
        st.fail("v0", f"has {v0.size} entries; robot {robot.name!r} needs nv = {robot.nv}")
    sampled = st.get("sampled", bool, default=True)
    predict = st.get("predict", bool, default=False)
    if predict and not sampled:
        st.fail("predict", "applies to sampled controllers only (sampled = false here)")
    saturate = st.get("saturate", bool, default=default_of(Plant, "saturate"))
    noise = st.get("noise_std", float, default=default_of(Simulator, "noise_std"), check=_nonneg)
    seed = st.get("seed", int, default=default_of(Simulator, "seed"))
    incomputable = st.get(
        "incomputable", str, default=default_of(Simulator, "incomputable"), choices=("hold", "stop")
    )
    pt = st.table("plant", default={})
    plant_scale = pt.get("inertia_scale", float, default=1.0, check=_pos)
    plant_friction = _friction(pt, allow=("inertia_scale",))
    holds = [_hold(h, robot) for h in st.tables("hold")]
    external = [_external(e, robot) for e in st.tables("external")]
    st.done()
    return _Sim(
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


def _hold(h: Table, robot: Robot) -> Hold:
    t0 = h.get("t_start", float, check=_nonneg)
    t1 = h.get("t_end", float, check=_after(t0))
    joints = h.get("joints", list, default=default_of(Hold, "joints"))
    for j in joints or ():
        if not isinstance(j, str) or j not in robot.joint_names:
            h.fail("joints", f"unknown joint {j!r}; joints: {', '.join(robot.joint_names)}")
    omega = h.get("omega", float, default=default_of(Hold, "omega"), check=_pos)
    h.done()
    return Hold(t0, t1, joints, omega)


def _external(e: Table, robot: Robot) -> ExternalTorque:
    t0 = e.get("t_start", float, check=_nonneg)
    t1 = e.get("t_end", float, check=_after(t0))
    tau = e.get("tau", "vector")
    if tau.shape != (robot.nv,):
        e.fail("tau", f"has {tau.size} entries; robot needs nv = {robot.nv}")
    e.done()
    return ExternalTorque(t0, t1, tau)


def _joint_orbits(top: Table, robot: Robot, fcomp, orbits: list, coords: list) -> Controller:
    laws = {}
    for jt in top.tables("joint_orbit"):
        j = jt.get("joint", str, choices=robot.joint_names)
        if j in laws:
            jt.fail("joint", f"joint {j!r} already has a [[joint_orbit]] (one per joint)")
        orbit = _orbit(jt.table("orbit"))
        laws[j] = _law(jt.table("law"), orbit)
        jt.done()
        orbits.append(orbit)
        coords.append(f"joint {j}")
    return JointPhaseController(robot, laws, fcomp)


def _task_controller(top: Table, robot: Robot, fcomp, s: _Sim, orbits: list, coords: list):
    terms = [_term(t, robot) for t in top.tables("constraint")]
    if not terms:
        top.fail(
            "constraint", "give [[constraint]] terms (with [nullspace]) or [[joint_orbit]] entries"
        )
    cmap = ConstraintMap(robot, terms)
    cc = top.table("constraint_controller")
    constraint = ConstraintPD(cmap.m, cc.get("K_x", "gain"), cc.get("D_x", "gain"))
    cc.done()
    nt = top.table("nullspace")
    kind = nt.get("type", str, choices=("energy", "phase"))
    if kind == "energy":
        law_n: NullSpaceLaw = _energy(nt, robot)
        if top.has("orbit") or top.has("law"):
            top.fail("orbit", "an energy null-space law has no phase orbit; drop [orbit]/[law]")
    else:
        coord = _term(nt.table("coordinate"), robot, target_key=False)
        orbit = _orbit(top.table("orbit"))
        law_n = PhaseNullSpaceLaw(robot, coord, _law(top.table("law"), orbit))
        orbits.append(orbit)
        coords.append(coord.name)
    nt.done()
    controller = TaskController(
        robot,
        cmap,
        constraint,
        law_n,
        additive=[_fc_term(fcomp, robot.nv)] if fcomp is not None else [],
        sampled=s.sampled,
        predict_dt=0.5 * s.dt if s.predict else 0.0,
    )
    return controller, cmap


def _energy(nt: Table, robot: Robot) -> EnergyLaw:
    pot_kind = nt.get("potential", str, choices=("joint", "task"))
    k_n = nt.get("k_n", float, check=_pos)
    if pot_kind == "joint":
        q_d = nt.get("q_d", "vector", default=default_of(JointPotential, "q_d"))
        pot = JointPotential(robot, k_n, q_d)
    else:
        pot = TaskCoordinatePotential(robot, k_n, _term(nt.table("task"), robot))
    return EnergyLaw(
        pot,
        nt.get("d_n", float, check=_pos),
        nt.get("H_d", float, check=_pos),
        coupling=nt.get("coupling", bool, default=default_of(EnergyLaw, "coupling")),
    )


def _friction(t: Table, allow=()) -> Friction:
    for k in allow:
        t.used.add(k)
    fr = Friction(
        t.get("viscous", "num_or_vector", default=default_of(Friction, "viscous"), check=_nonneg),
        t.get("coulomb", "num_or_vector", default=default_of(Friction, "coulomb"), check=_nonneg),
        t.get("eps", float, default=default_of(Friction, "eps"), check=_pos),
    )
    t.done()
    return fr


def _fc_term(fc: Friction, n: int):
    fc.bind(n)
    buf = np.zeros(n)

    def compensation(q, v):
        return -fc.torque(v, buf)

    return compensation


def _term(t: Table, robot: Robot, target_key: bool = True) -> ConstraintTerm:
    kind = t.get("type", str, choices=("joint", "position", "angle"))
    target = t.get("target", float, default=0.0) if target_key else 0.0
    if kind == "joint":
        term = JointOffset(robot, t.get("joint", str, choices=robot.joint_names), target)
    elif kind == "position":
        frame = t.get("frame", str, default=robot.ee_frame or "")
        term = FramePosition(robot, frame, t.get("axis", str, choices=AXES), target)
    else:
        frame = t.get("frame", str, default=robot.ee_frame or "")
        d = FramePlanarAngle
        term = FramePlanarAngle(
            robot,
            frame,
            target,
            axis=t.get("axis", str, default=default_of(d, "axis"), choices=AXES),
            zero=t.get("zero", str, default=default_of(d, "zero"), choices=SIGNED_AXES),
            frame_axis=t.get(
                "frame_axis", str, default=default_of(d, "frame_axis"), choices=SIGNED_AXES
            ),
        )
    t.done()
    return term


def _orbit(t: Table) -> Orbit:
    kind = t.get("type", str, choices=tuple(ORBITS))
    N = Normalisation
    norm = N(
        t.get("alpha_theta", float, default=default_of(N, "alpha_theta"), check=_pos),
        t.get("alpha_omega", float, default=default_of(N, "alpha_omega"), check=_pos),
        t.get("theta_c", float, default=default_of(N, "theta_c")),
        t.get("omega_c", float, default=default_of(N, "omega_c")),
    )
    if kind in ("circle", "ellipse"):
        o = Ellipse(
            t.get("a", float, default=default_of(Ellipse, "a"), check=_pos),
            t.get("b", float, default=default_of(Ellipse, "b"), check=_pos),
            norm=norm,
        )
    elif kind == "superellipse":
        n = t.get(
            "n",
            float,
            default=default_of(SuperEllipse, "n"),
            check=lambda x: None if x > 1 else "must be > 1",
        )
        o = SuperEllipse(n, norm=norm)
    elif kind == "spiric":
        S = SpiricSection
        o = S(
            t.get("C1", float, default=default_of(S, "C1")),
            t.get("C2", float, default=default_of(S, "C2")),
            t.get("C3", float, default=default_of(S, "C3")),
            norm=norm,
        )
    else:
        try:
            o = FormulaOrbit(
                t.get("formula", str),
                norm=norm,
                extent=t.get(
                    "extent", float, default=default_of(FormulaOrbit, "extent"), check=_pos
                ),
            )
        except ScenarioError:
            raise
        except VddoError as e:
            t.fail("formula", str(e))
    t.done()
    problem = closed_orbit_problem(o)
    if problem:
        t.fail("", f"{problem} (a {kind} orbit must be a bounded closed curve around its centre)")
    return o


def _law(t: Table, orbit: Orbit) -> PhaseLaw:
    kind = t.get("type", str, choices=tuple(LAWS))
    gain = Gain(
        t.get("K_omega", float, check=_pos, desc="a gain > 0 [1/s]"),
        t.get("gain", str, default=default_of(Gain, "kind"), choices=("omega_squared", "constant")),
    )
    if kind == "zda":
        law: PhaseLaw = ZDAVDDO(
            orbit,
            gain,
            t.get("w_F", float, default=default_of(ZDAVDDO, "w_F"), check=_pos),
            t.get("u0", float, default=default_of(ZDAVDDO, "u0")),
        )
    elif kind == "vddo_ir":
        law = VDDOIR(
            orbit, gain, t.get("w_u", float, default=default_of(VDDOIR, "w_u"), check=_pos)
        )
    else:
        law = VDDO(orbit, gain)
    t.done()
    return law
