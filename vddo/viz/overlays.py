"""What a run is about, drawn beside the robot: the moving tip's trace (a thin line, whole), its
trail (a tube that grows with the animation), the desired orbit's image in space (the tip's path
over the run's last period: where a converged run keeps going round) and the constraint set
where it is geometric (a line or a point).

Tubes, not lines: browsers draw WebGL lines one pixel wide whatever their ``linewidth``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vddo.task.orientation import FrameAxis, FrameOrientation
from vddo.task.terms import FramePosition

TRACE = 0x1F77B4  # the actual motion: blue
ORBIT = 0xD62728  # the desired orbit's image: red dashes, wider than the trail
CONSTRAINT = 0x2CA02C  # the constraint set: green
AXES = (0xE41A1C, 0x4DAF4A, 0x377EB8)  # a frame triad's x, y, z: red, green, blue


def traced_frame(robot) -> str | None:
    """The frame whose path the page draws: ``[robot] ee_frame`` where one is named, else the
    tip of the robot's longest chain (:meth:`Robot.tip_frames`, as frame-less constraint terms
    use); None for a robot without frames."""
    if robot.ee_frame:
        return robot.ee_frame
    tips = robot.tip_frames()
    return tips[0] if tips else None


def frame_path(robot, qs: np.ndarray, frame: str) -> np.ndarray:
    """World positions [m] (N×3) of ``frame`` at each configuration of ``qs`` (N×nq)."""
    m, d = robot.model, robot.model.createData()
    fid = robot.frame_id(frame)
    out = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(m, d, q)
        out[k] = d.oMf[fid].translation
    return out


def last_period(q: np.ndarray, v: np.ndarray, min_fraction: float = 0.02, tol: float = 0.05):
    """(start, end) sample indices of the run's last period, or None where the run does not
    come back to its final state (not periodic, or shorter than about one period).

    The state is z = (q/σ_q, v/σ_v), σ the largest spread of a position (a velocity) over the
    second half of the run (a joint held still weighs nothing); d(j) = |z_end − z_(end−j)|.
    The period is the first lag j at which d, having risen above half its largest value over
    that half, falls back to a local minimum below ``tol`` × that value; lags under
    ``min_fraction`` of the run are ignored (a slow drift is no period)."""
    q, v = np.asarray(q, float), np.asarray(v, float)
    n = len(q)
    if n < 8:
        return None
    half = n // 2
    sq, sv = float(np.ptp(q[half:], axis=0).max()), float(np.ptp(v[half:], axis=0).max())
    if sq <= 1e-12 and sv <= 1e-12:
        return None
    zs = np.hstack([q / max(sq, 1e-12), v / max(sv, 1e-12)])
    d = np.linalg.norm(zs[::-1] - zs[-1], axis=1)  # d[j]: lag j back from the end
    top = float(d[: n - half].max())  # over the lags within the second half of the run
    risen = np.nonzero(d[: n - half] > 0.5 * top)[0]
    if top <= 0 or not len(risen):
        return None
    j0 = max(int(risen[0]), int(min_fraction * n))
    for j in range(j0 + 1, n - 1):
        if d[j] <= d[j - 1] and d[j] <= d[j + 1] and d[j] < tol * top:
            return n - 1 - j, n - 1
    return None


def tube_rings(points: np.ndarray, radius: float, sides: int = 6) -> np.ndarray:
    """The rings (N×sides×3) of a tube of ``radius`` [m] along the polyline ``points`` (N×3):
    ring k of ``sides`` points around points[k], across the local direction, carried along by
    parallel transport (no twist)."""
    p = np.asarray(points, float)
    t = np.gradient(p, axis=0) if len(p) > 1 else np.zeros((1, 3))
    ok = np.linalg.norm(t, axis=1) > 1e-12
    if not ok.any():  # the tip stood still: any direction draws the (zero-length) tube
        t[:], ok[:] = [1.0, 0.0, 0.0], True
    # where it paused, the last direction it had (before its first move, the first one)
    src = np.maximum.accumulate(np.where(ok, np.arange(len(p)), -1))
    t = t[np.where(src >= 0, src, int(np.argmax(ok)))]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    a = np.cross(t[0], [0.0, 0.0, 1.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(t[0], [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    ang = 2 * np.pi * np.arange(sides) / sides
    c, sn = np.cos(ang)[:, None], np.sin(ang)[:, None]
    A = np.empty((len(p), 3))  # the transported normal at each point (sequential: a loop)
    for k in range(len(p)):
        a = a - (a @ t[k]) * t[k]
        na = np.linalg.norm(a)
        a = a / na if na > 1e-9 else np.cross(t[k], [0.0, 1.0, 0.0])
        A[k] = a
    # the rings from the normals at once: the same arithmetic per point as one at a time
    return p[:, None, :] + radius * (c * A[:, None, :] + sn * np.cross(t, A)[:, None, :])


def tube_faces(rings: int, sides: int = 6) -> np.ndarray:
    """The triangles (2·sides·(rings − 1)×3 vertex indices) joining consecutive rings."""
    i = np.arange(rings - 1)[:, None] * sides
    j = np.arange(sides)[None, :]
    j1 = (j + 1) % sides
    quads = np.stack([i + j, i + sides + j, i + sides + j1, i + j1], axis=-1).reshape(-1, 4)
    return np.vstack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def tube(points: np.ndarray, radius: float, sides: int = 6):
    """(vertices (N·sides×3), faces) of a tube of ``radius`` [m] along the polyline ``points``
    (N×3) (:func:`tube_rings`, :func:`tube_faces`)."""
    rings = tube_rings(points, radius, sides)
    return rings.reshape(-1, 3), tube_faces(len(rings), sides)


def _tube_object(points, radius, color, opacity=1.0):
    import meshcat.geometry as g

    v, f = tube(points, radius)
    # unlit: a tube reads as a thick line of one colour from every side
    mat = g.MeshBasicMaterial(color=color, transparent=opacity < 1.0, opacity=opacity)
    return g.TriangularMeshGeometry(v, f), mat


def draw_trace(vis, trace: np.ndarray | None) -> None:
    """The whole trace as a thin line (one pixel): where the trail will go."""
    import meshcat.geometry as g

    if trace is None or len(trace) < 2:
        return
    vis["overlay/ee_trace"].set_object(
        g.Line(
            g.PointsGeometry(trace.T.astype(np.float32)),
            g.LineBasicMaterial(color=0x9EC9E8),
        )
    )


def draw_trail(vis, trace: np.ndarray, frames: np.ndarray, radius: float, tracks, pieces=120):
    """The trail: the trace cut into up to ``pieces`` tubes, each shown by ``tracks``
    (:class:`vddo.viz.scene.Tracks`) from the animation frame its last point is reached at;
    ``frames`` (N) the animation frame of each trace point."""
    import meshcat.geometry as g

    if trace is None or len(trace) < 2:
        return
    cuts = np.unique(np.linspace(0, len(trace) - 1, min(pieces, len(trace) - 1) + 1).round())
    cuts = cuts.astype(int)
    # one tube along the whole trace, cut at ring boundaries: the pieces join without a seam
    rings = tube_rings(trace, radius)
    mat = g.MeshBasicMaterial(color=TRACE)
    for k in range(len(cuts) - 1):
        a, b = cuts[k], cuts[k + 1]
        node = vis[f"overlay/trail/{k:03d}"]
        geom = g.TriangularMeshGeometry(rings[a : b + 1].reshape(-1, 3), tube_faces(b - a + 1))
        node.set_object(geom, mat)
        if tracks is not None:
            tracks.visible(node.path.lower(), int(frames[b]))


def dashes(path: np.ndarray, n: int = 20, duty: float = 0.3) -> list[np.ndarray]:
    """The closed polyline ``path`` (P×3) cut by arc length into n equal pieces, the first
    ``duty`` of each kept (n dashes, each at least two points; short, so that a path that comes
    back over itself, a to-and-fro motion, still leaves gaps)."""
    p = np.vstack([path, path[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] <= 0:
        return []
    starts = np.linspace(0.0, s[-1], n + 1)[:-1]
    out = []
    for a, b in zip(starts, starts + duty * s[-1] / n, strict=True):
        inner = (s > a) & (s < b)
        ends = [np.array([np.interp(x, s, p[:, k]) for k in range(3)]) for x in (a, b)]
        out.append(np.vstack([ends[0], p[inner], ends[1]]))
    return out


def draw_orbit_image(vis, path: np.ndarray | None, radius: float) -> None:
    """The tip's path over the last period, closed, as a dashed tube wider than the trail: where
    the run has converged the trail runs through it, seen between the dashes."""
    import meshcat.geometry as g

    if path is None or len(path) < 3:
        return
    parts = [tube(d, 1.7 * radius) for d in dashes(path)]
    if not parts:
        return
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    verts = np.vstack([v for v, _ in parts])
    faces = np.vstack([f + o for (_, f), o in zip(parts, offsets, strict=True)])
    vis["overlay/orbit_image"].set_object(
        g.TriangularMeshGeometry(verts, faces), g.MeshBasicMaterial(color=ORBIT)
    )


def geometric_set(cmap, frame: str | None):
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
        return ("line", p, np.eye(3)[free])
    return None


def draw_constraint(vis, gset, span: tuple[np.ndarray, np.ndarray], radius: float) -> None:
    """The constraint set: its line across the box ``span`` (lo, hi) [m] (widened by half its
    size) as a thin tube, or its point as a small sphere."""
    import meshcat.geometry as g

    if gset is None:
        return
    if gset[0] == "line":
        p, d = gset[1], gset[2]
        lo, hi = span
        pad = 0.5 * (hi - lo) + 0.05
        k = int(np.argmax(np.abs(d)))
        s0, s1 = (lo[k] - pad[k] - p[k]) / d[k], (hi[k] + pad[k] - p[k]) / d[k]
        pts = np.stack([p + s0 * d, p + s1 * d])
        vis["overlay/constraint"].set_object(*_tube_object(pts, 0.6 * radius, CONSTRAINT))
    else:
        vis["overlay/constraint"].set_object(
            g.Sphere(4 * radius), g.MeshLambertMaterial(color=CONSTRAINT)
        )
        vis["overlay/constraint"].set_transform(pin.SE3(np.eye(3), gset[1]).homogeneous)


def oriented_frames(cmap) -> list[tuple[int, str, np.ndarray | None, np.ndarray | None]]:
    """The frames an ``orientation`` or ``axis`` term constrains: (frame id, node name, target
    rotation (3×3) or None, (frame axis b, world direction u) or None), one per term."""
    out: list[tuple[int, str, np.ndarray | None, np.ndarray | None]] = []
    for k, t in enumerate(cmap.terms if cmap is not None else ()):
        if isinstance(t, FrameOrientation):
            out.append((t.fid, f"{k:02d}", t.target, None))
        elif isinstance(t, FrameAxis):
            out.append((t.fid, f"{k:02d}", None, np.stack([t.b, t.direction])))
    return out


def _triad(node, length: float, radius: float, opacity: float = 1.0) -> None:
    for i, c in enumerate(AXES):
        pts = np.stack([np.zeros(3), length * np.eye(3)[i]])
        node["xyz"[i]].set_object(*_tube_object(pts, radius, c, opacity))


def draw_triads(vis, robot, cmap, qs: np.ndarray, frames, length: float, radius: float, tracks):
    """For each orientation or axis term, the constrained frame's triad (x red, y green, z blue,
    ``length`` [m]) riding with the frame through the animation (``frames``: the animation frame
    of each configuration of ``qs``), and what it is held to, faint, at the frame's origin: the
    target triad (``orientation``), or the world direction its axis keeps (``axis``). Where the
    constraint holds, the two coincide."""
    terms = oriented_frames(cmap)
    if not terms:
        return
    m, d = robot.model, robot.model.createData()
    poses: dict[int, np.ndarray] = {}
    for fid in {t[0] for t in terms}:
        Ts = np.empty((len(qs), 4, 4))
        for k, q in enumerate(qs):
            pin.framesForwardKinematics(m, d, q)
            Ts[k] = d.oMf[fid].homogeneous
        poses[fid] = Ts
    for fid, name, R_t, axis in terms:
        Ts = poses[fid]
        node = vis[f"overlay/triad/{name}/frame"]
        _triad(node, length, radius)
        held = vis[f"overlay/triad/{name}/held"]
        Th = Ts.copy()
        if R_t is not None:
            _triad(held, length, 1.6 * radius, opacity=0.35)
            Th[:, :3, :3] = R_t
        else:
            u = axis[1]
            pts = np.stack([np.zeros(3), 1.4 * length * u])
            held.set_object(
                *_tube_object(pts, 1.6 * radius, AXES["xyz".index(_axis_name(axis[0]))], 0.35)
            )
            Th[:, :3, :3] = np.eye(3)
        for n, T in ((node, Ts), (held, Th)):
            n.set_transform(T[0])
            if tracks is not None:
                tracks.pose(n.path.lower(), frames, T)


def _axis_name(b: np.ndarray) -> str:
    """'x', 'y' or 'z': the frame axis a unit vector b is (the nearest one)."""
    return "xyz"[int(np.argmax(np.abs(b)))]
