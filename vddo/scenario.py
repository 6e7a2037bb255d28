"""TOML scenario files → robot, controller, simulator; validated before anything runs.

A scenario (see ``examples/`` and README "Scenario format")::

    name = "planar3_joint_spiric"
    [robot]        name = "planar_3dof"  (or urdf = "path.urdf"), locked_joints = {...}
    [[constraint]] type = "joint" | "position" | "angle", with joint / frame, axis, target, ...
    [constraint_controller] K_x, D_x
    [nullspace]    type = "energy" (potential, k_n, d_n, H_d, ...) | "phase" (coordinate)
    [orbit]        type = "circle" | "ellipse" | "superellipse" | "spiric" | "formula", ...
    [law]          type = "zda" | "vddo" | "vddo_ir", K_omega, gain, w_F, u0, w_u
    [[joint_orbit]] joint, [joint_orbit.orbit], [joint_orbit.law]   (per-joint computed torque)
    [controller]   inertia_scale, friction_compensation = {viscous, coulomb}
    [simulation]   dt, substeps, t_final, q0, v0, sampled, predict, saturate, noise_std, seed,
                   incomputable, [simulation.plant], [[simulation.hold]], [[simulation.external]]

Every error is a :class:`ScenarioError` naming the file, the key path and what is allowed.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from vddo.controllers.base import Controller
from vddo.controllers.joint_space import JointPhaseController
from vddo.controllers.task_space import (
    ConstraintPD,
    EnergyLaw,
    JointPotential,
    PhaseNullSpaceLaw,
    TaskController,
    TaskCoordinatePotential,
)
from vddo.controllers.vddo import LAWS, VDDO, VDDOIR, ZDAVDDO, Gain, PhaseLaw
from vddo.exceptions import DivergenceError, ScenarioError, VddoError
from vddo.metrics import Criteria, summarize
from vddo.model import Robot
from vddo.orbits import ORBITS, Normalisation, Orbit, closed_orbit_problem
from vddo.outputs import check_name
from vddo.sim import ExternalTorque, Friction, Hold, Plant, Simulator, Trajectory
from vddo.task.state import ConstraintMap
from vddo.task.terms import ConstraintTerm, FramePlanarAngle, FramePosition, JointOffset

_NUM = (int, float)


class _Table:
    """A TOML table being read: typed getters, and :meth:`done` refuses unknown keys."""

    def __init__(self, data, path: str, file: str):
        self.file, self.path = file, path
        if not isinstance(data, dict):
            self.fail("", f"must be a table, got {type(data).__name__}")
        self.data, self.used = data, set()

    def fail(self, key, msg):
        where = f"{self.path}.{key}" if self.path and key else (self.path or key or "<top>")
        raise ScenarioError(f"{self.file}: [{where}] {msg}")

    def has(self, key):
        return key in self.data

    def get(self, key, kind, default=..., choices=None, check=None, desc=""):
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                self.fail(key, f"is required ({desc or _kind_name(kind)})")
            return default
        val = self.data[key]
        if kind is float:
            ok = isinstance(val, _NUM) and not isinstance(val, bool) and np.isfinite(val)
            val = float(val) if ok else val
        elif kind is int:
            ok = isinstance(val, int) and not isinstance(val, bool)
        elif kind == "vector":
            ok = isinstance(val, list) and all(
                isinstance(x, _NUM) and not isinstance(x, bool) and np.isfinite(x) for x in val
            )
            val = np.array(val, float) if ok else val
        elif kind == "num_or_vector":
            if isinstance(val, _NUM) and not isinstance(val, bool):
                ok, val = bool(np.isfinite(val)), float(val)
            else:
                ok = isinstance(val, list) and all(_finite_num(x) for x in val)
                val = np.array(val, float) if ok else val
        elif kind == "gain":  # a number, diagonal entries, or a square matrix (rows)
            if _finite_num(val):
                ok, val = True, float(val)
            elif isinstance(val, list) and val and all(_finite_num(x) for x in val):
                ok, val = True, np.array(val, float)
            elif (
                isinstance(val, list)
                and val
                and all(isinstance(r, list) and len(r) == len(val) for r in val)
                and all(_finite_num(x) for r in val for x in r)
            ):
                ok, val = True, np.array(val, float)
            else:
                ok = False
        else:
            ok = isinstance(val, kind)
        if not ok:
            self.fail(key, f"must be {desc or _kind_name(kind)}, got {val!r}")
        if choices is not None and val not in choices:
            self.fail(key, f"is {val!r}; choices: {', '.join(map(repr, choices))}")
        if check is not None:
            msg = check(val)
            if msg:
                self.fail(key, f"{msg}, got {val!r}")
        return val

    def table(self, key, default=...):
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                self.fail(key, "is a required table")
            return (
                None
                if default is None
                else _Table(default, f"{self.path}.{key}".strip("."), self.file)
            )
        return _Table(self.data[key], f"{self.path}.{key}".strip("."), self.file)

    def tables(self, key):
        self.used.add(key)
        val = self.data.get(key, [])
        if not isinstance(val, list):
            self.fail(key, "must be an array of tables ([[...]])")
        return [
            _Table(v, f"{self.path}.{key}[{i}]".strip("."), self.file) for i, v in enumerate(val)
        ]

    def done(self):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail(unknown[0], f"unknown key; allowed here: {', '.join(sorted(self.used))}")


def _finite_num(x) -> bool:
    return isinstance(x, _NUM) and not isinstance(x, bool) and bool(np.isfinite(x))


def _kind_name(kind):
    return {
        "gain": "a number, an array of diagonal entries or a square matrix (array of rows)",
        float: "a number",
        int: "an integer",
        str: "a string",
        bool: "true or false",
        "vector": "an array of numbers",
        "num_or_vector": "a number or an array",
    }.get(kind, getattr(kind, "__name__", str(kind)))


def _pos(x):
    return None if x > 0 else "must be > 0"


def _nonneg(x):
    return None if np.all(np.asarray(x) >= 0) else "must be ≥ 0"


@dataclass
class Scenario:
    """A validated scenario, ready to run."""

    name: str
    file: str
    robot: Robot
    controller: Controller
    simulator: Simulator
    q0: np.ndarray
    v0: np.ndarray
    t_final: float
    cmap: ConstraintMap | None = None
    orbits: list[Orbit] = field(default_factory=list)
    orbit_coordinates: list[str] = field(default_factory=list)
    description: str = ""
    raw: dict = field(default_factory=dict)
    text: str = ""
    robot_source: str = ""
    overrides: dict = field(default_factory=dict)

    def run(
        self,
        progress: bool = False,
        t_final: float | None = None,
        observer=None,
        observe_every: int = 1,
        analysis=None,
    ) -> Trajectory:
        """Simulate the scenario (``t_final`` overrides its length).

        Raises:
            DivergenceError: the run diverged; its ``trajectory`` (with this scenario's
                metadata) is the part simulated before.
        """
        try:
            tr = self.simulator.run(
                self.q0,
                self.v0,
                t_final or self.t_final,
                progress=progress,
                observer=observer,
                observe_every=observe_every,
                analysis=analysis,
            )
        except DivergenceError as e:
            if e.trajectory is not None:
                self._tag(e.trajectory)
            raise
        return self._tag(tr)

    def _tag(self, tr: Trajectory) -> Trajectory:
        # the full text and the resolved robot, so the run can be re-rendered from anywhere
        tr.meta.update(
            scenario=self.name,
            file=str(Path(self.file).resolve()),
            scenario_text=self.text,
            overrides=self.overrides,
            robot_source=self.robot_source,
        )
        return tr

    @property
    def H_d(self) -> float | None:
        law = getattr(self.controller, "nullspace", None)
        return law.H_d if isinstance(law, EnergyLaw) else None

    def summarize(self, tr: Trajectory, divergence=None, criteria: Criteria | None = None) -> dict:
        """The run's summary and verdict (:func:`vddo.metrics.summarize`)."""
        return summarize(
            tr,
            self.simulator.plant.robot,
            self.cmap,
            self.orbits,
            self.H_d,
            criteria,
            divergence,
            [(h.t_start, h.t_end) for h in self.simulator.plant.holds],
        )


def default_scenario_path() -> Path:
    return Path(str(resources.files("vddo") / "default_scenario.toml"))


def examples_dir() -> Path:
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file() and (root / "examples").is_dir():  # a checkout
        return root / "examples"
    return Path(str(resources.files("vddo.examples")))


def example_names() -> list[str]:
    return sorted(p.stem for p in examples_dir().glob("*.toml"))


def resolve_path(spec: str | None) -> Path:
    """A scenario path, an example name, or None (the embedded default)."""
    if spec is None:
        return default_scenario_path()
    p = Path(spec)
    if p.is_file():
        return p
    q = examples_dir() / f"{spec}.toml"
    if q.is_file():
        return q
    raise ScenarioError(
        f"scenario {spec!r} is not a file nor an example; examples: {', '.join(example_names())}"
    )


def load(spec: str | Path | None = None, overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario file (path, example name or None for the default)."""
    path = resolve_path(None if spec is None else str(spec))
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (a TOML scenario is UTF-8 text)") from None
    return loads(text, str(path), overrides)


def loads(text: str, file: str = "<scenario>", overrides: dict | None = None) -> Scenario:
    """Validate a scenario given as TOML text; ``file`` names it in errors and anchors its
    relative paths (a ``urdf`` path is relative to the file's folder)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{file}: not valid TOML: {e}") from None
    if overrides:
        raw = _merge(raw, overrides)
    try:
        sc = _build(raw, file)
    except ScenarioError:
        raise
    except VddoError as e:  # a robot/config error raised while building: name the file
        raise ScenarioError(f"{file}: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise ScenarioError(f"{file}: nested too deeply") from None
    sc.text, sc.overrides = text, dict(overrides or {})
    return sc


def _merge(a, b):
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(a[k], v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return out


def _build(raw: dict, file: str) -> Scenario:
    top = _Table(raw, "", file)
    name = top.get("name", str, default=Path(file).stem, check=check_name)
    desc = top.get("description", str, default="")
    rt = top.table("robot")
    robot_spec = None
    if rt.has("urdf") == rt.has("name"):
        rt.fail("", "give exactly one of name (robots/ or example-robot-data) or urdf (a path)")
    if rt.has("urdf"):
        robot_spec = rt.get("urdf", str)
        if not Path(robot_spec).is_absolute():
            robot_spec = str((Path(file).parent / robot_spec).resolve())
    else:
        robot_spec = rt.get("name", str)
    locked = rt.get("locked_joints", dict, default={})
    rt.done()
    robot = Robot.load(robot_spec, locked_joints=locked)

    ct = top.table("controller", default={})
    inertia_scale = ct.get("inertia_scale", float, default=1.0, check=_pos)
    fc_t = ct.table("friction_compensation", default=None)
    fcomp = _friction(fc_t) if fc_t is not None else None
    ct.done()
    ctrl_robot = robot.scaled(inertia_scale) if inertia_scale != 1.0 else robot

    st = top.table("simulation")
    dt = st.get("dt", float, default=0.002, check=_pos)
    substeps = st.get(
        "substeps",
        (int, str),
        default="auto",
        check=lambda x: (
            None
            if x == "auto" or (isinstance(x, int) and not isinstance(x, bool) and x >= 1)
            else "must be an integer ≥ 1 or 'auto'"
        ),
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
    saturate = st.get("saturate", bool, default=True)
    noise = st.get("noise_std", float, default=0.0, check=_nonneg)
    seed = st.get("seed", int, default=0)
    incomputable = st.get("incomputable", str, default="hold", choices=("hold", "stop"))
    pt = st.table("plant", default={})
    plant_scale = pt.get("inertia_scale", float, default=1.0, check=_pos)
    plant_friction = _friction(pt, allow=("inertia_scale",))
    holds = []
    for h in st.tables("hold"):
        t0 = h.get("t_start", float, check=_nonneg)
        t1 = h.get("t_end", float, check=lambda x, t0=t0: None if x > t0 else "must be > t_start")
        joints = h.get("joints", list, default=None)
        if joints is not None:
            for j in joints:
                if not isinstance(j, str) or j not in robot.joint_names:
                    h.fail("joints", f"unknown joint {j!r}; joints: {', '.join(robot.joint_names)}")
        omega = h.get("omega", float, default=100.0, check=_pos)
        h.done()
        holds.append(Hold(t0, t1, joints, omega))
    external = []
    for e in st.tables("external"):
        t0 = e.get("t_start", float, check=_nonneg)
        t1 = e.get("t_end", float, check=lambda x, t0=t0: None if x > t0 else "must be > t_start")
        tau = e.get("tau", "vector")
        if tau.shape != (robot.nv,):
            e.fail("tau", f"has {tau.size} entries; robot needs nv = {robot.nv}")
        e.done()
        external.append(ExternalTorque(t0, t1, tau))
    st.done()
    plant_robot = robot.scaled(plant_scale) if plant_scale != 1.0 else robot

    orbits, coords = [], []
    cmap = None
    if top.has("joint_orbit"):
        if top.has("constraint") or top.has("nullspace"):
            top.fail(
                "joint_orbit",
                "per-joint orbits are computed torque; they do not combine "
                "with [[constraint]]/[nullspace]",
            )
        laws = {}
        for jt in top.tables("joint_orbit"):
            j = jt.get("joint", str, choices=robot.joint_names)
            if j in laws:
                jt.fail("joint", f"joint {j!r} already has a [[joint_orbit]] (one per joint)")
            orbit = _orbit(jt.table("orbit"))
            law = _law(jt.table("law"), orbit)
            jt.done()
            laws[j] = law
            orbits.append(orbit)
            coords.append(f"joint {j}")
        controller: Controller = JointPhaseController(ctrl_robot, laws, fcomp)
    else:
        terms = [_term(t, ctrl_robot) for t in top.tables("constraint")]
        if not terms:
            top.fail(
                "constraint",
                "give [[constraint]] terms (with [nullspace]) or [[joint_orbit]] entries",
            )
        cmap = ConstraintMap(ctrl_robot, terms)
        cc = top.table("constraint_controller")
        K_x = cc.get("K_x", "gain")
        D_x = cc.get("D_x", "gain")
        cc.done()
        constraint = ConstraintPD(cmap.m, K_x, D_x)
        nt = top.table("nullspace")
        kind = nt.get("type", str, choices=("energy", "phase"))
        if kind == "energy":
            pot_kind = nt.get("potential", str, choices=("joint", "task"))
            k_n = nt.get("k_n", float, check=_pos)
            if pot_kind == "joint":
                q_d = nt.get("q_d", "vector", default=None)
                pot = JointPotential(ctrl_robot, k_n, q_d)
            else:
                pot = TaskCoordinatePotential(ctrl_robot, k_n, _term(nt.table("task"), ctrl_robot))
            law_n = EnergyLaw(
                pot,
                nt.get("d_n", float, check=_pos),
                nt.get("H_d", float, check=_pos),
                coupling=nt.get("coupling", bool, default=True),
            )
            if top.has("orbit") or top.has("law"):
                top.fail("orbit", "an energy null-space law has no phase orbit; drop [orbit]/[law]")
        else:
            coord = _term(nt.table("coordinate"), ctrl_robot, target_key=False)
            orbit = _orbit(top.table("orbit"))
            law = _law(top.table("law"), orbit)
            law_n = PhaseNullSpaceLaw(ctrl_robot, coord, law)
            orbits.append(orbit)
            coords.append(coord.name)
        nt.done()
        controller = TaskController(
            ctrl_robot,
            cmap,
            constraint,
            law_n,
            additive=[_fc_term(fcomp, ctrl_robot.nv)] if fcomp is not None else [],
            sampled=sampled,
            predict_dt=0.5 * dt if predict else 0.0,
        )
    if not sampled and isinstance(controller, JointPhaseController):
        st.fail("sampled", "per-joint VDDO-family controllers are sampled by nature")
    top.table("output", default={}).done() if top.has("output") else None
    top.done()
    plant = Plant(plant_robot, plant_friction, saturate=saturate, external=external, holds=holds)
    sim = Simulator(
        plant,
        controller,
        dt=dt,
        substeps=substeps,
        noise_std=noise,
        seed=seed,
        incomputable=incomputable,
    )
    return Scenario(
        name,
        file,
        robot,
        controller,
        sim,
        q0,
        v0,
        t_final,
        cmap,
        orbits,
        coords,
        desc,
        raw,
        robot_source=robot_spec,
    )


def _friction(t: _Table, allow=()) -> Friction:
    for k in allow:
        t.used.add(k)
    fr = Friction(
        t.get("viscous", "num_or_vector", default=0.0, check=_nonneg),
        t.get("coulomb", "num_or_vector", default=0.0, check=_nonneg),
        t.get("eps", float, default=0.01, check=_pos),
    )
    t.done()
    return fr


def _fc_term(fc: Friction, n: int):
    fc.bind(n)
    buf = np.zeros(n)

    def compensation(q, v):
        return -fc.torque(v, buf)

    return compensation


def _term(t: _Table, robot: Robot, target_key: bool = True) -> ConstraintTerm:
    kind = t.get("type", str, choices=("joint", "position", "angle"))
    target = t.get("target", float, default=0.0) if target_key else 0.0
    if kind == "joint":
        term = JointOffset(robot, t.get("joint", str, choices=robot.joint_names), target)
    elif kind == "position":
        frame = t.get("frame", str, default=robot.ee_frame or "")
        axis = t.get("axis", str, choices=("x", "y", "z"))
        term = FramePosition(robot, frame, axis, target)
    else:
        frame = t.get("frame", str, default=robot.ee_frame or "")
        term = FramePlanarAngle(
            robot,
            frame,
            target,
            axis=t.get("axis", str, default="y", choices=("x", "y", "z")),
            zero=t.get("zero", str, default="z", choices=("x", "y", "z", "-x", "-y", "-z")),
            frame_axis=t.get(
                "frame_axis", str, default="z", choices=("x", "y", "z", "-x", "-y", "-z")
            ),
        )
    t.done()
    return term


def _orbit(t: _Table) -> Orbit:
    kind = t.get("type", str, choices=tuple(ORBITS))
    norm = Normalisation(
        t.get("alpha_theta", float, default=1.0, check=_pos),
        t.get("alpha_omega", float, default=0.2, check=_pos),
        t.get("theta_c", float, default=0.0),
        t.get("omega_c", float, default=0.0),
    )
    if kind in ("circle", "ellipse"):
        o = ORBITS[kind](
            t.get("a", float, default=1.0, check=_pos),
            t.get("b", float, default=1.0, check=_pos),
            norm=norm,
        )
    elif kind == "superellipse":
        o = ORBITS[kind](
            t.get("n", float, default=4.0, check=lambda x: None if x > 1 else "must be > 1"),
            norm=norm,
        )
    elif kind == "spiric":
        o = ORBITS[kind](
            t.get("C1", float, default=1.21),
            t.get("C2", float, default=1.0),
            t.get("C3", float, default=1.0),
            norm=norm,
        )
    else:
        try:
            o = ORBITS[kind](
                t.get("formula", str),
                norm=norm,
                extent=t.get("extent", float, default=2.0, check=_pos),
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


def _law(t: _Table, orbit: Orbit) -> PhaseLaw:
    kind = t.get("type", str, choices=tuple(LAWS))
    gain = Gain(
        t.get("K_omega", float, check=_pos, desc="a gain > 0 [1/s]"),
        t.get("gain", str, default="omega_squared", choices=("omega_squared", "constant")),
    )
    if kind == "zda":
        law: PhaseLaw = ZDAVDDO(
            orbit,
            gain,
            t.get("w_F", float, default=0.01, check=_pos),
            t.get("u0", float, default=50.0),
        )
    elif kind == "vddo_ir":
        law = VDDOIR(orbit, gain, t.get("w_u", float, default=0.01, check=_pos))
    else:
        law = VDDO(orbit, gain)
    t.done()
    return law
