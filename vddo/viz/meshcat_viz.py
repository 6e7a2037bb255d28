"""meshcat: a run streamed live, or recorded to a self-contained HTML page.

The page is meshcat's static HTML (scene + animation) with the robot's visual geometry sent once
(:mod:`vddo.viz.scene`) and one pose per visual per frame; overlays (:mod:`vddo.viz.overlays`):
the traced frame's trace and growing trail, the desired orbit's image (the last period's path)
and the constraint set where it is geometric (a line or a point); the camera framing the volume
the robot sweeps (:mod:`vddo.viz.framing`).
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
from vddo.viz.framing import frame_view
from vddo.viz.overlays import (
    TRACE,
    draw_constraint,
    draw_orbit_image,
    draw_trace,
    draw_trail,
    draw_triads,
    frame_path,
    geometric_set,
    last_period,
    traced_frame,
    tube,
)
from vddo.viz.scene import Tracks, poses, swept_points, viewer


def _base(robot, q) -> np.ndarray:
    """Where the robot stands [m]: its first joint's origin at ``q``."""
    d = robot.model.createData()
    pin.forwardKinematics(robot.model, d, q)
    return d.oMi[1].translation.copy() if robot.model.njoints > 1 else np.zeros(3)


SHIFTED = ("/meshcat", "/Grid", "/Axes", "/Lights")
"""The nodes moved by −centre so that the view's centre is at the viewer's origin."""


def _aim(vis, view) -> None:
    """Point meshcat's camera at the view's centre, from ``view.distance`` along
    ``view.direction``. meshcat's orbit controls always look at (and turn about) the viewer's
    origin, and this meshcat has no command to move their target: so the scene (the robot and
    its overlays under ``/meshcat``, the grid, the axes and the lights) is shifted by −centre
    instead, the camera rig left at the origin."""
    shift = pin.SE3(np.eye(3), -np.asarray(view.centre, float)).homogeneous
    for path in SHIFTED:
        vis[path].set_transform(shift)
    # the camera object lives in a y-up frame: (x, y, z) there is (x, −z, y) in the world
    x, y, z = view.distance * view.direction
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])


TRIAD = 25.0  # a frame triad's length over the tubes' radius: about 9 % of the swept box


def _radius(points: np.ndarray) -> float:
    """The tubes' radius [m]: 0.35 % of the swept box's diagonal (a few pixels when framed)."""
    return 0.0035 * max(float(np.linalg.norm(np.ptp(points, axis=0))), 1e-3)


def orbit_image(robot, tr: Trajectory, frame: str | None, samples: int = 4000):
    """The traced frame's path over the run's last period [m] (P×3), or None where the run has
    no period (:func:`vddo.viz.overlays.last_period`)."""
    if frame is None or len(tr.q) < 8:
        return None
    s = max(1, len(tr.q) // samples)
    k = last_period(tr.q[::s], tr.v[::s])
    if k is None:
        return None
    return frame_path(robot, tr.q[::s][k[0] : k[1] + 1], frame)


def frames_of(tr: Trajectory, fps: float, max_frames: int = 900) -> tuple[np.ndarray, float]:
    """(sample indices, frame rate [1/s]) of the animation of ``tr``: ``fps`` frames per second
    of simulated time, fewer where the run would need more than ``max_frames``."""
    dt = float(tr.meta.get("dt") or (tr.t[1] - tr.t[0] if len(tr.t) > 1 else 1.0))
    stride = max(1, int(round(1.0 / (fps * dt))), -(-len(tr.q) // max_frames))
    return np.arange(0, len(tr.q), stride), 1.0 / (stride * dt)


def _scene(robot, vis, light, qs, cmap, trace, orbit=None):
    """The robot, the overlays that do not move and the camera in ``vis``; returns (viz,
    geometry, tube radius)."""
    viz, geom = viewer(robot, vis, light)
    frame = traced_frame(robot)
    sel = qs[:: max(1, len(qs) // 60)]
    swept = swept_points(robot, viz, geom, sel)
    pts = np.vstack([p for p in (swept, trace, orbit) if p is not None and len(p)])
    r = _radius(pts)
    draw_trace(vis, trace)
    draw_orbit_image(vis, orbit, r)
    draw_constraint(vis, geometric_set(cmap, frame), (pts.min(axis=0), pts.max(axis=0)), r)
    _aim(vis, frame_view(swept, trace, _base(robot, qs[0])))
    return viz, geom, r


def _still(vis, robot, viz, geom, q) -> None:
    for name, T in poses(robot, viz, geom, q):
        vis[name].set_transform(T)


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
    meshcat visualizer ``vis`` (an in-process recorder for :func:`record_html`, or any server):
    the traced frame's trace and growing trail, the last period's orbit image and the constraint
    set (:mod:`vddo.viz.overlays`), the camera framing the swept volume
    (:mod:`vddo.viz.framing`). Runs longer than ``max_frames`` frames play at a lower frame rate,
    so the animation always shows the whole run."""
    idx, fps = frames_of(tr, fps, max_frames)
    frame = traced_frame(robot)
    trace = frame_path(robot, tr.q[idx], frame) if frame else None
    viz, geom, r = _scene(robot, vis, light, tr.q[idx], cmap, trace, orbit_image(robot, tr, frame))
    tracks = Tracks(fps)
    draw_trail(vis, trace, np.arange(len(idx)), r, tracks)
    draw_triads(vis, robot, cmap, tr.q[idx], range(len(idx)), TRIAD * r, r, tracks)
    Ts = {}
    for k in idx:
        for name, T in poses(robot, viz, geom, tr.q[k]):
            Ts.setdefault(name, []).append(T)
    for name, Tn in Ts.items():
        tracks.pose(vis[name].path.lower(), range(len(idx)), np.array(Tn))
    vis.set_animation(tracks, play=True, repetitions=0)
    _still(vis, robot, viz, geom, tr.q[0])  # the first pose before the animation starts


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
    opened), each mesh file embedded once. See :func:`draw_recording`; ``light`` uses collision
    meshes where the robot has them (a small page)."""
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

    As in the recorded page, the traced frame leaves a trail (a piece every
    :attr:`PIECE_FRAMES` frames, the last :attr:`MAX_PIECES` kept) and the camera frames the
    robot: at the start as it stands, then again each time the tip's reach grows the framed box
    by a quarter; :meth:`show_trace` adds the trace and the orbit image of the finished run and
    frames all of it. Without ``zmq_url`` a server is started on 127.0.0.1
    (:func:`start_server`) and stopped by :meth:`close`.
    """

    PIECE_FRAMES = 10
    MAX_PIECES = 600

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
        self.cmap, self.light = cmap, light
        q0 = np.asarray(q0, float)[None, :]
        self.viz, self.geom, self.radius = _scene(robot, self.vis, light, q0, cmap, None)
        self.frame = traced_frame(robot)
        self._fid = robot.frame_id(self.frame) if self.frame else None
        self._swept = swept_points(robot, self.viz, self.geom, q0)
        self._base = _base(robot, q0[0])
        self._framed = float(np.linalg.norm(np.ptp(self._swept, axis=0)))
        self._tip: list[np.ndarray] = []
        self._pieces = 0
        self.frames, self._t0 = 0, None

    def observe(self, t: float, q: np.ndarray) -> None:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now - t / self.speed
        wait = self._t0 + t / self.speed - now
        if wait > 0:
            time.sleep(wait)
        for name, T in poses(self.robot, self.viz, self.geom, q):
            self.vis[name].set_transform(T)
        self.frames += 1
        if self._fid is not None:
            pin.updateFramePlacement(self.robot.model, self.viz.data, self._fid)
            self._tip.append(self.viz.data.oMf[self._fid].translation.copy())
            if len(self._tip) % self.PIECE_FRAMES == 0:
                self._grow()

    def _grow(self) -> None:
        """One more piece of the trail; the camera again if the reach has grown."""
        import meshcat.geometry as g

        piece = np.array(self._tip[-self.PIECE_FRAMES - 1 :])
        v, f = tube(piece, self.radius)
        node = self.vis[f"overlay/trail/{self._pieces % self.MAX_PIECES:03d}"]
        node.set_object(g.TriangularMeshGeometry(v, f), g.MeshBasicMaterial(color=TRACE))
        self._pieces += 1
        tip = np.array(self._tip)
        pts = np.vstack([self._swept, tip])
        if float(np.linalg.norm(np.ptp(pts, axis=0))) > 1.25 * self._framed:
            self._framed = float(np.linalg.norm(np.ptp(pts, axis=0)))
            _aim(self.vis, frame_view(self._swept, tip, self._base))

    def show_trace(self, tr: Trajectory) -> None:
        """Draw the finished run's trace and orbit image, and frame the volume it swept."""
        if self.frame is None:
            return
        qs = tr.q[frames_of(tr, self.fps)[0]]  # as the recorded page samples the run
        trace = frame_path(self.robot, qs, self.frame)
        orbit = orbit_image(self.robot, tr, self.frame)
        swept = swept_points(self.robot, self.viz, self.geom, qs[:: max(1, len(qs) // 60)])
        draw_trace(self.vis, trace)
        draw_orbit_image(self.vis, orbit, self.radius)
        _aim(self.vis, frame_view(swept, trace, self._base))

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
