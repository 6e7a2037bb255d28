"""meshcat: a run streamed live, or recorded to a self-contained HTML page.

The page is meshcat's static HTML (scene + animation) with the robot's visual geometry sent once
and one transform per link per frame; overlays: the end-effector trace and the constraint set
where it is geometric (a line or a point).
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError
from vddo.model import Robot
from vddo.sim.trajectory import Trajectory
from vddo.task.state import ConstraintMap
from vddo.task.terms import FramePosition


def _viewer(robot: Robot, vis, light: bool = False):
    from pinocchio.visualize import MeshcatVisualizer

    geom = robot.visual_model(light)
    viz = MeshcatVisualizer(robot.model, geom, geom)
    viz.initViewer(viewer=vis, open=False)
    viz.loadViewerModel(rootNodeName=robot.name)
    return viz, geom


def _transforms(robot, viz, geom, q):
    pin.forwardKinematics(robot.model, viz.data, q)
    pin.updateGeometryPlacements(robot.model, viz.data, geom, viz.visual_data)
    from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

    for i, obj in enumerate(geom.geometryObjects):
        T = applyScalingOnHomegeneousTransform(viz.visual_data.oMg[i].homogeneous, obj.meshScale)
        yield viz.getViewerNodeName(obj, pin.GeometryType.VISUAL), T


def geometric_set(cmap: ConstraintMap | None, frame: str | None):
    """("line", p, d) or ("point", p) if the constraint fixes world coordinates of ``frame``."""
    if cmap is None or frame is None:
        return None
    fid = cmap.robot.frame_id(frame)
    fixed = {t.k: t.target for t in cmap.terms if isinstance(t, FramePosition) and t.fid == fid}
    if len(fixed) == 3:
        return ("point", np.array([fixed[0], fixed[1], fixed[2]]))
    if len(fixed) == 2:
        free = ({0, 1, 2} - set(fixed)).pop()
        p = np.zeros(3)
        for k, val in fixed.items():
            p[k] = val
        d = np.eye(3)[free]
        return ("line", p, d)
    return None


def _camera(vis, points: np.ndarray | None):
    """Aim at the box spanned by the robot base and the end-effector trace, from −y and a little
    above (planar arms move in the x–z plane), far enough to see all of it."""
    pts = np.zeros((1, 3)) if points is None else np.vstack([np.zeros((1, 3)), points])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5, 0.5 * float(np.linalg.norm(hi - lo)))
    vis["/Cameras/default"].set_transform(pin.SE3(np.eye(3), centre).homogeneous)
    # the camera object lives in a y-up frame: (x, y, z) here is (x, −z, y) in the world
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.3 * radius, 0.5 * radius, 2.8 * radius]
    )


def _overlays(vis, trace: np.ndarray | None, gset):
    import meshcat.geometry as g

    if trace is not None and len(trace) > 1:
        vis["overlay/ee_trace"].set_object(
            g.Line(
                g.PointsGeometry(trace.T.astype(np.float32)),
                g.LineBasicMaterial(color=0x1F77B4, linewidth=2),
            )
        )
    if gset is not None:
        if gset[0] == "line":
            p, d = gset[1], gset[2]
            pts = np.stack([p - 2.0 * d, p + 2.0 * d]).T
            pts[d.argmax()] = np.clip(pts[d.argmax()], -0.1, 2.5) if d[2] else pts[d.argmax()]
            vis["overlay/constraint"].set_object(
                g.Line(
                    g.PointsGeometry(pts.astype(np.float32)),
                    g.LineBasicMaterial(color=0x2CA02C, linewidth=3),
                )
            )
        else:
            vis["overlay/constraint"].set_object(
                g.Sphere(0.02), g.MeshLambertMaterial(color=0x2CA02C)
            )
            vis["overlay/constraint"].set_transform(pin.SE3(np.eye(3), gset[1]).homogeneous)


def frame_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    """World positions of all frames at q (the robot's extent, for framing the camera)."""
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    return np.array([f.translation for f in d.oMf])


def ee_trace(robot: Robot, tr: Trajectory, stride: int) -> np.ndarray | None:
    if robot.ee_frame is None:
        return None
    m, d = robot.model, robot.model.createData()
    fid = robot.frame_id(robot.ee_frame)
    pts = []
    for q in tr.q[::stride]:
        pin.framesForwardKinematics(m, d, q)
        pts.append(d.oMf[fid].translation.copy())
    return np.array(pts)


def _setup(robot: Robot, vis, light: bool, q0: np.ndarray, trace, cmap):
    """The robot, its overlays and the camera in ``vis`` (shared by recordings and live views)."""
    viz, geom = _viewer(robot, vis, light)
    _overlays(vis, trace, geometric_set(cmap, robot.ee_frame))
    _camera(vis, np.vstack([p for p in (trace, frame_points(robot, q0)) if p is not None]))
    return viz, geom


def draw_recording(
    vis,
    robot: Robot,
    tr: Trajectory,
    fps: float = 30.0,
    cmap: ConstraintMap | None = None,
    max_frames: int = 900,
    light: bool = False,
) -> None:
    """Draw the robot, its overlays, the camera and the animation replaying ``tr`` into the
    meshcat visualizer ``vis`` (an in-process recorder for :func:`record_html`, or any server).
    Runs longer than ``max_frames`` frames play at a lower frame rate, so the animation always
    shows the whole run."""
    from meshcat.animation import Animation

    dt = float(tr.meta.get("dt") or (tr.t[1] - tr.t[0] if len(tr.t) > 1 else 1.0))
    stride = max(1, int(round(1.0 / (fps * dt))), -(-len(tr.q) // max_frames))
    fps = 1.0 / (stride * dt)  # real time
    idx = np.arange(0, len(tr.q), stride)
    trace = ee_trace(robot, tr, stride)
    viz, geom = _setup(robot, vis, light, tr.q[0], trace, cmap)
    anim = Animation(default_framerate=fps)
    for f, k in enumerate(idx):
        with anim.at_frame(vis, f) as frame:
            for name, T in _transforms(robot, viz, geom, tr.q[k]):
                frame[name].set_transform(T)
    vis.set_animation(anim, play=True, repetitions=0)
    # show the first pose before the animation starts
    for name, T in _transforms(robot, viz, geom, tr.q[0]):
        vis[name].set_transform(T)


def record_html(
    robot: Robot,
    tr: Trajectory,
    path: Path,
    fps: float = 30.0,
    cmap: ConstraintMap | None = None,
    max_frames: int = 900,
    light: bool = False,
) -> Path:
    """Write a self-contained HTML page replaying ``tr`` (atomically): meshcat's static page,
    built in this process (:mod:`vddo.viz.static_page`: no server is started and no socket is
    opened). See :func:`draw_recording`; ``light`` uses collision meshes where the robot has
    them (a small page)."""
    from vddo.viz.static_page import recorder

    vis = recorder()
    draw_recording(vis, robot, tr, fps, cmap, max_frames, light)
    html = vis.static_html()
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(html, encoding="utf-8")  # the page declares charset=utf-8
    tmp.replace(path)
    return path


def start_server() -> tuple[subprocess.Popen, str, str]:
    """Start meshcat's server bound to 127.0.0.1 (:mod:`vddo.viz.meshcat_server`); returns the
    process, its ZeroMQ URL and its web URL."""
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "vddo.viz.meshcat_server"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    urls = {}
    while len(urls) < 2:
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if not line and proc.poll() is not None:
            raise ConfigError(f"the meshcat server exited with code {proc.returncode}")
        key, _, val = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = val
    return proc, urls["zmq_url"], urls["web_url"]


class LiveViewer:
    """A meshcat view fed while the simulation runs: :meth:`observe` is the simulator's
    observer, called every :attr:`every` ticks; frames are paced at ``speed`` × real time (the
    run waits for the clock when it is ahead, and never otherwise).

    Without ``zmq_url`` a server is started on 127.0.0.1 (:func:`start_server`) and stopped by
    :meth:`close`.
    """

    def __init__(
        self,
        robot: Robot,
        q0: np.ndarray,
        dt: float,
        fps: float = 30.0,
        speed: float = 1.0,
        cmap: ConstraintMap | None = None,
        zmq_url: str | None = None,
        light: bool = False,
    ):
        import meshcat

        if not (np.isfinite(fps) and fps > 0 and np.isfinite(speed) and speed > 0):
            raise ConfigError(f"live playback needs fps > 0 and speed > 0, got {fps!r}, {speed!r}")
        self.robot, self.speed, self.fps = robot, float(speed), float(fps)
        self.every = max(1, int(round(speed / (fps * dt))))
        self.proc = None
        if zmq_url is None:
            self.proc, zmq_url, _ = start_server()
        with contextlib.redirect_stdout(io.StringIO()):
            self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        self.url = self.vis.url()
        self.viz, self.geom = _setup(robot, self.vis, light, q0, None, cmap)
        self.frames, self._t0 = 0, None

    def observe(self, t: float, q: np.ndarray) -> None:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now - t / self.speed
        wait = self._t0 + t / self.speed - now
        if wait > 0:
            time.sleep(wait)
        for name, T in _transforms(self.robot, self.viz, self.geom, q):
            self.vis[name].set_transform(T)
        self.frames += 1

    def show_trace(self, tr: Trajectory) -> None:
        """Draw the end-effector trace of the finished run."""
        _overlays(self.vis, ee_trace(self.robot, tr, self.every), None)

    @property
    def seconds(self) -> float:
        return 0.0 if self._t0 is None else time.perf_counter() - self._t0

    def close(self) -> None:
        _close(self.vis)
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()


def play_live(
    robot: Robot,
    tr: Trajectory,
    fps: float = 30.0,
    speed: float = 1.0,
    cmap: ConstraintMap | None = None,
    zmq_url: str | None = None,
    light: bool = False,
    on_done=None,
) -> dict:
    """Replay a finished ``tr`` to a meshcat server at ``speed`` × real time and ``fps`` frames
    per second (:class:`LiveViewer`); ``on_done(url)`` is called before the server stops.
    Returns the URL, the number of frames sent and the wall time of the playback [s]."""
    dt = float(tr.meta.get("dt") or (tr.t[1] - tr.t[0]))
    lv = LiveViewer(robot, tr.q[0], dt, fps, speed, cmap, zmq_url, light)
    try:
        lv.show_trace(tr)
        for k in range(0, len(tr.q), lv.every):
            lv.observe(float(tr.t[k]), tr.q[k])
        played = lv.seconds
        if on_done is not None:
            on_done(lv.url)
    finally:
        lv.close()
    return {"url": lv.url, "frames": lv.frames, "seconds": played}


def _close(vis):
    proc = getattr(getattr(vis, "window", None), "server_proc", None)
    try:
        vis.window.zmq_socket.close()
    except Exception:  # the socket may already be gone; the server is killed below anyway
        pass
    if proc is not None:
        proc.kill()
        proc.wait()
