"""Where robots come from: the ``robots/`` descriptions, the bundled URDFs, example-robot-data,
and building (and reducing) their Pinocchio models."""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from vddo.exceptions import RobotError, choices


def _data_dir(name: str) -> Path:
    """Folder of shipped data (``robots`` or ``urdf``), in a checkout or in the wheel."""
    root = Path(__file__).resolve().parents[2]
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
    base_pose: list[float] | None = None  # the welded free-flyer root, if any
    package_dirs: list[str] = field(default_factory=list)  # where package:// meshes are
    mimic: bool = False  # URDF <mimic> joints as Pinocchio mimic joints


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


def _urdf_models(path: str, visual: bool = False, geometry=None, mimic: bool = False):
    p = Path(path)
    if not p.is_file():
        raise RobotError(f"URDF file {path!r} does not exist")
    try:
        if visual or geometry is not None:
            kind = pin.GeometryType.VISUAL if geometry is None else geometry
            return pin.buildModelsFromUrdf(str(p), str(p.parent), geometry_types=kind)
        return pin.buildModelFromUrdf(str(p), mimic=mimic), None
    except Exception as e:  # Pinocchio raises ValueError/RuntimeError with its parser's text
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotError(f"URDF file {path!r} is malformed: {first}") from None


def _build_model(source: RobotSource) -> tuple[pin.Model, np.ndarray | None]:
    """The model (no geometry: meshes are built only for meshcat, see
    :meth:`Robot.visual_model`) and the robot's reference posture where it has one."""
    if source.kind == "urdf":
        return _urdf_models(source.path, mimic=source.mimic)[0], None
    return erd_model(source.path, source.mimic)


_MIMIC = re.compile(
    r"<joint\b[^>]*\bname\s*=\s*[\"']([^\"']+)[\"'](?:(?!</joint>).)*<mimic\b", re.S
)


def mimic_joints(urdf_path: str) -> list[str]:
    """Names of the URDF's joints that carry a <mimic> tag."""
    try:
        return _MIMIC.findall(Path(urdf_path).read_text())
    except OSError:
        return []


def erd_model(name: str, mimic: bool = False) -> tuple[pin.Model, np.ndarray | None]:
    """An example-robot-data model built from its URDF without meshes (a few ms instead of the
    loader's ~1 s), with the SRDF's reference posture (e.g. TALOS' half_sitting); robots whose
    loader does more than build the URDF go through the loader."""
    from os.path import join

    from example_robot_data import robots_loader as rl

    L = rl.ROBOTS[name]
    plain = L.__init__ is rl.RobotLoader.__init__ and L.urdf_filename and not L.sdf_filename
    if not plain or getattr(L, "has_rotor_parameters", False):
        import example_robot_data as erd

        w = erd.load(name)
        return w.model, np.asarray(w.q0, float)
    df = join(L.path, L.urdf_subpath, L.urdf_filename)
    root = L.model_path or rl.getModelPath(df)
    path = join(root, df)
    if L.free_flyer:
        model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer(), mimic=mimic)
    else:
        model = pin.buildModelFromUrdf(path, mimic=mimic)
    q0 = None
    if L.srdf_filename:
        srdf = join(root, L.path, L.srdf_subpath, L.srdf_filename)
        try:
            pin.loadReferenceConfigurations(model, srdf, False)
            if L.ref_posture in model.referenceConfigurations:
                q0 = np.array(model.referenceConfigurations[L.ref_posture], float)
        except Exception:  # an SRDF Pinocchio cannot read: no reference posture, nothing else
            q0 = None
    return model, q0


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


_MESH = re.compile(r"<mesh\b[^>]*?filename\s*=\s*[\"']([^\"']+)[\"'][^>]*?/>", re.S)


def resolve_mesh(filename: str, urdf: Path, package_dirs: list[str]) -> Path | None:
    """Where a URDF mesh file is: ``package://pkg/rest`` is looked up in ``package_dirs``, in
    ``ROS_PACKAGE_PATH`` and, by the ROS convention of a URDF inside its package, in the URDF's
    ancestor folders named ``pkg`` (or holding a folder ``pkg``); a plain path is relative to the
    URDF. None if the file is not there."""
    if filename.startswith("file://"):
        filename = filename[7:]
    if not filename.startswith("package://"):
        p = Path(filename)
        p = p if p.is_absolute() else urdf.parent / p
        return p if p.is_file() else None
    pkg, _, rest = filename[len("package://") :].partition("/")
    roots = [Path(d) for d in package_dirs]
    roots += [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    for anc in urdf.resolve().parents:
        roots.append(anc)
    for root in roots:
        for cand in (root / pkg / rest, root / rest if root.name == pkg else None):
            if cand is not None and cand.is_file():
                return cand
    return None


def urdf_geometry(
    path: str, model: pin.Model, kind, package_dirs=()
) -> tuple[pin.GeometryModel, list[str]]:
    """The URDF's geometry of ``kind`` for ``model``, with every mesh resolved by
    :func:`resolve_mesh`; a mesh that cannot be found becomes a plain 5 cm box and a warning
    (the dynamics never need meshes)."""
    urdf = Path(path)
    text = urdf.read_text()
    warnings: list[str] = []

    def fix(m):
        found = resolve_mesh(m.group(1), urdf, list(package_dirs))
        if found is None:
            warnings.append(f"mesh {m.group(1)!r} not found: drawn as a plain box")
            return '<box size="0.05 0.05 0.05"/>'
        return m.group(0).replace(m.group(1), str(found))

    text = _MESH.sub(fix, text)
    geom = pin.buildGeomFromUrdfString(model, text, kind, package_dirs=[str(urdf.parent)])
    return geom, warnings
