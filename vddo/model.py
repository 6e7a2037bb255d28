"""Robot: a Pinocchio model and data, and the dynamic terms at one state (q, v).

A :class:`Robot` is loaded from a URDF path, a description in ``robots/`` or an
example-robot-data name, optionally with joints locked (``pin.buildReducedModel``). Its
:meth:`Robot.update` fills a :class:`RobotState` snapshot — M, C, g, h, frame placements and
Jacobians (and J̇) — with the fewest Pinocchio calls, into buffers allocated once.

Conventions are Pinocchio's: ``q`` ∈ R^nq, ``v`` ∈ R^nv, n means nv; positions advance with
``pin.integrate``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError, RobotError, choices

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _data_dir(name: str) -> Path:
    """Folder of shipped data (``robots`` or ``urdf``), in a checkout or in the wheel."""
    root = Path(__file__).resolve().parent.parent
    if (root / "pyproject.toml").is_file() and (root / name).is_dir():  # a source checkout
        return root / name
    return Path(str(resources.files(f"vddo.{name}")))


def robots_dir() -> Path:
    return _data_dir("robots")


def urdf_dir() -> Path:
    return _data_dir("urdf")


def robot_names() -> list[str]:
    """Names of the robot descriptions shipped in ``robots/``."""
    return sorted(p.stem for p in robots_dir().glob("*.toml"))


def erd_names() -> list[str]:
    """Robot names example-robot-data can load."""
    import example_robot_data as erd

    return sorted(erd.ROBOTS)


@dataclass
class RobotSource:
    """Where a model came from, so the visual geometry can be rebuilt for meshcat."""

    kind: str  # "urdf" | "erd"
    path: str  # URDF path or example-robot-data name
    locked: dict[str, float] = field(default_factory=dict)


class Robot:
    """A Pinocchio model with its data, joint/frame name lookups and a state snapshot.

    Attributes:
        model: ``pin.Model`` (reduced when joints are locked).
        name: robot name.
        ee_frame: name of the end-effector frame (``None`` if not declared).
        q_default: default configuration ∈ R^nq.
    """

    def __init__(
        self,
        model: pin.Model,
        name: str,
        ee_frame: str | None = None,
        q_default: np.ndarray | None = None,
        source: RobotSource | None = None,
    ):
        self.model = model
        self.name = name
        self.source = source
        self.nq, self.nv = model.nq, model.nv
        self.ee_frame = ee_frame
        if ee_frame is not None:
            self.frame_id(ee_frame)
        q_default = pin.neutral(model) if q_default is None else np.asarray(q_default, float)
        self.q_default = self.check_q(q_default, "q_default")
        self.state = RobotState(self)

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, spec: str | Path, locked_joints: dict[str, float] | None = None) -> Robot:
        """Load a robot from a URDF path, a ``robots/`` name or an example-robot-data name.

        Args:
            spec: path to a ``.urdf`` file, or a name (``planar_3dof``, ``panda``, ...).
            locked_joints: joint name -> value [rad or m] to lock; added to the description's.

        Raises:
            RobotError: missing/malformed URDF, unknown name or unknown joint.
        """
        spec_s = str(spec)
        ee_frame, q_default, locked = None, None, dict(locked_joints or {})
        if spec_s.endswith(".urdf") or Path(spec_s).is_file():
            source = RobotSource("urdf", str(Path(spec_s).resolve()))
            name = Path(spec_s).stem
        elif (robots_dir() / f"{spec_s}.toml").is_file():
            desc = _read_description(robots_dir() / f"{spec_s}.toml")
            name = spec_s
            ee_frame = desc.get("ee_frame")
            q_default = desc.get("q_default")
            locked = {**desc.get("locked_joints", {}), **locked}
            if "urdf" in desc:
                path = Path(desc["urdf"])
                path = path if path.is_absolute() else urdf_dir() / path
                source = RobotSource("urdf", str(path))
            else:
                source = RobotSource("erd", desc["example_robot_data"])
        elif spec_s in erd_names():
            source = RobotSource("erd", spec_s)
            name = spec_s
        else:
            raise RobotError(
                f"unknown robot {spec_s!r}: not a URDF file, not in robots/ "
                f"({choices(robot_names())}) and not an example-robot-data name "
                f"({choices(erd_names(), 12)})"
            )
        source.locked = locked
        full = _build_model(source)
        model = _lock(full, locked) if locked else full
        if q_default is not None and locked and len(q_default) == full.nq != model.nq:
            keep = np.ones(full.nq, bool)
            for j in locked:
                keep[full.idx_qs[full.getJointId(j)]] = False
            q_default = np.asarray(q_default, float)[keep]
        if q_default is not None and len(q_default) != model.nq:
            raise RobotError(
                f"robot {name!r}: q_default has {len(q_default)} entries, the model has nq = "
                f"{model.nq}"
            )
        return cls(model, name, ee_frame, q_default, source)

    def scaled(self, inertia_scale: float) -> Robot:
        """A copy whose link masses and inertias are scaled by ``inertia_scale`` (plant mismatch)."""
        if not inertia_scale > 0:
            raise ConfigError(f"inertia_scale must be > 0, got {inertia_scale!r}")
        model = self.model.copy()
        for i in range(1, model.njoints):
            Y = model.inertias[i]
            model.inertias[i] = pin.Inertia(
                Y.mass * inertia_scale, Y.lever.copy(), Y.inertia * inertia_scale
            )
        return Robot(model, self.name, self.ee_frame, self.q_default, self.source)

    # ------------------------------------------------------------------ lookups
    @cached_property
    def joint_names(self) -> list[str]:
        """Names of the joints with at least one degree of freedom, in model order."""
        return [self.model.names[j] for j in range(1, self.model.njoints) if self.model.nvs[j] > 0]

    def joint_id(self, name: str) -> int:
        if not self.model.existJointName(name) or name == "universe":
            raise RobotError(
                f"robot {self.name!r} has no joint {name!r}; joints: {choices(self.joint_names)}"
            )
        return self.model.getJointId(name)

    def joint_v_index(self, name: str) -> int:
        """Index of a 1-DOF joint's velocity in v."""
        j = self.joint_id(name)
        if self.model.nvs[j] != 1:
            raise RobotError(f"joint {name!r} has {self.model.nvs[j]} DOF; a 1-DOF joint is needed")
        return self.model.idx_vs[j]

    def joint_q_index(self, name: str) -> int:
        return self.model.idx_qs[self.joint_id(name)]

    @cached_property
    def frame_names(self) -> list[str]:
        return [f.name for f in self.model.frames]

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise RobotError(
                f"robot {self.name!r} has no frame {name!r}; frames: {choices(self.frame_names)}"
            )
        ids = [i for i, f in enumerate(self.model.frames) if f.name == name]
        if len(ids) > 1:
            kinds = ", ".join(f"#{i} {self.model.frames[i].type.name}" for i in ids)
            raise RobotError(
                f"robot {self.name!r} has {len(ids)} frames named {name!r} ({kinds}); a "
                "constraint needs a name that is unique (rename one in the URDF)"
            )
        return ids[0]

    @cached_property
    def effort_limit(self) -> np.ndarray:
        """Effort limits [N·m]; entries ≤ 0 in the URDF mean 'no limit' and become +inf."""
        lim = np.array(self.model.effortLimit, float)
        return np.where(lim > 0, lim, np.inf)

    def check_q(self, q, what: str = "q") -> np.ndarray:
        q = np.asarray(q, float).reshape(-1)
        if q.shape != (self.nq,):
            raise ConfigError(
                f"{what} has {q.size} entries; robot {self.name!r} needs nq = {self.nq}"
                f" (joints: {', '.join(self.joint_names)})"
            )
        if not np.all(np.isfinite(q)):
            raise ConfigError(f"{what} is not finite: {q}")
        return q

    def check_v(self, v, what: str = "v") -> np.ndarray:
        v = np.asarray(v, float).reshape(-1)
        if v.shape != (self.nv,):
            raise ConfigError(
                f"{what} has {v.size} entries; robot {self.name!r} needs nv = {self.nv}"
            )
        if not np.all(np.isfinite(v)):
            raise ConfigError(f"{what} is not finite: {v}")
        return v

    def random_state(self, rng: np.random.Generator, v_scale: float = 1.0):
        """A random (q, v): q uniform in [-π, π] per revolute DOF (continuous joints on the circle)."""
        dq = rng.uniform(-np.pi, np.pi, self.nv)
        q = pin.integrate(self.model, pin.neutral(self.model), dq)
        return q, v_scale * rng.standard_normal(self.nv)

    def update(self, q: np.ndarray, v: np.ndarray, with_dJ: bool = True) -> RobotState:
        """Fill and return the snapshot at (q, v). See :class:`RobotState`."""
        return self.state.update(q, v, with_dJ)

    def visual_model(self, light: bool = False) -> pin.GeometryModel:
        """The visual geometry, built on demand (meshcat only). ``light`` takes the collision
        geometry instead where the robot has one (the Panda's: 0.2 MB of STL instead of 12 MB of
        textured DAE)."""
        src = self.source
        if src is None:
            raise RobotError(f"robot {self.name!r} has no source to build visuals from")
        if src.kind == "urdf":
            full, geom = _urdf_models(src.path, visual=True)
            if light:
                coll = _urdf_models(src.path, geometry=pin.GeometryType.COLLISION)[1]
                geom = coll if coll.ngeoms else geom
        else:
            import example_robot_data as erd

            w = erd.load(src.path)
            full = w.model
            geom = w.collision_model if light and w.collision_model.ngeoms else w.visual_model
        if src.locked:
            ids = [full.getJointId(n) for n in src.locked]
            _, geom = pin.buildReducedModel(full, geom, ids, _lock_reference(full, src.locked))
        return geom

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, ee_frame={self.ee_frame!r})"


class RobotState:
    """Dynamic terms at one state (q, v), valid until the next :meth:`update`.

    After ``update(q, v)``:
        M ∈ R^{n×n} symmetric mass matrix [kg·m²] (``pin.crba``),
        C ∈ R^{n×n} Coriolis matrix (``pin.computeCoriolisMatrix``; Ṁ − 2C skew),
        g ∈ R^n gravity torque [N·m], h = C v + g ∈ R^n [N·m] (formed on first access),
        frame placements ``data.oMf``, joint Jacobians and (``with_dJ``) their time variation.

    M, C and g may be live views of ``data.M``, ``data.C``, ``data.g`` (where eigenpy provides
    them; checked once at construction): ``data`` belongs to this snapshot, and a Pinocchio
    algorithm run on it by other code would change them too.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        m = robot.model
        self.model = m
        self.data = m.createData()
        n = m.nv
        self.q = np.zeros(m.nq)
        self.v = np.zeros(n)
        self.M = np.zeros((n, n))
        self.C = np.zeros((n, n))
        self.g = np.zeros(n)
        self._h = np.zeros(n)
        self._h_current = False
        self._has_dJ = False
        self._J: dict = {}
        self._Jd: dict = {}
        # crba fills only the upper triangle in Pinocchio < 4; find out once
        M0 = pin.crba(m, self.data, pin.neutral(m))
        self._upper_only = n > 1 and not np.any(np.tril(M0, -1)) and np.any(np.triu(M0, 1))
        # Where eigenpy hands out data.M, data.C, data.g as live views of Pinocchio's storage,
        # M, C, g are those views (no copy per update); otherwise copies.
        self._views = not self._upper_only and _live_views(m, self.data)
        if self._views:
            self.M, self.C, self.g = self.data.M, self.data.C, self.data.g

    def update(self, q: np.ndarray, v: np.ndarray, with_dJ: bool = True) -> RobotState:
        m, d = self.model, self.data
        np.copyto(self.q, q)
        np.copyto(self.v, v)
        # One kinematic pass gives oMi, joint velocities, J and (optionally) dJ; crba, C and g
        # reuse nothing of each other in Pinocchio's API, so these are the minimal four calls.
        if with_dJ:
            pin.computeJointJacobiansTimeVariation(m, d, self.q, self.v)
        else:
            pin.computeJointJacobians(m, d, self.q)
        pin.updateFramePlacements(m, d)
        pin.crba(m, d, self.q)
        pin.computeCoriolisMatrix(m, d, self.q, self.v)
        pin.computeGeneralizedGravity(m, d, self.q)
        if not self._views:
            if self._upper_only:
                np.copyto(self.M, np.triu(d.M))
                self.M += np.triu(d.M, 1).T
            else:
                np.copyto(self.M, d.M)
            np.copyto(self.C, d.C)
            np.copyto(self.g, d.g)
        self._h_current = False
        self._has_dJ = with_dJ
        self._J.clear()
        self._Jd.clear()
        return self

    @property
    def h(self) -> np.ndarray:
        """h = C v + g ∈ R^n [N·m] (Pinocchio's nonlinear effects), read-only use."""
        if not self._h_current:
            np.matmul(self.C, self.v, out=self._h)
            self._h += self.g
            self._h_current = True
        return self._h

    def frame_position(self, frame_id: int) -> np.ndarray:
        """World position of a frame [m] ∈ R^3 (a view into Pinocchio data)."""
        return self.data.oMf[frame_id].translation

    def frame_rotation(self, frame_id: int) -> np.ndarray:
        return self.data.oMf[frame_id].rotation

    def frame_jacobian(self, frame_id: int, ref=LWA) -> np.ndarray:
        """Frame Jacobian ∈ R^{6×n} (linear rows first) in ``ref`` (default LOCAL_WORLD_ALIGNED).
        Computed once per update and frame (constraint terms on one frame share it); read-only."""
        key = (frame_id, ref)
        J = self._J.get(key)
        if J is None:
            J = self._J[key] = pin.getFrameJacobian(self.model, self.data, frame_id, ref)
        return J

    def frame_jacobian_dot(self, frame_id: int, ref=LWA) -> np.ndarray:
        """dJ/dt ∈ R^{6×n}; J̇v is the classical frame acceleration at zero q̈ (LWA). Cached
        like :meth:`frame_jacobian`."""
        if not self._has_dJ:
            raise RobotError("frame_jacobian_dot needs update(..., with_dJ=True)")
        key = (frame_id, ref)
        Jd = self._Jd.get(key)
        if Jd is None:
            Jd = self._Jd[key] = pin.getFrameJacobianTimeVariation(
                self.model, self.data, frame_id, ref
            )
        return Jd


# ---------------------------------------------------------------------- helpers
def _live_views(model: pin.Model, data: pin.Data) -> bool:
    """Whether data.M, data.C and data.g are views that later Pinocchio calls update."""
    if model.nv == 0:
        return False
    M, C, g = data.M, data.C, data.g
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = np.ones(model.nv)
    M_ref = pin.crba(model, data, q).copy()
    C_ref = pin.computeCoriolisMatrix(model, data, q, v).copy()
    g_ref = pin.computeGeneralizedGravity(model, data, q).copy()
    return bool(
        np.shares_memory(M, data.M)
        and np.array_equal(M, M_ref)
        and np.array_equal(C, C_ref)
        and np.array_equal(g, g_ref)
    )


def _read_description(path: Path) -> dict:
    try:
        desc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise RobotError(f"{path}: malformed robot description: {e}") from None
    allowed = {
        "description",
        "urdf",
        "example_robot_data",
        "ee_frame",
        "q_default",
        "locked_joints",
    }
    unknown = set(desc) - allowed
    if unknown:
        raise RobotError(f"{path}: unknown keys {sorted(unknown)}; allowed: {sorted(allowed)}")
    if ("urdf" in desc) == ("example_robot_data" in desc):
        raise RobotError(f"{path}: give exactly one of 'urdf' or 'example_robot_data'")
    return desc


def _urdf_models(path: str, visual: bool = False, geometry=None):
    p = Path(path)
    if not p.is_file():
        raise RobotError(f"URDF file {path!r} does not exist")
    try:
        if visual or geometry is not None:
            kind = pin.GeometryType.VISUAL if geometry is None else geometry
            return pin.buildModelsFromUrdf(str(p), str(p.parent), geometry_types=kind)
        return pin.buildModelFromUrdf(str(p)), None
    except Exception as e:  # Pinocchio raises ValueError/RuntimeError with its parser's text
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotError(f"URDF file {path!r} is malformed: {first}") from None


def _build_model(source: RobotSource) -> pin.Model:
    if source.kind == "urdf":
        return _urdf_models(source.path)[0]
    import example_robot_data as erd

    return erd.load(source.path).model


def _lock_reference(full: pin.Model, locked: dict[str, float]) -> np.ndarray:
    q_ref = pin.neutral(full)
    for name, value in locked.items():
        j = full.getJointId(name)
        if full.nqs[j] != 1:
            raise RobotError(f"only 1-DOF joints can be locked at a value; {name!r} has nq > 1")
        q_ref[full.idx_qs[j]] = float(value)
    return q_ref


def _lock(full: pin.Model, locked: dict[str, float]) -> pin.Model:
    names = [full.names[j] for j in range(1, full.njoints)]
    for n in locked:
        if n not in names:
            raise RobotError(f"cannot lock unknown joint {n!r}; joints: {choices(names)}")
    ids = [full.getJointId(n) for n in locked]
    return pin.buildReducedModel(full, ids, _lock_reference(full, locked))
