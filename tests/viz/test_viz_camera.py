"""The camera frames the motion: aimed at the centre of the swept volume, looking across the
plane the moving tip travels in (a motion along y is seen from a direction ⟂ y, not end-on), a
little from above, at a distance the swept volume sets (a small hand is seen from close by); in
the recorded page and in the live view alike. Read back from the page's commands."""

import base64
import re

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from vddo.model import Robot
from vddo.sim.trajectory import Trajectory
from vddo.viz.framing import ELEVATION_DEG, frame_view

# a cart on a rail along y carrying a 0.3 m mast: its tip moves along a horizontal line in y
RAIL_Y = """<?xml version="1.0"?>
<robot name="rail_y">
  <link name="world_link"/>
  <link name="cart">
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><box size="0.1 0.1 0.05"/></geometry></visual>
    <visual><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.01" length="0.3"/></geometry>
    </visual>
  </link>
  <link name="tip"/>
  <joint name="slide" type="prismatic">
    <parent link="world_link"/><child link="cart"/><origin xyz="0.2 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="100" velocity="10"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="cart"/><child link="tip"/><origin xyz="0 0 0.3"/>
  </joint>
</robot>
"""


def _trajectory(robot, qs, dt=0.05):
    q = np.asarray(qs, float)
    return Trajectory(
        t=dt * np.arange(len(q)),
        q=q,
        v=np.gradient(q, dt, axis=0),
        tau=np.zeros((len(q) - 1, robot.nv)),
        meta={"dt": dt},
    )


def _camera(tree):
    """(centre, camera position) in the robot's world frame [m], from the page's commands: the
    scene's shift (−centre on /meshcat) and the camera's position in its y-up rig."""
    from meshcat.servers.tree import find_node

    shift = umsgpack.unpackb(find_node(tree, ["meshcat"]).transform)["matrix"]
    centre = -np.array(shift, float).reshape(4, 4).T[:3, 3]
    node = find_node(tree, ["Cameras", "default", "rotated", "<object>"])
    props = [umsgpack.unpackb(p) for p in node.properties]
    x, y, z = [p["value"] for p in props if p["property"] == "position"][-1]
    return centre, centre + np.array([x, -z, y])


def _record(robot, tr):
    from vddo.viz.meshcat_viz import draw_recording
    from vddo.viz.static_page import recorder

    vis = recorder()
    draw_recording(vis, robot, tr, fps=20.0)
    return vis.window.tree


def test_a_motion_along_y_is_seen_across_not_end_on(tmp_path):
    urdf = tmp_path / "rail_y.urdf"
    urdf.write_text(RAIL_Y)
    robot = Robot.load(urdf)
    assert robot.ee_frame is None  # the traced frame is the chain's tip
    s = np.linspace(0, 2 * np.pi, 60)
    tr = _trajectory(robot, 0.4 * np.sin(s)[:, None])
    centre, cam = _camera(_record(robot, tr))
    d = (cam - centre) / np.linalg.norm(cam - centre)
    assert abs(d[1]) < 1e-6, d  # ⟂ y: the line runs across the view
    elevation = np.degrees(np.arcsin(d[2]))
    assert ELEVATION_DEG[0] - 1e-6 <= elevation <= ELEVATION_DEG[1] + 1e-6, elevation
    # aimed at the middle of the swept volume: the rail's middle, half the mast's height
    np.testing.assert_allclose(centre[:2], [0.2, 0.0], atol=0.06)
    assert 0.0 < centre[2] < 0.45
    # the whole line (±0.4 m) and the mast fit in the 75° view from there
    D = np.linalg.norm(cam - centre)
    assert 0.4 < D < 2.0, D


def _extent_and_distance(name, scale):
    robot = Robot.load(name)
    rng = np.random.default_rng(1)
    dq = scale * rng.standard_normal(robot.nv)
    qs = [
        pin.integrate(robot.model, robot.q_default, a * dq) for a in np.sin(np.linspace(0, 6, 40))
    ]
    tr = _trajectory(robot, qs)
    centre, cam = _camera(_record(robot, tr))
    d = robot.model.createData()
    pts = []
    for q in qs:
        pin.framesForwardKinematics(robot.model, d, q)
        pts += [f.translation.copy() for f in d.oMf]
    pts = np.array(pts)
    extent = float(np.linalg.norm(np.ptp(pts, axis=0)))
    return extent, float(np.linalg.norm(cam - centre))


def test_a_small_hand_is_seen_from_close_by():
    """No minimum radius: the Allegro hand (≈ 0.25 m) is framed from a quarter of the UR10's
    (≈ 1.5 m) distance, in proportion to their sizes."""
    e_hand, d_hand = _extent_and_distance("allegro_right_hand", 0.3)
    e_arm, d_arm = _extent_and_distance("ur10", 0.3)
    assert e_hand < 0.35 and e_arm > 1.0, (e_hand, e_arm)
    assert d_hand < 0.6, d_hand  # the old 0.5 m minimum radius put the camera 1.4 m away
    ratio = (d_hand / e_hand) / (d_arm / e_arm)
    assert 0.5 < ratio < 2.0, (d_hand, e_hand, d_arm, e_arm)


def test_frame_view_sees_a_planar_motion_face_on():
    """A tip on a circle in a tilted plane: the view direction is that plane's normal (its
    elevation within the allowed range) and every point is inside the field of view."""
    rng = np.random.default_rng(0)
    n = np.array([0.0, -np.cos(0.5), np.sin(0.5)])  # 29° above the horizontal
    a = np.cross(n, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    s = np.linspace(0, 2 * np.pi, 100)
    tip = 0.3 * (np.outer(np.cos(s), a) + np.outer(np.sin(s), b)) + [0.5, 0.0, 0.6]
    swept = np.vstack([tip, rng.uniform(-0.1, 0.1, (50, 3)) + np.array([0.0, 0.0, 0.3])])
    v = frame_view(swept, tip)
    assert abs(abs(v.direction @ n) - 1.0) < 1e-9
    assert v.direction[2] > 0  # from above
    cam = v.position
    fwd = (v.centre - cam) / np.linalg.norm(v.centre - cam)
    ang = np.degrees(np.arccos(((swept - cam) @ fwd) / np.linalg.norm(swept - cam, axis=1)))
    assert ang.max() < 37.5  # half of meshcat's 75° field of view


@pytest.fixture
def server():
    from vddo.viz.meshcat_viz import start_server

    proc, zmq_url, _ = start_server()
    yield zmq_url
    proc.kill()
    proc.wait()


def _page_camera(html):
    """(centre, camera position) from a page's packed commands (the last of each kind)."""
    centre = cam = None
    for b64 in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html):
        c = umsgpack.unpackb(base64.b64decode(b64))
        if c["type"] == "set_transform" and c["path"] == "/meshcat":
            centre = -np.array(c["matrix"], float).reshape(4, 4).T[:3, 3]
        if c["type"] == "set_property" and c["path"].endswith("rotated/<object>"):
            x, y, z = c["value"]
            cam = np.array([x, -z, y])
    return centre, centre + cam


def test_the_live_view_frames_the_motion_as_the_page_does(tmp_path, server):
    from vddo.viz.meshcat_viz import LiveViewer

    urdf = tmp_path / "rail_y.urdf"
    urdf.write_text(RAIL_Y)
    robot = Robot.load(urdf)
    s = np.linspace(0, 2 * np.pi, 60)
    tr = _trajectory(robot, 0.4 * np.sin(s)[:, None])
    lv = LiveViewer(robot, tr.q[0], 0.05, fps=20.0, speed=50.0, zmq_url=server)
    try:
        for k in range(len(tr.q)):
            lv.observe(float(tr.t[k]), tr.q[k])
        grown = _page_camera(lv.vis.static_html())
        lv.show_trace(tr)
        final = _page_camera(lv.vis.static_html())
    finally:
        lv.close()
    page = _camera(_record(robot, tr))
    for centre, cam in (grown, final):
        d = (cam - centre) / np.linalg.norm(cam - centre)
        assert abs(d[1]) < 1e-6, d  # re-framed while the tip ran along y: seen across
    np.testing.assert_allclose(final[0], page[0], atol=1e-9)
    np.testing.assert_allclose(final[1], page[1], atol=1e-9)
