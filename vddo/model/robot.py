"""Robot: a Pinocchio model and data, and the dynamic terms at one state (q, v).

A :class:`Robot` is loaded from a URDF path, a description in ``robots/`` or an
example-robot-data name, optionally with joints locked (``pin.buildReducedModel``). Its
:meth:`Robot.update` fills a :class:`RobotState` snapshot — M, C, g, h, frame placements and
Jacobians (and J̇) — with the fewest Pinocchio calls, into buffers allocated once.

Conventions are Pinocchio's: ``q`` ∈ R^nq, ``v`` ∈ R^nv, n means nv; positions advance with
``pin.integrate``."""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.random import Generator

from vddo.exceptions import ConfigError, RobotError, choices
from vddo.model import postures
from vddo.model.parsing import check_inertias
from vddo.model.resources import (
    RobotSource,
    _build_model,
    _lock,
    _lock_reference,
    _read_description,
    _urdf_models,
    erd_names,
    mimic_joints,
    reduce_model,
    robots_dir,
    unknown_robot,
    urdf_dir,
    urdf_geometry,
)
from vddo.model.state import RobotState


class Robot:
    """A Pinocchio model with its data, joint/frame name lookups and a state snapshot.

    Attributes:
        model: ``pin.Model`` (reduced when joints are locked).
        name: robot name.
        ee_frame: name of the end-effector frame (``None`` if not declared).
        q_default: default configuration ∈ R^nq. Where :meth:`load` chooses it (the neutral
            pose, or the SRDF posture) each limited 1-DOF joint lies at least 1 % of its range
            inside its limits (turned by whole turns, or else moved inside the nearer bound), a
            note naming the joints moved; a q_default the caller or description gives is kept.
        massless_joints: joints :meth:`load` locked at q_default because they move no mass
            there (M would be singular): their diagonal entry of M ≤ 1e-12 × the largest, or,
            while M stays singular, the joint with the largest part of a combination that moves
            no mass (iCub's neck roll and yaw about its point-mass head).
        notes: what loading chose for the user, one sentence each (run and inspect print them).
    """

    def __init__(
        self,
        model: pin.Model,
        name: str,
        ee_frame: str | None = None,
        q_default: Sequence[float] | np.ndarray | None = None,
        source: RobotSource | None = None,
    ) -> None:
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
        self.geometry_warnings: list[str] = []  # meshes visual_model could not find
        self.notes: list[str] = []  # what loading chose for the user (printed by the CLI)
        self.massless_joints: list[str] = []  # locked by load: they move only massless bodies

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        spec: str | Path,
        locked_joints: dict[str, float] | None = None,
        fixed_base: bool = False,
        base_pose: Sequence[float] | None = None,
        ee_frame: str | None = None,
        q_default: Sequence[float] | np.ndarray | None = None,
        package_dirs: Sequence[str | Path] = (),
        mimic: bool = False,
    ) -> Robot:
        """Load a robot from a URDF path, a ``robots/`` name or an example-robot-data name.

        Args:
            spec: path to a ``.urdf`` file, or a name (``planar_3dof``, ``panda``, ``talos``...).
            locked_joints: joint name -> value [rad or m] to lock; added to the description's.
            fixed_base: weld a floating base (a free-flyer root joint) at ``base_pose``; on a
                robot whose root is already fixed, a note (and ``base_pose`` an error).
            base_pose: (x, y, z, qx, qy, qz, qw) of the welded base [m, unit quaternion];
                default the identity.
            ee_frame: the end-effector frame (overrides the description's).
            q_default: the default configuration: nq entries of the final model, or of the
                model before the massless joints are locked (their home values then).
            package_dirs: folders to look for ``package://`` meshes in (besides
                ROS_PACKAGE_PATH and the URDF's own ancestors); meshes matter only to meshcat.
            mimic: build URDF ``<mimic>`` joints as Pinocchio mimic joints (their followers
                then have no DOF of their own); without it the followers are independent
                joints and :attr:`notes` says so.

        Raises:
            RobotError: missing/malformed URDF, unknown name or joint, or a floating base
                without ``fixed_base`` (the controllers assume every joint is actuated)."""
        spec_s = str(spec)
        given_ee, given_q = ee_frame, q_default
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
            raise unknown_robot(spec_s)
        source.locked = locked
        source.package_dirs = [str(p) for p in package_dirs]
        source.mimic = bool(mimic)
        full, q_ref = _build_model(source)
        chosen = q_default is None  # vddo picks the posture: it must lie inside the limits
        posture = "neutral pose" if q_ref is None else "the robot's reference posture (SRDF)"
        if q_default is None and q_ref is not None:
            q_default = q_ref
        floating = full.njoints > 1 and full.joints[1].shortname() == "JointModelFreeFlyer"
        if floating and full.nv == 6:
            raise RobotError(
                f"robot {name!r} has no joint besides its free-flyer base (a flying or "
                "floating body): vddo controls the joints of a robot, and this one has none "
                "to control; choose a robot with joints (`vddo list`)",
                name=name,
            )
        if floating and not fixed_base:
            raise RobotError(
                f"robot {name!r} has a floating base (a free-flyer root joint): vddo's "
                "controllers assume every joint is actuated; weld the root with "
                "`[robot] fixed_base = true` in a scenario (`--fixed-base` for `vddo inspect`), "
                "at `base_pose` (x, y, z, qx, qy, qz, qw; default identity), and study a limb "
                "(underactuated orbit control is out of scope)",
                name=name,
            )
        notes = []
        if floating:
            full, q_default = postures._weld_base(full, base_pose, q_default)
            source.base_pose = list(postures._pose(base_pose))
        elif fixed_base and base_pose is not None:
            raise RobotError(
                f"robot {name!r}: base_pose places a floating base, and this robot's root is "
                "already fixed by its URDF (no free-flyer joint to weld): drop base_pose",
                name=name,
            )
        elif fixed_base:  # what was asked holds already: a first try need not know the root
            notes.append(
                f"robot {name!r}: fixed_base = true (`--fixed-base`): its root is already fixed "
                "(no free-flyer joint), nothing to weld"
            )
        model = _lock(full, locked) if locked else full
        postures._some_dof(model, name, locked)
        if q_default is not None and locked and len(q_default) == full.nq != model.nq:
            keep = np.ones(full.nq, bool)
            for j in locked:
                jid = full.getJointId(j)
                keep[full.idx_qs[jid] : full.idx_qs[jid] + full.nqs[jid]] = False
            q_default = np.asarray(q_default, float)[keep]
        if q_default is not None and len(q_default) != model.nq:
            raise RobotError(
                f"robot {name!r}: q_default has {len(q_default)} entries, the model has nq = "
                f"{model.nq}"
            )
        if given_ee is not None:
            ee_frame = given_ee
        before = model.nq
        if given_q is not None and len(given_q) == before:  # home of the massless joints
            q_default, chosen = np.asarray(given_q, float), False
        q_default = pin.neutral(model) if q_default is None else np.asarray(q_default, float)
        check_inertias(model, name)
        model, q_default, moved, home, tied = postures.settle(model, name, q_default, chosen)
        if given_q is not None and len(given_q) != before:  # given for the final model
            q_default = np.asarray(given_q, float)
            if len(q_default) != model.nq:
                raise RobotError(
                    f"robot {name!r}: q_default has {len(q_default)} entries, the model has "
                    f"nq = {model.nq}"
                )
            moved = [m for m in moved if m[0] in {**home, **tied}]  # the rest as given
        if moved:
            notes.append(postures.moved_note(name, posture, moved))
        source.locked = {**locked, **home, **tied}
        if home:
            notes.append(postures.massless_note(name, home))
        if tied:
            notes.append(postures.tied_note(name, tied))
        robot = cls(model, name, ee_frame, q_default, source)
        robot.massless_joints = list(home) + list(tied)
        robot.notes += notes
        for said in source.parser_said:  # it loaded, without what the parser could not read
            robot.notes.append(f"robot {name!r}: the URDF parser said: {said}")
        followers = mimic_joints(source.path) if source.kind == "urdf" else []
        if followers and not mimic:
            robot.notes.append(
                f"robot {name!r}: mimic joints {', '.join(followers)} are loaded as independent "
                "joints (set [robot] mimic = true for Pinocchio's mimic joints)"
            )
        return robot

    def tip_frames(self) -> list[str]:
        """Body and operational frames on the joints without a child joint, the deepest chain
        first and the outermost frame of each first: the likely end effectors."""
        m = self.model
        parents = set(m.parents[1:])
        leaves = [j for j in range(1, m.njoints) if j not in parents]

        def depth(j: int) -> int:
            d = 0
            while j:
                j, d = m.parents[j], d + 1
            return d

        leaves.sort(key=depth, reverse=True)
        kinds = (pin.FrameType.OP_FRAME, pin.FrameType.BODY)
        out = []
        for j in leaves:
            names = [f.name for f in m.frames if f.parentJoint == j and f.type in kinds]
            out += [n for n in reversed(names) if n not in out]
        return out

    @property
    def floating_base(self) -> bool:
        return self.model.njoints > 1 and self.model.joints[1].shortname() == "JointModelFreeFlyer"

    def scaled(self, inertia_scale: float) -> Robot:
        """A copy with link masses and inertias scaled by ``inertia_scale`` (plant mismatch)."""
        if not inertia_scale > 0:
            raise ConfigError(f"inertia_scale must be > 0, got {inertia_scale!r}")
        model = self.model.copy()
        for i in range(1, model.njoints):
            Y = model.inertias[i]
            model.inertias[i] = pin.Inertia(
                Y.mass * inertia_scale, Y.lever.copy(), Y.inertia * inertia_scale
            )
        copy = Robot(model, self.name, self.ee_frame, self.q_default, self.source)
        copy.notes, copy.massless_joints = list(self.notes), list(self.massless_joints)
        return copy

    # ------------------------------------------------------------------ lookups
    @cached_property
    def joint_names(self) -> list[str]:
        """Names of the joints with at least one degree of freedom, in model order."""
        return [self.model.names[j] for j in range(1, self.model.njoints) if self.model.nvs[j] > 0]

    def joint_id(self, name: str) -> int:
        if name in self.massless_joints:
            raise RobotError(
                f"robot {self.name!r}: joint {name!r} is locked at q_default, as it moves no "
                f"mass there (see the notes); joints: {choices(self.joint_names)}",
                name=name,
                choices=self.joint_names,
            )
        if not self.model.existJointName(name) or name == "universe":
            raise RobotError(
                f"robot {self.name!r} has no joint {name!r}; joints: {choices(self.joint_names)}",
                name=name,
                choices=self.joint_names,
            )
        return self.model.getJointId(name)

    def joint_v_index(self, name: str) -> int:
        """Index of a 1-DOF joint's velocity in v."""
        j = self.joint_id(name)
        if self.model.nvs[j] != 1:
            raise RobotError(f"joint {name!r} has {self.model.nvs[j]} DOF; a 1-DOF joint is needed")
        return self.model.idx_vs[j]

    def joint_of_v(self, i: int) -> str:
        """The joint velocity index ``i`` belongs to (``str(i)`` if none)."""
        return _joint_at(self.model.idx_vs, self.model.nvs, self.model.names, i)

    def joint_of_q(self, i: int) -> str:
        """The joint configuration index ``i`` belongs to (``str(i)`` if none)."""
        return _joint_at(self.model.idx_qs, self.model.nqs, self.model.names, i)

    def joint_q_index(self, name: str) -> int:
        return self.model.idx_qs[self.joint_id(name)]

    @cached_property
    def frame_names(self) -> list[str]:
        return [f.name for f in self.model.frames]

    def frame_id(self, name: str) -> int:
        """Index of the frame called ``name``. Where several frames share it (a URDF may name a
        joint and a link alike: ANYmal C's ``LF_HAA`` is a JOINT and a BODY frame) the BODY
        frame is taken — the link, whose placement is what a URDF's author names — and among
        several BODY frames, or with none, the first in model order; :meth:`frame_choices`
        lists them all."""
        ids = [i for i, f in enumerate(self.model.frames) if f.name == name]
        if not ids:
            raise RobotError(
                f"robot {self.name!r} has no frame {name!r}; frames: {choices(self.frame_names)}",
                name=name,
                choices=self.frame_names,
            )
        bodies = [i for i in ids if self.model.frames[i].type == pin.FrameType.BODY]
        return (bodies or ids)[0]

    def frame_choices(self, name: str) -> list[tuple[int, str]]:
        """(index, type) of every frame called ``name``, in model order."""
        return [(i, f.type.name) for i, f in enumerate(self.model.frames) if f.name == name]

    @cached_property
    def effort_limit(self) -> np.ndarray:
        """Effort limits [N·m]; entries ≤ 0 in the URDF mean 'no limit' and become +inf."""
        lim = np.array(self.model.effortLimit, float)
        return np.where(lim > 0, lim, np.inf)

    def check_q(self, q: Sequence[float] | np.ndarray, what: str = "q") -> np.ndarray:
        q = np.asarray(q, float).reshape(-1)
        if q.shape != (self.nq,):
            raise ConfigError(
                f"{what} has {q.size} entries; robot {self.name!r} needs nq = {self.nq}"
                f" (joints: {', '.join(self.joint_names)})"
            )
        if not np.all(np.isfinite(q)):
            raise ConfigError(f"{what} is not finite: {q}")
        return q

    def check_v(self, v: Sequence[float] | np.ndarray, what: str = "v") -> np.ndarray:
        v = np.asarray(v, float).reshape(-1)
        if v.shape != (self.nv,):
            raise ConfigError(
                f"{what} has {v.size} entries; robot {self.name!r} needs nv = {self.nv}"
            )
        if not np.all(np.isfinite(v)):
            raise ConfigError(f"{what} is not finite: {v}")
        return v

    def random_state(self, rng: Generator, v_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """A random (q, v): q uniform in [-π, π] per revolute DOF (continuous: on the circle)."""
        dq = rng.uniform(-np.pi, np.pi, self.nv)
        q = pin.integrate(self.model, pin.neutral(self.model), dq)
        return q, v_scale * rng.standard_normal(self.nv)

    def update(self, q: np.ndarray, v: np.ndarray, with_dJ: bool = True) -> RobotState:
        """Fill and return the snapshot at (q, v). See :class:`RobotState`."""
        return self.state.update(q, v, with_dJ)

    def check_meshes(self, light: bool = False) -> list[str]:
        """Load and check every mesh the recording or the live view will draw (see
        :meth:`visual_model`), before a run rather than after it: the warnings, one per mesh
        drawn as a box (missing, outside the URDF's package and the package folders, or no
        mesh). The geometry is kept for the recording."""
        self.visual_model(light)
        return list(self.geometry_warnings)

    def visual_model(self, light: bool = False) -> pin.GeometryModel:
        """The visual geometry, built once on demand (meshcat only). ``light`` takes the
        collision geometry instead where the robot has one (the Panda's: 0.2 MB of STL instead
        of 12 MB of textured DAE). Every URDF mesh is resolved inside its package and loaded
        first (:func:`vddo.model.resources.urdf_geometry`); one that cannot be is a box, and a
        line in :attr:`geometry_warnings`."""
        built = self.__dict__.setdefault("_geometry", {})  # light -> (geometry, warnings)
        if light in built:
            geom, warns = built[light]
            self.geometry_warnings = list(warns)
            return geom
        src = self.source
        if src is None:
            raise RobotError(f"robot {self.name!r} has no source to build visuals from")
        if src.kind == "urdf":
            full = _urdf_models(src.path)[0]
            geom = None
            if light:  # the visual meshes are loaded only where there is no collision geometry
                coll, cw = urdf_geometry(
                    src.path, full, pin.GeometryType.COLLISION, src.package_dirs
                )
                geom, warns = (coll, cw) if coll.ngeoms else (None, [])
            if geom is None:
                geom, warns = urdf_geometry(
                    src.path, full, pin.GeometryType.VISUAL, src.package_dirs
                )
            self.geometry_warnings = warns
        else:
            import example_robot_data as erd

            w = erd.load(src.path)
            full = w.model
            geom = w.collision_model if light and w.collision_model.ngeoms else w.visual_model
        if src.base_pose is not None:  # the welded root, as in load
            q = pin.neutral(full)
            q[:7] = src.base_pose
            full, geom = reduce_model(full, [1], q, geom)
        if src.locked:
            ids = [full.getJointId(n) for n in src.locked]
            _, geom = reduce_model(full, ids, _lock_reference(full, src.locked), geom)
        built[light] = (geom, list(self.geometry_warnings))
        return geom

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, ee_frame={self.ee_frame!r})"


def _joint_at(idx: Sequence[int], n: Sequence[int], names: Sequence[str], i: int) -> str:
    return next((names[j] for j in range(1, len(idx)) if idx[j] <= i < idx[j] + n[j]), str(i))
