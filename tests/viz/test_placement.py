"""Every visual is drawn where Pinocchio places it: the recorded page's commands (read back from
the in-process scene tree, vddo.viz.static_page) put each visual at
``updateGeometryPlacements``' oMg · diag(meshScale), in the still pose and in every animation
frame, within 1e-9; mesh files are drawn in their own frame at their COLLADA unit; and a
COLLADA file reaches the viewer with every one of its triangles, one material per mesh where the
viewer would otherwise drop a multi-material mesh (the UR5's wrists)."""

import re
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from vddo.model import Robot
from vddo.sim.trajectory import Trajectory

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
LOAD_KEYS = ("locked_joints", "fixed_base", "base_pose", "ee_frame", "q_default", "mimic")
NS = "{http://www.collada.org/2005/11/COLLADASchema}"


def _example_robots():
    seen = {}
    for f in sorted(EXAMPLES.glob("*.toml")):
        rt = tomllib.loads(f.read_text()).get("robot", {})
        kw = {k: rt[k] for k in LOAD_KEYS if k in rt}
        key = (rt["name"], repr(sorted(kw.items())))
        seen.setdefault(key, (rt["name"], kw))
    return list(seen.values())


# example-robot-data robots loaded by name, besides the examples' (talos' meshes are mirrored:
# meshScale (1, −1, 1))
BY_NAME = [
    ("ur5", {}),
    ("ur3", {}),
    ("panda", {}),
    ("talos", {"fixed_base": True}),
    ("solo12", {"fixed_base": True}),
    ("allegro_right_hand", {}),
]
NAMED = {n for n, _ in _example_robots()}
SLOW = {"baxter", "z1", "kinova"}  # 20–80 MB of meshes each
CASES = [
    pytest.param(n, kw, id=n, marks=[pytest.mark.slow] if n in SLOW else [])
    for n, kw in _example_robots() + [(n, kw) for n, kw in BY_NAME if n not in NAMED]
]


def _unpack(b):
    return umsgpack.unpackb(b)


def _node(tree, path):
    from meshcat.servers.tree import find_node

    return find_node(tree, [p for p in path.split("/") if p])


def _matrix(node) -> np.ndarray:
    if node.transform is None:
        return np.eye(4)
    return np.array(_unpack(node.transform)["matrix"], float).reshape(4, 4).T  # column-major


def _three_scale(T):
    """three.js' Matrix4.decompose: the columns' norms, the first negated if det < 0."""
    s = np.linalg.norm(T[:3, :3], axis=0)
    if np.linalg.det(T[:3, :3]) < 0:
        s[0] = -s[0]
    return s


def _compose(p, quat_xyzw, s):
    x, y, z, w = quat_xyzw
    R = pin.Quaternion(w, x, y, z).toRotationMatrix()
    T = np.eye(4)
    T[:3, :3] = R * s
    T[:3, 3] = p
    return T


def _dae_unit(text: str) -> float:
    u = ET.fromstring(text).find(f"{NS}asset/{NS}unit")
    return float(u.get("meter")) if u is not None and u.get("meter") else 1.0


def _short_run(robot, frames=4, seed=0):
    """A made-up motion: q_default and a few random configurations near it."""
    rng = np.random.default_rng(seed)
    q0 = robot.q_default
    qs = [q0] + [
        pin.integrate(robot.model, q0, 0.3 * rng.standard_normal(robot.nv)) for _ in range(frames)
    ]
    q = np.array(qs)
    dt = 0.1
    return Trajectory(
        t=dt * np.arange(len(q)),
        q=q,
        v=np.zeros((len(q), robot.nv)),
        tau=np.zeros((len(q) - 1, robot.nv)),
        meta={"dt": dt},
    )


@pytest.mark.parametrize("name, kw", CASES)
def test_every_visual_is_drawn_at_pinocchios_placement(name, kw):
    from vddo.viz.meshcat_viz import draw_recording
    from vddo.viz.static_page import recorder

    robot = Robot.load(name, **kw)
    tr = _short_run(robot)
    vis = recorder()
    draw_recording(vis, robot, tr, fps=10.0)  # one animation frame per sample
    tree = vis.window.tree
    geom = robot.visual_model()
    data, gdata = robot.model.createData(), pin.GeometryData(geom)
    root = _matrix(_node(tree, "/meshcat"))  # the view's shift of the whole scene
    anim = {a["path"]: a["clip"] for a in _unpack(tree.animation)["animations"]}
    checked = 0
    for i, obj in enumerate(geom.geometryObjects):
        path = f"/meshcat/{robot.name}/visuals/{obj.name}"
        parts = [p for p in path.split("/") if p]
        node = _node(tree, path)
        if node.object is None:  # Pinocchio could not load it (it warned): nothing drawn
            continue
        above = np.eye(4)  # the node's ancestors, from /meshcat (the view's shift) down
        for k in range(1, len(parts)):
            above = above @ _matrix(_node(tree, "/".join(parts[:k])))
        above = np.linalg.inv(root) @ above  # in the robot's world frame
        drawn = above @ _matrix(node)
        S = np.diag([*obj.meshScale, 1.0])
        pin.forwardKinematics(robot.model, data, tr.q[0])
        pin.updateGeometryPlacements(robot.model, data, geom, gdata)
        np.testing.assert_allclose(drawn, gdata.oMg[i].homogeneous @ S, atol=1e-9, err_msg=path)
        # the mesh in its own frame, at its unit (meshcat ignores the COLLADA unit by itself)
        o = _unpack(node.object)["object"]["object"]
        if obj.meshPath.lower().endswith(".dae") and o.get("type") == "_meshfile_object":
            M = np.array(o["matrix"], float).reshape(4, 4)
            want = np.diag([*(3 * [_dae_unit(o["data"])]), 1.0])
            np.testing.assert_allclose(M, want, atol=1e-12, err_msg=path)
        # every animation frame: position and quaternion tracks over the still pose's scale
        tracks = {t["name"]: t["keys"] for t in anim[path]["tracks"]}
        s0 = _three_scale(_matrix(node))
        for f, q in enumerate(tr.q):
            pin.forwardKinematics(robot.model, data, q)
            pin.updateGeometryPlacements(robot.model, data, geom, gdata)
            p = tracks[".position"][f]["value"]
            qt = tracks[".quaternion"][f]["value"]
            assert tracks[".position"][f]["time"] == f
            got = above @ _compose(p, qt, s0)
            np.testing.assert_allclose(got, gdata.oMg[i].homogeneous @ S, atol=1e-9, err_msg=path)
        checked += 1
    assert checked >= max(1, geom.ngeoms - len(robot.geometry_warnings)), (checked, geom.ngeoms)


def _triangles(text: str) -> dict[str, int]:
    """Triangle-block counts per material symbol over every instanced geometry of a file."""
    root = ET.fromstring(text)
    geoms = {g.get("id"): g for g in root.iter(f"{NS}geometry")}
    out: dict[str, int] = {}
    for inst in root.iter(f"{NS}instance_geometry"):
        g = geoms[inst.get("url").lstrip("#")]
        for block in g.find(f"{NS}mesh"):
            if block.tag in (f"{NS}triangles", f"{NS}polylist"):
                key = block.get("material", "")
                out[key] = out.get(key, 0) + int(block.get("count"))
    return out


def test_ur5_dae_files_reach_the_viewer_whole_one_material_per_mesh():
    """The UR5's wrist1.dae holds two meshes, one of them with two materials: meshcat's viewer
    merged them into groups and drew nothing of the two-material one (the floating wrists).
    The page's copy keeps every triangle, each mesh with one material."""
    from vddo.viz.scene import viewer
    from vddo.viz.static_page import recorder

    robot = Robot.load("ur5")
    vis = recorder()
    viewer(robot, vis)
    geom = robot.visual_model()
    split = 0
    for obj in geom.geometryObjects:
        node = _node(vis.window.tree, f"/meshcat/ur5/visuals/{obj.name}")
        sent = _unpack(node.object)["object"]["object"]["data"]
        original = Path(obj.meshPath).read_text()
        assert _triangles(sent) == _triangles(original), obj.name
        root = ET.fromstring(sent)
        n_inst = len(list(root.iter(f"{NS}instance_geometry")))
        for g in root.iter(f"{NS}geometry"):
            blocks = [b for b in g.find(f"{NS}mesh") if b.tag.endswith(("triangles", "polylist"))]
            assert n_inst == 1 or len(blocks) <= 1, (obj.name, g.get("id"), len(blocks))
        split += sent != original
        assert re.search(r"<triangles|<polylist", sent)
    assert split >= 4  # shoulder, upper arm, wrist 1 and wrist 2 had such meshes
