"""The frame triads of orientation and axis terms on the recorded page: the triad rides with the
constrained frame (its pose at every animation frame is the frame's placement), and what the
frame is held to (the target rotation, the world direction) is drawn at the frame's origin."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import umsgpack

from vddo.model import Robot
from vddo.sim.trajectory import Trajectory
from vddo.task import ConstraintMap
from vddo.task.orientation import FrameAxis, FrameOrientation
from vddo.task.terms import FramePosition, JointOffset


def _record(robot, cmap, qs, dt=0.05):
    from vddo.viz.meshcat_viz import draw_recording
    from vddo.viz.static_page import recorder

    tr = Trajectory(
        t=dt * np.arange(len(qs)),
        q=qs,
        v=np.gradient(qs, dt, axis=0),
        tau=np.zeros((len(qs) - 1, robot.nv)),
        meta={"dt": dt},
    )
    vis = recorder()
    draw_recording(vis, robot, tr, fps=20.0, cmap=cmap)
    return vis.window.tree


def _tracks(tree) -> dict[str, dict]:
    """path → {'.position': (F×3), '.quaternion': (F×4)} from the page's animation."""
    from meshcat.servers.tree import walk

    out: dict[str, dict] = {}
    for node in walk(tree):
        if node.animation is None:
            continue
        for entry in umsgpack.unpackb(node.animation)["animations"]:
            for tr in entry["clip"]["tracks"]:
                vals = np.array([k["value"] for k in tr["keys"]], float)
                out.setdefault(entry["path"], {})[tr["name"]] = vals
    return out


def test_the_triad_rides_with_the_frame_and_shows_its_targets(rng):
    robot = Robot.load("ur5")
    frame = robot.tip_frames()[0]
    fid = robot.frame_id(frame)
    R_t = pin.exp3(rng.normal(size=3))
    u = np.array([0.0, 0.6, -0.8])
    pos = [FramePosition(robot, frame, k) for k in range(3)]
    # two maps of m = n − 1 = 5 rows: orientation is term 02 of one, axis term 03 of the other
    cmap = ConstraintMap(robot, [*pos[:2], FrameOrientation(robot, frame, R_t)])
    cmap_axis = ConstraintMap(robot, [*pos, FrameAxis(robot, frame, u, "y")])
    q0 = pin.neutral(robot.model) + 0.3
    qs = q0 + np.outer(np.sin(np.linspace(0, 3, 30)), rng.normal(size=robot.nq))
    tracks = _tracks(_record(robot, cmap, qs))
    tracks_axis = _tracks(_record(robot, cmap_axis, qs))
    d = robot.model.createData()
    placements = []
    for q in qs:
        pin.framesForwardKinematics(robot.model, d, q)
        placements.append(d.oMf[fid].copy())
    p = np.array([M.translation for M in placements])
    # the recorder keeps the server's scene rules: paths are lower-cased, under /meshcat
    (ride,) = [k for k in tracks if k.endswith("overlay/triad/02/frame")]
    (held,) = [k for k in tracks if k.endswith("overlay/triad/02/held")]
    (along,) = [k for k in tracks_axis if k.endswith("overlay/triad/03/held")]
    assert np.abs(tracks[ride][".position"] - p).max() < 1e-9
    for qt, M in zip(tracks[ride][".quaternion"], placements, strict=True):
        R = pin.Quaternion(qt[3], *qt[:3]).toRotationMatrix()
        assert np.abs(R - M.rotation).max() < 1e-9
    assert np.abs(tracks[held][".position"] - p).max() < 1e-9
    for qt in tracks[held][".quaternion"]:  # the target, wherever the frame goes
        assert np.abs(pin.Quaternion(qt[3], *qt[:3]).toRotationMatrix() - R_t).max() < 1e-9
    assert np.abs(tracks_axis[along][".position"] - p).max() < 1e-9
    for qt in tracks_axis[along][".quaternion"]:  # the direction is drawn in world axes
        assert np.abs(pin.Quaternion(qt[3], *qt[:3]).toRotationMatrix() - np.eye(3)).max() < 1e-9


def test_no_triad_without_an_orientation_term():
    robot = Robot.load("ur5")
    frame = robot.tip_frames()[0]
    terms = [FramePosition(robot, frame, k) for k in range(3)]
    cmap = ConstraintMap(
        robot, terms + [JointOffset(robot, j) for j in ("shoulder_pan_joint", "wrist_3_joint")]
    )
    qs = pin.neutral(robot.model) + np.outer(np.linspace(0, 0.5, 10), np.ones(robot.nq))
    assert not [k for k in _tracks(_record(robot, cmap, qs)) if "triad" in k]
