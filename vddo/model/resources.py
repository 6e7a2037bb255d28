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
from vddo.model.parsing import build_urdf, captured_fd2, check_utf8, erd_loader_model, reduce_model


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


def unknown_robot(name: str) -> RobotError:
    """The error for a robot ``name`` vddo cannot load: the robots/ entries, how many
    example-robot-data names there are, close matches, and where the full list is."""
    import difflib

    known = list(dict.fromkeys(robot_names() + erd_names()))
    near = difflib.get_close_matches(name, known, n=5, cutoff=0.6)
    return RobotError(
        f"unknown robot {name!r}: not a URDF file, not in robots/ "
        f"({choices(robot_names())}) and not one of the {len(erd_names())} "
        "example-robot-data names"
        + (f"; did you mean {choices(near)}?" if near else "")
        + " (`vddo list --robots` lists every name with nq and nv)",
        name=name,
        choices=known,
    )


@dataclass
class RobotSource:
    """Where a model came from, so the visual geometry can be rebuilt for meshcat."""

    kind: str  # "urdf" | "erd"
    path: str  # URDF path or example-robot-data name
    locked: dict[str, float] = field(default_factory=dict)
    base_pose: list[float] | None = None  # the welded free-flyer root, if any
    package_dirs: list[str] = field(default_factory=list)  # where package:// meshes are
    mimic: bool = False  # URDF <mimic> joints as Pinocchio mimic joints
    parser_said: list[str] = field(default_factory=list)  # what the URDF parser printed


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
    if not (visual or geometry is not None):
        return build_urdf(str(p), mimic=mimic, what=f"URDF file {path!r}"), None
    with open(p, "rb") as f:
        check_utf8(path, f.read())
    try:
        with captured_fd2():  # the model was parsed once already: what it says is known
            kind = pin.GeometryType.VISUAL if geometry is None else geometry
            return pin.buildModelsFromUrdf(str(p), str(p.parent), geometry_types=kind)
    except Exception as e:  # Pinocchio raises ValueError/RuntimeError with its parser's text
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotError(f"URDF file {path!r} is malformed: {first}") from None


def _build_model(source: RobotSource) -> tuple[pin.Model, np.ndarray | None]:
    """The model (no geometry: meshes are built only for meshcat, see
    :meth:`Robot.visual_model`) and the robot's reference posture where it has one."""
    if source.kind == "urdf":
        what = f"URDF file {source.path!r}"
        if not Path(source.path).is_file():
            raise RobotError(f"{what} does not exist")
        return build_urdf(source.path, mimic=source.mimic, what=what, said=source.parser_said), None
    return erd_model(source.path, source.mimic)


_MIMIC = re.compile(
    r"<joint\b[^>]*\bname\s*=\s*[\"']([^\"']+)[\"'](?:(?!</joint>).)*<mimic\b", re.S
)


def mimic_joints(urdf_path: str) -> list[str]:
    """Names of the URDF's joints that carry a <mimic> tag."""
    try:
        return _MIMIC.findall(Path(urdf_path).read_text(errors="replace"))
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
        return erd_loader_model(name, bool(L.sdf_filename))
    what = f"example-robot-data's {name!r}"
    df = join(L.path, L.urdf_subpath, L.urdf_filename)
    root = L.model_path or rl.getModelPath(df)
    path = join(root, df)
    what += f" ({path})"
    if L.free_flyer:
        model = build_urdf(path, pin.JointModelFreeFlyer(), mimic=mimic, what=what)
    else:
        model = build_urdf(path, mimic=mimic, what=what)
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
    """The neutral configuration with each locked joint at its value: a coordinate, or for a
    continuous joint (cos, sin) an angle [rad]."""
    q_ref = pin.neutral(full)
    for name, value in locked.items():
        j = full.getJointId(name)
        iq = full.idx_qs[j]
        if full.nqs[j] == 2 and full.nvs[j] == 1:  # continuous: the angle's (cos, sin)
            q_ref[iq : iq + 2] = np.cos(float(value)), np.sin(float(value))
        elif full.nqs[j] == 1:
            q_ref[iq] = float(value)
        else:
            raise RobotError(f"only 1-DOF joints can be locked at a value; {name!r} has nq > 1")
    return q_ref


def _lock(full: pin.Model, locked: dict[str, float]) -> pin.Model:
    names = [full.names[j] for j in range(1, full.njoints)]
    for n in locked:
        if n not in names:
            raise RobotError(f"cannot lock unknown joint {n!r}; joints: {choices(names)}")
    ids = [full.getJointId(n) for n in locked]
    return reduce_model(full, ids, _lock_reference(full, locked))


_LFS = b"version https://git-lfs.github.com/spec/"


def urdf_package(urdf: Path) -> Path:
    """The URDF's package: its nearest ancestor folder holding a ``package.xml`` (the ROS
    convention), else the URDF's own folder."""
    urdf = urdf.resolve()
    for anc in urdf.parents:
        if (anc / "package.xml").is_file():
            return anc
    return urdf.parent


def _inside(path: Path, root: Path) -> bool:
    # resolved on both sides: `..` and symbolic links count where they lead
    try:
        return path.resolve().is_relative_to(root.resolve())
    except (OSError, RuntimeError):  # a name too long, a symbolic link loop: not inside
        return False


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long or with a NUL byte is no file of the package
        return False


def _search_dirs(package_dirs) -> list[Path]:
    ros = os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)
    return [Path(d) for d in list(package_dirs) + ros if d]


def locate_mesh(filename: str, urdf: Path, package_dirs=()) -> tuple[Path | None, str]:
    """Where a URDF mesh file is, or None and why not. ``package://pkg/rest`` is looked up in
    ``package_dirs``, in ``ROS_PACKAGE_PATH`` (as ``dir/pkg`` or a ``dir`` named ``pkg``) and, by
    the ROS convention of a URDF inside its package, in the URDF's ancestor folder named ``pkg``
    or a sibling package of one (a folder ``pkg`` with a ``package.xml``); the file must lie
    inside the package folder it is found in. A plain path (or ``file://``) is relative to the
    URDF and must lie inside the URDF's package (:func:`urdf_package`), a ``package_dirs`` folder
    or a ``ROS_PACKAGE_PATH`` folder: a mesh elsewhere is never read, whatever the file is."""
    dirs = _search_dirs(package_dirs)
    if filename.startswith("file://"):
        filename = filename[7:]
    if not filename.startswith("package://"):
        p = Path(filename)
        p = p if p.is_absolute() else urdf.parent / p
        if not _is_file(p):
            return None, "not found"
        home = urdf_package(urdf)
        if any(_inside(p, r) for r in [home, *dirs]):
            return p, ""
        return None, (
            f"resolves to {p.resolve()}, outside the URDF's package {home}, package_dirs and "
            "ROS_PACKAGE_PATH"
        )
    pkg, _, rest = filename[len("package://") :].partition("/")
    if pkg in ("", ".", "..") or "\\" in pkg:
        return None, f"names no package ({pkg!r})"
    folders = []
    for d in dirs:
        folders += [d / pkg, d] if d.name == pkg else [d / pkg]
    for anc in urdf.resolve().parents:
        if anc.name == pkg:
            folders.append(anc)
        elif _is_file(anc / pkg / "package.xml"):
            folders.append(anc / pkg)
    escaped = None
    for folder in folders:
        cand = folder / rest
        if _is_file(cand):
            if _inside(cand, folder):
                return cand, ""
            escaped = escaped or (
                f"resolves to {cand.resolve()}, outside its package folder {folder.resolve()}"
            )
    return None, escaped or "not found"


def resolve_mesh(filename: str, urdf: Path, package_dirs=()) -> Path | None:
    """The mesh file :func:`locate_mesh` finds, or None."""
    return locate_mesh(filename, urdf, package_dirs)[0]


def _header_problem(path: Path) -> str | None:
    """What a quick look at the file tells: an empty file, a Git LFS pointer, an STL of the
    wrong size that does not start with 'solid', an OBJ without a vertex, a .dae that is no
    COLLADA XML or whose textures lie outside its folder. None if it looks like a mesh."""
    size = path.stat().st_size
    if size == 0:
        return "an empty file"
    with path.open("rb") as f:
        head = f.read(84)
    if head.startswith(_LFS):
        return "a Git LFS pointer, not the mesh (fetch it with `git lfs pull`)"
    ext = path.suffix.lower()
    if ext == ".stl":
        binary = len(head) == 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")
        if not binary and not head.lstrip().lower().startswith(b"solid"):
            return (
                "not a mesh (neither a binary STL of 84 + 50 n bytes nor an ASCII STL "
                "starting with 'solid')"
            )
    elif ext == ".obj":
        with path.open("rb") as f:
            if not any(line.split(None, 1)[:1] == [b"v"] for line in f):
                return "not a mesh (an OBJ file without a vertex line 'v x y z')"
    elif ext == ".dae":
        return _dae_problem(path)
    return None


def _dae_problem(path: Path) -> str | None:
    # Pinocchio's meshcat loader inlines every <library_images> file of a COLLADA mesh
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        return f"not a mesh (malformed COLLADA XML: {e})"
    if not root.tag.endswith("COLLADA"):
        return f"not a mesh (an XML file whose root is <{root.tag}>, not <COLLADA>)"
    for lib in root.iter():
        if not lib.tag.endswith("library_images"):
            continue
        for el in lib.iter():
            if el.tag.endswith("init_from") and el.text:
                img = Path(el.text.strip())
                img = img if img.is_absolute() else path.parent / img
                if not _inside(img, path.parent):
                    return f"a mesh whose texture {el.text.strip()!r} lies outside its folder"
    return None


def _load_problem(path: Path) -> str | None:
    """Why coal's mesh loader (Pinocchio's) cannot read the file, or None."""
    import coal

    try:
        coal.MeshLoader().load(str(path), np.ones(3))
    except Exception as e:
        return f"not a mesh ({_loader_said(e)})"
    return None


def _loader_said(e: Exception) -> str:
    # coal raises ValueError with assimp's reason after its C++ context (file, function, line)
    why = [w for w in str(e).split("message:", 1)[-1].strip().splitlines()[:2] if w]
    return ": ".join(why) or type(e).__name__


def mesh_problem(path: Path) -> str | None:
    """Why the file at ``path`` is not a mesh the viewer can draw, or None: a quick look at it,
    then coal's mesh loader, as Pinocchio loads it."""
    return _header_problem(path) or _load_problem(path)


def urdf_geometry(
    path: str, model: pin.Model, kind, package_dirs=()
) -> tuple[pin.GeometryModel, list[str]]:
    """The URDF's geometry of ``kind`` for ``model``, every mesh resolved by :func:`locate_mesh`
    and loaded: a mesh that cannot be found, lies outside the URDF's package and the package
    folders, or is no mesh (:func:`mesh_problem`: an LFS pointer, a text file named .stl) becomes
    a plain 5 cm box and a warning (the dynamics never need meshes)."""
    import xml.etree.ElementTree as ET

    urdf = Path(path)
    text = urdf.read_text()
    problems: dict[Path, str | None] = {}  # resolved mesh file -> why it is drawn as a box

    def check(name: str | None) -> tuple[Path | None, str | None]:
        """The file to draw for the <mesh> ``name``, or None and the warning."""
        if not name:
            return None, "a <mesh> without a filename: drawn as a plain box"
        found, why = locate_mesh(name, urdf, package_dirs)
        if found is None:
            return None, f"mesh {name!r} {why}: drawn as a plain box"
        found = found.resolve()
        if found not in problems:
            try:
                problems[found] = _header_problem(found)
            except OSError as e:  # e.g. no permission to read it
                problems[found] = f"unreadable ({e.strerror or e})"
        if problems[found] is not None:
            return None, f"mesh {name!r} ({found}) is {problems[found]}: drawn as a plain box"
        return found, None

    def substitute() -> tuple[str, list[str]]:
        # an XML parser, not a pattern: every <mesh> Pinocchio will read is seen, however its
        # attributes are written, and names the file checked here
        try:
            root = ET.fromstring(text)
        except ET.ParseError as e:
            raise RobotError(f"URDF file {path!r} is malformed: {e}") from None
        warnings: list[str] = []
        for parent in root.iter():
            for i, mesh in enumerate(list(parent)):
                if mesh.tag != "mesh":
                    continue
                found, warning = check(mesh.get("filename"))
                if found is not None:
                    mesh.set("filename", str(found))
                    continue
                warnings.append(warning)
                parent.remove(mesh)
                parent.insert(i, ET.Element("box", size="0.05 0.05 0.05"))
        return ET.tostring(root, encoding="unicode"), warnings

    def build(xml: str) -> pin.GeometryModel:
        with captured_fd2():  # urdfdom's own lines: the model's parse already reported them
            return pin.buildGeomFromUrdfString(model, xml, kind, package_dirs=[str(urdf.parent)])

    xml, warnings = substitute()
    try:
        return build(xml), warnings
    except Exception as e:  # Pinocchio's loader refused a file that looked like a mesh
        err = _loader_said(e)
    # find which by loading each on its own (each mesh is loaded once on the way that works)
    for p, why in problems.items():
        problems[p] = why or _load_problem(p)
    xml, warnings = substitute()
    try:
        return build(xml), warnings
    except Exception:
        raise RobotError(f"URDF file {path!r}: its geometry cannot be built: {err}") from None
