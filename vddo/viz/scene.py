"""The robot in meshcat, every visual where Pinocchio places it.

Pinocchio's ``MeshcatVisualizer`` loads the geometry; :class:`Visualizer` fixes what meshcat's
viewer would otherwise draw wrongly (COLLADA files, :mod:`vddo.viz.dae`). A visual's pose is
``oMg · diag(s)`` (``pin.updateGeometryPlacements``' placement, s its ``meshScale``): sent as a
matrix for the still pose, and as meshcat's animation tracks (position, quaternion) for each
frame, the quaternion taken the way three.js decomposes the matrix (so a mirrored mesh, s with a
negative entry, keeps the scale the still pose gave it).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from pinocchio.visualize import MeshcatVisualizer

from vddo.viz.dae import split_materials, unit

try:  # Pinocchio ≥ 3 loads COLLADA files (with their textures) through this class
    from pinocchio.visualize.meshcat_visualizer import DaeMeshGeometry
except ImportError:  # pragma: no cover - an older Pinocchio: meshcat's own loader
    DaeMeshGeometry = None


class Visualizer(MeshcatVisualizer):
    """Pinocchio's meshcat visualizer with COLLADA files drawn whole and at their unit."""

    def loadMeshFromFile(self, geometry_object):
        obj = super().loadMeshFromFile(geometry_object)
        if DaeMeshGeometry is not None and isinstance(obj, DaeMeshGeometry):
            obj.dae_raw = split_materials(obj.dae_raw)
            obj.intrinsic_transform[:3, :3] *= unit(obj.dae_raw)
        return obj


def viewer(robot, vis, light: bool = False):
    """(visualizer, geometry): ``robot``'s visual geometry (collision meshes with ``light``)
    loaded into the meshcat visualizer ``vis`` under ``/meshcat/<robot name>``."""
    geom = robot.visual_model(light)
    viz = Visualizer(robot.model, None, geom)  # no hidden copy of every mesh as "collisions"
    viz.initViewer(viewer=vis, open=False)
    viz.loadViewerModel(rootNodeName=robot.name)
    return viz, geom


def poses(robot, viz, geom, q: np.ndarray):
    """(node name, 4×4 pose oMg·diag(s, 1)) of every visual at ``q``."""
    pin.forwardKinematics(robot.model, viz.data, q)
    pin.updateGeometryPlacements(robot.model, viz.data, geom, viz.visual_data)
    for i, obj in enumerate(geom.geometryObjects):
        T = viz.visual_data.oMg[i].homogeneous.copy()
        T[:3, :3] = T[:3, :3] * np.asarray(obj.meshScale, float)
        yield viz.getViewerNodeName(obj, pin.GeometryType.VISUAL), T


def decompose(Ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions F×3, quaternions F×4 (x, y, z, w), scales F×3) of 4×4 matrices ``Ts``
    (F×4×4, or one 4×4) as three.js' ``Matrix4.decompose`` takes them: scale = the columns'
    norms, the first negated where the determinant is negative, and the quaternion of the
    matrix with that scale divided out."""
    Ts = np.asarray(Ts, float).reshape(-1, 4, 4)
    R = Ts[:, :3, :3]
    s = np.linalg.norm(R, axis=1)  # column norms, F×3
    s[np.linalg.det(R) < 0, 0] *= -1.0
    return Ts[:, :3, 3].copy(), quaternions(R / s[:, None, :]), s


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w), w ≥ 0, of rotation matrices R (F×3×3): the eigenvector of
    the largest eigenvalue of Bar-Itzhack's symmetric 4×4 matrix K(R), exact for a rotation and
    the nearest rotation's quaternion otherwise (no branch on the trace)."""
    R = np.asarray(R, float).reshape(-1, 3, 3)
    m = R
    K = np.empty((len(R), 4, 4))
    K[:, 0, 0] = m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2]
    K[:, 1, 1] = m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2]
    K[:, 2, 2] = m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1]
    K[:, 3, 3] = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    K[:, 0, 1] = K[:, 1, 0] = m[:, 0, 1] + m[:, 1, 0]
    K[:, 0, 2] = K[:, 2, 0] = m[:, 0, 2] + m[:, 2, 0]
    K[:, 1, 2] = K[:, 2, 1] = m[:, 1, 2] + m[:, 2, 1]
    K[:, 0, 3] = K[:, 3, 0] = m[:, 2, 1] - m[:, 1, 2]
    K[:, 1, 3] = K[:, 3, 1] = m[:, 0, 2] - m[:, 2, 0]
    K[:, 2, 3] = K[:, 3, 2] = m[:, 1, 0] - m[:, 0, 1]
    q = np.linalg.eigh(K / 3.0)[1][:, :, -1]
    return q * np.where(q[:, 3:] < 0, -1.0, 1.0)


def swept_points(robot, viz, geom, qs: np.ndarray) -> np.ndarray:
    """Points on the robot at each configuration of ``qs`` [m]: the corners of every visual's
    bounding box (scaled, placed by ``updateGeometryPlacements``) and every moving frame's
    origin; the volume the robot sweeps lies within their hull, up to the boxes' slack."""
    m, d, gd = robot.model, viz.data, viz.visual_data
    boxes = []
    for obj in geom.geometryObjects:
        try:
            obj.geometry.computeLocalAABB()
            lo, hi = np.array(obj.geometry.aabb_local.min_), np.array(obj.geometry.aabb_local.max_)
        except Exception:  # a geometry coal gives no box for: its origin only
            lo = hi = np.zeros(3)
        corners = np.array(np.meshgrid(*zip(lo, hi, strict=True), indexing="ij")).reshape(3, -1)
        boxes.append(corners.T * np.asarray(obj.meshScale, float))
    # frames on the fixed root (the universe, a URDF's world link) carry no part of the robot
    moving = [i for i, f in enumerate(m.frames) if f.parentJoint > 0]
    out = []
    for q in qs:
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        pin.updateGeometryPlacements(m, d, geom, gd)
        out.append(np.array([d.oMf[i].translation for i in moving]))
        for M, c in zip(gd.oMg, boxes, strict=True):
            out.append(c @ M.rotation.T + M.translation)
    return np.vstack(out) if out else np.zeros((0, 3))


class Tracks:
    """meshcat's animation (``meshcat.animation.Animation``'s message), filled per node with
    whole tracks at once: :meth:`pose` for a moving visual, :meth:`visible` for a piece of the
    trail that appears at its time. ``fps`` frames per second [1/s]."""

    def __init__(self, fps: float):
        self.fps = float(fps)
        self.clips: dict[str, list[dict]] = {}

    def pose(self, path: str, frames, Ts) -> None:
        """Position and quaternion keys of node ``path`` at ``frames``, from the poses ``Ts``
        (F×4×4)."""
        p, qt, _ = decompose(Ts)
        pos = [{"time": int(f), "value": v} for f, v in zip(frames, p.tolist(), strict=True)]
        quat = [{"time": int(f), "value": v} for f, v in zip(frames, qt.tolist(), strict=True)]
        self.clips.setdefault(path, []).extend(
            [
                {"name": ".position", "type": "vector3", "keys": pos},
                {"name": ".quaternion", "type": "quaternion", "keys": quat},
            ]
        )

    def visible(self, path: str, frame: int) -> None:
        """Node ``path`` hidden at frame 0 and shown from ``frame`` on (every repetition)."""
        keys = [{"time": 0, "value": False}, {"time": int(frame), "value": True}]
        if frame <= 0:
            keys = [{"time": 0, "value": True}]
        track = {"name": ".visible", "type": "boolean", "keys": keys}
        self.clips.setdefault(path, []).append(track)

    def lower(self) -> list[dict]:
        return [
            {"path": path, "clip": {"fps": self.fps, "name": "default", "tracks": tracks}}
            for path, tracks in self.clips.items()
        ]
