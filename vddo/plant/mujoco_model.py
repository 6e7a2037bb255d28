"""MuJoCo's model of a vddo robot: the same URDF through MuJoCo's own URDF compiler, with what
vddo did to Pinocchio's model done to it, obstacles added, and the joints mapped by name.

What the URDF becomes before MuJoCo compiles it (text edits, :func:`mujoco_urdf`):

- joints vddo locked (``locked_joints``, the massless joints it locked) become fixed joints whose
  origin carries the locked motion (revolute: a rotation about the axis by the value; prismatic:
  a translation along it), as ``pin.buildReducedModel`` does;
- ``<mimic>`` tags are dropped (vddo's followers are independent joints; Pinocchio's mimic
  joints, ``mimic = true``, are refused);
- mesh file names are resolved as vddo resolves them (``package://``, the package folders) to
  absolute paths; collision meshes MuJoCo cannot read (COLLADA) or vddo cannot find are dropped,
  and a link with no collision geometry collides with its visual geometry's primitives;
- the URDF's own ``<mujoco><compiler .../></mujoco>`` extension is kept; vddo adds
  ``strippath="false"``, ``discardvisual="true"`` and, where the URDF does not say,
  ``inertiafromgeom="false"`` (a link without ``<inertial>`` is massless, as in Pinocchio).

Then, on the spec: gravity is the Pinocchio model's, position-limit constraints are off
(vddo's plant does not enforce limits; the metrics judge excursions), a welded floating base sits
at ``base_pose``, and the robot's geoms collide with the obstacles only (``contype`` 1,
``conaffinity`` 0; obstacles 0 and 1: no self-collision, as in the Pinocchio plant). After the
compile, URDF ``<dynamics>`` damping and friction are replaced by the scenario's ``damping`` and
``frictionloss`` (zero by default), the armature is the Pinocchio model's rotor inertia plus the
scenario's ``armature``, and masses are scaled as the plant's.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.model.resources import resolve_mesh

MESH_FORMATS = (".stl", ".obj", ".msh")  # what MuJoCo's mesh loader reads (not COLLADA)
CONTACT_SOLIMP = (1e-4, 0.95, 0.01, 0.5, 2.0)
"""MuJoCo's contact impedance on every geom: from 1e-4 at first touch to 0.95 at 1 cm
penetration, so the contact force grows from zero with the penetration and vddo's fixed-step
RK4 resolves the touch (MuJoCo's default, 0.9 at first touch, is a force step within a tick
that step doubling reports as unresolved: 0.12 relative on planar3_table_blocks)."""
CONTACT_SOLREF = (0.02, 1.0)
"""MuJoCo's contact time constant [s] and damping ratio (its defaults), 20 ticks at 1 ms."""


@dataclass
class Obstacle:
    """A static obstacle in the MuJoCo world: ``kind`` "box" (``size`` = full extents [x, y, z]
    m, centred at ``position`` [m], turned by the unit ``quaternion`` (x, y, z, w)) or "plane"
    (through ``position``, facing ``normal``; the half-space behind it is solid)."""

    kind: str
    position: Sequence[float]
    size: Sequence[float] | None = None
    quaternion: Sequence[float] = (0.0, 0.0, 0.0, 1.0)
    normal: Sequence[float] = (0.0, 0.0, 1.0)


@dataclass
class MujocoOptions:
    """MuJoCo's own modelling of the joints, each a number or one entry per joint (nv):
    rotor ``armature`` [kg·m²] added to M's diagonal (beyond the model's own rotor inertia),
    viscous ``damping`` [N·m·s/rad] and dry ``frictionloss`` [N·m] (a constraint in MuJoCo's
    solver); and the ``obstacles``."""

    armature: float | Sequence[float] = 0.0
    damping: float | Sequence[float] = 0.0
    frictionloss: float | Sequence[float] = 0.0
    obstacles: Sequence[Obstacle] = ()

    def per_joint(self, n: int) -> dict[str, np.ndarray]:
        """armature, damping, frictionloss as arrays of n entries (≥ 0 checked)."""
        out = {}
        for key in ("armature", "damping", "frictionloss"):
            x = np.asarray(getattr(self, key), float)
            if x.shape not in ((), (n,)):
                raise ConfigError(f"MuJoCo {key} has {x.size} entries; needs 1 or nv = {n}")
            x = np.broadcast_to(x, (n,)).copy()
            if not (np.isfinite(x).all() and (x >= 0).all()):
                raise ConfigError(f"MuJoCo {key} must be finite and ≥ 0, got {x}")
            out[key] = x
        return out

    @property
    def own_modelling(self) -> bool:
        """The scenario asks for MuJoCo's own joint modelling (a model mismatch it accepts)."""
        keys = ("armature", "damping", "frictionloss")
        return any(bool(np.any(np.asarray(getattr(self, k), float) != 0)) for k in keys)


def urdf_file(robot: Robot) -> Path:
    """The URDF the robot was built from (a file, or example-robot-data's plain URDF)."""
    src = robot.source
    if src is None:
        raise ConfigError(f"robot {robot.name!r} has no URDF source for MuJoCo to compile")
    if src.kind == "urdf":
        return Path(src.path)
    from example_robot_data import robots_loader as rl

    L = rl.ROBOTS[src.path]
    if not (L.__init__ is rl.RobotLoader.__init__ and L.urdf_filename and not L.sdf_filename):
        raise ConfigError(
            f"example-robot-data's {src.path!r} is built by its own loader, not from one URDF: "
            "give [robot] urdf for engine = 'mujoco'"
        )
    df = Path(L.path) / L.urdf_subpath / L.urdf_filename
    return Path(L.model_path or rl.getModelPath(str(df))) / df


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(x) for x in (text or default).split()], float)


def _lock(joint: ET.Element, value: float) -> None:
    """Make ``joint`` fixed with its motion at ``value`` folded into its origin."""
    kind = joint.get("type")
    o = joint.find("origin")
    if o is None:
        o = ET.SubElement(joint, "origin")
    T = pin.SE3(pin.rpy.rpyToMatrix(_floats(o.get("rpy"), "0 0 0")), _floats(o.get("xyz"), "0 0 0"))
    ax = joint.find("axis")
    axis = _floats(ax.get("xyz") if ax is not None else None, "1 0 0")
    axis = axis / np.linalg.norm(axis)
    if kind in ("revolute", "continuous"):
        T = T * pin.SE3(pin.exp3(axis * value), np.zeros(3))
    elif kind == "prismatic":
        T = T * pin.SE3(np.eye(3), axis * value)
    elif kind != "fixed":
        raise ConfigError(f"MuJoCo engine: cannot lock the {kind} joint {joint.get('name')!r}")
    o.set("xyz", " ".join(f"{x:.17g}" for x in T.translation))
    o.set("rpy", " ".join(f"{x:.17g}" for x in pin.rpy.matrixToRpy(T.rotation)))
    joint.set("type", "fixed")
    for child in list(joint):
        if child.tag in ("axis", "limit", "dynamics", "mimic", "safety_controller"):
            joint.remove(child)


def mujoco_urdf(robot: Robot, notes: list[str]) -> str:
    """The robot's URDF as MuJoCo is to compile it (see the module docstring)."""
    src = robot.source
    path = urdf_file(robot)
    if src is not None and src.mimic:
        raise ConfigError("[robot] mimic = true: Pinocchio's mimic joints have no MuJoCo twin here")
    try:
        root = ET.fromstring(path.read_text())
    except ET.ParseError as e:
        raise ConfigError(f"MuJoCo engine: URDF {str(path)!r} does not parse: {e}") from None
    locked = dict(src.locked) if src is not None else {}
    for j in root.iter("joint"):
        if j.get("name") in locked:
            _lock(j, float(locked[j.get("name")]))
        for m in j.findall("mimic"):
            j.remove(m)
        for lim in j.findall("limit"):  # no range: MuJoCo's limits are off (and lower = upper
            lim.attrib.pop("lower", None)  # of a continuous joint draws a warning)
            lim.attrib.pop("upper", None)
    dirs = src.package_dirs if src is not None else []
    dropped: list[str] = []
    for link in root.iter("link"):
        if link.find("collision") is None:  # collide with the visual primitives instead
            for vis in link.findall("visual"):
                col = copy.deepcopy(vis)
                col.tag = "collision"
                for mat in col.findall("material"):
                    col.remove(mat)
                link.append(col)
        for vis in link.findall("visual"):  # discarded anyway; no mesh of them is read
            link.remove(vis)
        for col in link.findall("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            found = resolve_mesh(mesh.get("filename", ""), path, dirs)
            if found is None or found.suffix.lower() not in MESH_FORMATS:
                link.remove(col)
                dropped.append(link.get("name", "?"))
            else:
                mesh.set("filename", str(found.resolve()))
    if dropped:
        notes.append(
            f"MuJoCo engine: no collision geometry MuJoCo can read on {', '.join(dropped)} "
            "(missing, or not STL/OBJ): those links pass through obstacles"
        )
    ext = root.find("mujoco")
    if ext is None:
        ext = ET.SubElement(root, "mujoco")
    comp = ext.find("compiler")
    if comp is None:
        comp = ET.SubElement(ext, "compiler")
    comp.set("strippath", "false")
    comp.set("discardvisual", "true")
    comp.attrib.setdefault("inertiafromgeom", "false")
    return ET.tostring(root, encoding="unicode")


MUJOCO_WARNINGS: list[str] = []
"""MuJoCo's warnings (compile and run), kept here: its default handler appends them to
MUJOCO_LOG.TXT in the current folder, a file in the user's folder."""


def mujoco_module():  # the mujoco module (an optional dependency: no annotation)
    """``import mujoco`` with its warnings routed to :data:`MUJOCO_WARNINGS`."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(MUJOCO_WARNINGS.append)
    return mujoco


def _quat_wxyz(x: Sequence[float]) -> np.ndarray:
    q = np.asarray(x, float)
    return np.array([q[3], q[0], q[1], q[2]]) / np.linalg.norm(q)


def _add_obstacle(spec, i: int, ob: Obstacle) -> None:
    mujoco = mujoco_module()

    g = spec.worldbody.add_geom()
    g.name = f"obstacle{i}"
    g.pos = np.asarray(ob.position, float)
    g.contype, g.conaffinity = 0, 1
    g.solimp, g.solref = CONTACT_SOLIMP, CONTACT_SOLREF
    if ob.kind == "box":
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = 0.5 * np.asarray(ob.size, float)
        g.quat = _quat_wxyz(ob.quaternion)
    else:
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = np.array([0.0, 0.0, 1.0])  # infinite
        n = np.asarray(ob.normal, float) / np.linalg.norm(ob.normal)
        g.quat = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).coeffs()[[3, 0, 1, 2]]


@dataclass
class MujocoModel:
    """A compiled MuJoCo model and the map between vddo's (Pinocchio's) and MuJoCo's vectors.

    ``qpos`` (nv,) MuJoCo qpos address per vddo velocity index, ``dof`` (nv,) its dof address;
    ``iq`` (nv,) the q index of each 1-slot joint (−1 for continuous joints, whose angle is
    atan2 of their (cos, sin) slots at ``iq_cs``); ``identity``: the vectors coincide."""

    model: object
    qpos: np.ndarray
    dof: np.ndarray
    iq: np.ndarray
    iq_cs: np.ndarray
    identity: bool


def compile_model(
    robot: Robot, options: MujocoOptions, inertia_scale: float, notes: list[str]
) -> MujocoModel:
    """MuJoCo's model of ``robot`` (see the module docstring).

    Raises:
        ConfigError: MuJoCo refuses the URDF, or its joints are not vddo's (a joint merged,
            missing, or of a kind vddo does not map)."""
    mujoco = mujoco_module()

    text = mujoco_urdf(robot, notes)
    try:
        spec = mujoco.MjSpec.from_string(text)
    except Exception as e:  # MuJoCo's parser raises ValueError with its own text
        raise ConfigError(f"MuJoCo cannot read robot {robot.name!r}: {_line(e)}") from None
    spec.option.gravity = np.asarray(robot.model.gravity.linear, float)
    for j in spec.joints:
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    for g in spec.geoms:
        g.contype, g.conaffinity = 1, 0
        g.solimp, g.solref = CONTACT_SOLIMP, CONTACT_SOLREF
    pose = robot.source.base_pose if robot.source is not None else None
    if pose is not None:  # the welded free-flyer root: the root bodies placed at base_pose
        B = pin.XYZQUATToSE3(np.asarray(pose, float))
        for b in spec.worldbody.bodies:
            T = B * pin.SE3(pin.Quaternion(*b.quat).matrix(), np.asarray(b.pos, float))
            b.pos = T.translation
            b.quat = pin.Quaternion(T.rotation).coeffs()[[3, 0, 1, 2]]
    for i, ob in enumerate(options.obstacles):
        _add_obstacle(spec, i, ob)
    try:
        m = spec.compile()
    except Exception as e:
        raise ConfigError(f"MuJoCo cannot compile robot {robot.name!r}: {_line(e)}") from None
    pm, n = robot.model, robot.nv
    if m.nv != n:
        raise ConfigError(
            f"MuJoCo's model of {robot.name!r} has nv = {m.nv}, vddo's has {n}: "
            "a joint was merged or dropped"
        )
    qpos, dof = np.zeros(n, int), np.zeros(n, int)
    iq, iq_cs = np.full(n, -1), np.zeros(n, int)
    for jid in range(1, pm.njoints):
        name, kind = pm.names[jid], pm.joints[jid].shortname()
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if k < 0:
            raise ConfigError(f"MuJoCo's model of {robot.name!r} has no joint {name!r}")
        if pm.nvs[jid] != 1 or m.jnt_type[k] not in (2, 3):  # mjJNT_SLIDE, mjJNT_HINGE
            raise ConfigError(f"MuJoCo engine: joint {name!r} ({kind}) is not a 1-DOF joint")
        iv = pm.idx_vs[jid]
        qpos[iv], dof[iv] = m.jnt_qposadr[k], m.jnt_dofadr[k]
        if pm.nqs[jid] == 1:  # a continuous joint's two slots are (cos, sin)
            iq[iv] = pm.idx_qs[jid]
        else:
            iq_cs[iv] = pm.idx_qs[jid]
    identity = bool(
        (iq == np.arange(n)).all() and (qpos == np.arange(n)).all() and (dof == np.arange(n)).all()
    )
    per = options.per_joint(n)
    # the rotor inertia Pinocchio's model carries (example-robot-data's TALOS) is the robot's
    m.dof_armature[dof] = np.asarray(pm.armature, float) + per["armature"]
    m.dof_damping[dof] = per["damping"]
    m.dof_frictionloss[dof] = per["frictionloss"]
    if inertia_scale != 1.0:  # the plant's Robot.scaled: every mass and inertia
        m.body_mass[:] *= inertia_scale
        m.body_inertia[:] *= inertia_scale
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return MujocoModel(m, qpos, dof, iq, iq_cs, identity)


def _line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__
