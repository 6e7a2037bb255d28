"""The recorded page: meshcat's static page built in this process (no server, no socket), equal to
the stock server's; and the meshes it may carry: only files inside the URDF's package or the
package folders, and only real meshes, checked before the run."""

import base64
import contextlib
import io
import re
import socket
import subprocess
import uuid

import numpy as np
import pytest
import zmq

from vddo import scenario
from vddo.model import Robot, urdf_dir

SPIRIC = "planar3_joint_spiric"


@pytest.fixture
def fixed_uuids(monkeypatch):
    """meshcat names every geometry and material with uuid1(): counted from 0 again by each
    call of the returned reset, so two builds of one scene give the same bytes."""
    count = iter(())

    def reset():
        nonlocal count
        count = iter(range(1, 1 << 30))

    reset()
    monkeypatch.setattr(uuid, "uuid1", lambda *a, **k: uuid.UUID(int=next(count)))
    return reset


@pytest.fixture(scope="module")
def stock_server():
    """meshcat's own server (zmqserver.main, bound to 127.0.0.1 by vddo.viz.meshcat_server): the
    reference for the page."""
    from vddo.viz.meshcat_viz import start_server

    proc, zmq_url, _ = start_server()
    yield zmq_url
    proc.kill()
    proc.wait()


def _stock_visualizer(zmq_url):
    import meshcat
    from meshcat.commands import Delete
    from meshcat.path import Path

    with contextlib.redirect_stdout(io.StringIO()):
        vis = meshcat.Visualizer(zmq_url=zmq_url)
    vis.window.send(Delete(Path(())))  # the server's scene starts empty, as a recorder's does
    return vis


def _short_run():
    sc = scenario.load(SPIRIC)
    return sc, sc.run(t_final=0.2)


def test_page_is_the_stock_servers_page_byte_for_byte(tmp_path, fixed_uuids, stock_server):
    from vddo.viz.meshcat_viz import draw_recording, record_html

    sc, tr = _short_run()
    record_html(sc.robot, tr, tmp_path / "warm.html")  # modules that make a uuid on import
    fixed_uuids()
    ours = record_html(sc.robot, tr, tmp_path / "rec.html", cmap=sc.cmap).read_bytes()
    fixed_uuids()
    vis = _stock_visualizer(stock_server)
    draw_recording(vis, sc.robot, tr, cmap=sc.cmap)
    ref = vis.static_html().encode("utf-8")
    vis.window.zmq_socket.close()
    assert len(ours) > 100_000 and ours.count(b'fetch("data:application/octet-binary;base64,') > 10
    assert ours == ref


def test_scene_tree_rules_match_the_server(fixed_uuids, stock_server):
    """Replaced transforms, appended properties, set_object dropping properties, deleted
    subtrees and a reset of the whole scene, as the server keeps them."""
    import meshcat.geometry as g
    from meshcat.commands import Delete
    from meshcat.path import Path

    from vddo.viz.static_page import recorder

    def draw(vis):
        T = np.eye(4)
        vis["junk"].set_object(g.Box([1, 1, 1]))
        vis.window.send(Delete(Path(())))  # everything so far is gone
        for k in range(3):
            T[0, 3] = k
            vis["a/b"].set_transform(T)  # only the last one stays
        vis["a/b"].set_property("visible", False)
        vis["a/b"].set_property("visible", True)  # appended: both stay
        vis["a/c"].set_object(g.Sphere(0.1))
        vis["a/c"].set_property("opacity", 0.5)  # dropped by the next set_object
        vis["a/c"].set_object(g.Sphere(0.2))
        vis["a/d/e"].set_object(g.Box([0.1, 0.2, 0.3]))
        vis["a/d"].delete()  # with its child
        vis["z"].set_transform(T)
        return vis.static_html()

    fixed_uuids()
    ours = draw(recorder())
    fixed_uuids()
    vis = _stock_visualizer(stock_server)
    ref = draw(vis)
    vis.window.zmq_socket.close()
    assert ours.count('fetch("data:application/octet-binary;base64,') == 5
    assert ours == ref


class _Opened(AssertionError):
    pass


@pytest.fixture
def no_sockets(monkeypatch):
    """Any socket bound, listened on or connected, any ZeroMQ socket and any subprocess (meshcat
    starts its server as one) raises."""

    def refuse(what):
        def f(*a, **k):
            raise _Opened(f"{what} while the page was written")

        return f

    for name in ("bind", "listen", "connect", "connect_ex"):
        monkeypatch.setattr(socket.socket, name, refuse(f"socket.{name}"))
    monkeypatch.setattr(zmq.Context, "socket", refuse("zmq.Context.socket"))
    monkeypatch.setattr(subprocess.Popen, "__init__", refuse("a subprocess"))


def test_no_socket_is_opened_while_the_page_is_written(tmp_path, no_sockets):
    import meshcat

    from vddo.viz.meshcat_viz import record_html

    sc, tr = _short_run()
    page = record_html(sc.robot, tr, tmp_path / "rec.html", cmap=sc.cmap)
    assert page.stat().st_size > 100_000
    # the guard bites: meshcat's own way to a static page starts a server, and fails here
    with pytest.raises(_Opened, match="subprocess"):
        meshcat.Visualizer()
    with pytest.raises(_Opened, match="zmq"):
        meshcat.Visualizer(zmq_url="tcp://127.0.0.1:1")


# ---------------------------------------------------------------------------- meshes

STL = (
    "solid {name}\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\n"
    "endloop\nendfacet\nendsolid {name}\n"
)


def _arm(where, meshes):
    """planar_3dof with a visual mesh on link1, link2 and link3 (``meshes``: their filenames)."""
    s = (urdf_dir() / "planar_3dof.urdf").read_text()
    for link, fn in zip(("link1", "link2", "link3"), meshes, strict=False):
        s = s.replace(
            f'<link name="{link}">',
            f'<link name="{link}">\n    <visual><geometry><mesh filename="{fn}"/>'
            "</geometry></visual>",
            1,
        )
    where.parent.mkdir(parents=True, exist_ok=True)
    where.write_text(s)
    return where


def _payloads(html: str) -> bytes:
    """Every command of the page, decoded (the page carries them base64-encoded)."""
    found = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return b"".join(base64.b64decode(x) for x in found)


def _page(robot, tmp_path):
    from vddo.sim.trajectory import Trajectory
    from vddo.viz.meshcat_viz import record_html

    q = np.tile(robot.q_default, (3, 1))
    z = np.zeros_like(q)
    tr = Trajectory(t=np.array([0.0, 0.1, 0.2]), q=q, v=z, tau=z, meta={"dt": 0.1})
    return record_html(robot, tr, tmp_path / "rec.html").read_text()


def test_mesh_outside_its_package_is_a_box_and_never_embedded(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    pkg = tmp_path / "armpkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package><name>armpkg</name></package>")
    (pkg / "meshes" / "inside.stl").write_text(STL.format(name="INSIDE_MARK"))
    (tmp_path / "outside").mkdir()
    secret = tmp_path / "outside" / "secret.stl"
    secret.write_text(STL.format(name="SECRET_MARK"))  # a real mesh: only its place forbids it
    (tmp_path / "other").mkdir()  # a folder that is no package: package:// cannot reach into it
    (tmp_path / "other" / "secret.stl").write_text(STL.format(name="OTHER_MARK"))
    urdf = _arm(
        pkg / "urdf" / "arm.urdf",
        [
            "../../outside/secret.stl",  # climbs out of the package
            "package://armpkg/../outside/secret.stl",
            "package://other/secret.stl",
        ],
    )
    robot = Robot.load(urdf)
    warns = robot.check_meshes()
    assert len(warns) == 3 and all("drawn as a plain box" in w for w in warns), warns
    assert "outside the URDF's package" in warns[0] and str(pkg) in warns[0]
    assert "outside its package folder" in warns[1]
    assert "not found" in warns[2]
    data = _payloads(_page(robot, tmp_path))
    assert b"SECRET_MARK" not in data and b"OTHER_MARK" not in data
    # an absolute path and /etc/passwd reached by climbing: boxes, and not in the page either
    urdf2 = _arm(pkg / "urdf" / "arm2.urdf", [str(secret), "../" * 30 + "etc/passwd"])
    robot2 = Robot.load(urdf2)
    warns2 = robot2.check_meshes()
    assert len(warns2) == 2 and all("outside the URDF's package" in w for w in warns2), warns2
    data2 = _payloads(_page(robot2, tmp_path))
    assert b"SECRET_MARK" not in data2 and b"root:" not in data2
    # however the element is written: a '>' in another attribute, an entity, a closing tag
    s = (
        (urdf_dir() / "planar_3dof.urdf")
        .read_text()
        .replace(
            '<link name="link1">',
            '<link name="link1"><visual><geometry><mesh note=">" filename="&#46;./../outside/'
            'secret.stl"></mesh></geometry></visual>',
            1,
        )
    )
    (pkg / "urdf" / "arm4.urdf").write_text(s)
    robot4 = Robot.load(pkg / "urdf" / "arm4.urdf")
    assert "outside the URDF's package" in " ".join(robot4.check_meshes())
    assert b"SECRET_MARK" not in _payloads(_page(robot4, tmp_path))
    # the control: inside its package, or in package_dirs, the same kind of file is embedded
    urdf3 = _arm(pkg / "urdf" / "arm3.urdf", ["../meshes/inside.stl", str(secret)])
    robot3 = Robot.load(urdf3, package_dirs=[tmp_path / "outside"])
    assert robot3.check_meshes() == []
    data3 = _payloads(_page(robot3, tmp_path))
    assert b"INSIDE_MARK" in data3 and b"SECRET_MARK" in data3


def test_a_dae_texture_outside_the_meshs_folder_is_a_box(tmp_path):
    dae = (
        '<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" '
        'version="1.4.1"><library_images><image id="t"><init_from>{tex}</init_from></image>'
        '</library_images><library_geometries><geometry id="g"><mesh><source id="p">'
        '<float_array id="pa" count="9">0 0 0 0.1 0 0 0 0.1 0</float_array><technique_common>'
        '<accessor source="#pa" count="3" stride="3"><param name="X" type="float"/>'
        '<param name="Y" type="float"/><param name="Z" type="float"/></accessor>'
        '</technique_common></source><vertices id="v"><input semantic="POSITION" source="#p"/>'
        '</vertices><triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/>'
        "<p>0 1 2</p></triangles></mesh></geometry></library_geometries>"
        '<library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/>'
        '</node></visual_scene></library_visual_scenes><scene><instance_visual_scene url="#s"/>'
        "</scene></COLLADA>"
    )
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "ok.dae").write_text(dae.format(tex="tex.png"))
    (tmp_path / "m" / "bad.dae").write_text(dae.format(tex="../../../../etc/passwd"))
    robot = Robot.load(_arm(tmp_path / "arm.urdf", ["m/ok.dae", "m/bad.dae"]))
    warns = robot.check_meshes()
    assert len(warns) == 1 and "m/bad.dae" in warns[0] and "texture" in warns[0], warns


def test_a_file_that_is_no_mesh_is_a_box_found_before_the_run(tmp_path):
    """A text file named .stl, a Git LFS pointer named .dae and an OBJ without vertices: each a
    warning from check_meshes (before any simulation) and a box; the run and its page follow."""
    import coal

    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "text.stl").write_text("this is not a mesh\n" * 10)
    lfs = "version https://git-lfs.github.com/spec/v1\noid sha256:{}\nsize 12345\n".format("0" * 64)
    (tmp_path / "meshes" / "pointer.dae").write_text(lfs)
    (tmp_path / "meshes" / "empty.obj").write_text("# no vertices\n")
    urdf = _arm(
        tmp_path / "arm.urdf", ["meshes/text.stl", "meshes/pointer.dae", "meshes/empty.obj"]
    )
    text = (scenario.examples_dir() / f"{SPIRIC}.toml").read_text()
    (tmp_path / "s.toml").write_text(text.replace('name = "planar_3dof"', 'urdf = "arm.urdf"'))
    sc = scenario.load(tmp_path / "s.toml")
    warns = sc.robot.check_meshes()  # nothing has run yet
    assert len(warns) == 3, warns
    assert "text.stl" in warns[0] and "is not a mesh" in warns[0]
    assert "pointer.dae" in warns[1] and "Git LFS pointer" in warns[1]
    assert "empty.obj" in warns[2] and "is not a mesh" in warns[2]
    geom = sc.robot.visual_model()
    boxes = [o.name for o in geom.geometryObjects if isinstance(o.geometry, coal.Box)]
    assert len(boxes) == 4  # the base's own box and the three stand-ins
    tr = sc.run(t_final=0.2)
    from vddo.viz.meshcat_viz import record_html

    page = record_html(sc.robot, tr, tmp_path / "rec.html", cmap=sc.cmap)
    assert page.stat().st_size > 100_000
    assert b"this is not a mesh" not in _payloads(page.read_text())
    # files that pass the quick look (an STL starting with 'solid', an OBJ with vertices and no
    # face) are loaded: Pinocchio's loader refuses them, and they are boxes too
    (tmp_path / "meshes" / "solid.stl").write_text("solid but no STL follows\njust words\n")
    (tmp_path / "meshes" / "points.obj").write_text("v 0 0 0\nv 1 0 0\n")
    (tmp_path / "meshes" / "ok.stl").write_text(STL.format(name="OK_MARK"))
    fake = Robot.load(
        _arm(tmp_path / "fake.urdf", ["meshes/solid.stl", "meshes/points.obj", "meshes/ok.stl"])
    )
    warns = fake.check_meshes()
    assert len(warns) == 2 and "solid.stl" in warns[0] and "points.obj" in warns[1], warns
    assert all("is not a mesh (Could not load resource" in w for w in warns), warns
    assert b"OK_MARK" in _payloads(_page(fake, tmp_path))
    # a real mesh in the same place is loaded, not boxed
    (tmp_path / "meshes" / "text.stl").write_text(STL.format(name="REAL"))
    again = Robot.load(urdf)
    assert len(again.check_meshes()) == 2
    assert b"REAL" in _payloads(_page(again, tmp_path))


def _commands(html: str) -> list:
    import umsgpack

    b64 = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in b64]


def _filled(x, table):
    """The page's blob references replaced by their payloads, as its script does in the viewer."""
    if isinstance(x, str) and x.startswith("\x00vddo-blob:"):
        return table[int(x[len("\x00vddo-blob:") :])]
    if isinstance(x, dict):
        return {k: _filled(v, table) for k, v in x.items()}
    if isinstance(x, list):
        return [_filled(v, table) for v in x]
    return x


def test_each_mesh_is_embedded_once_and_the_page_is_the_servers_otherwise(
    tmp_path, fixed_uuids, stock_server
):
    """TALOS: 52 visuals drawing 41 mesh files. The page carries each file once (a table the
    viewer reads before each command); filled back in, its commands are the stock server's."""
    from vddo.viz.meshcat_viz import draw_recording, record_html

    sc = scenario.load("talos_fixed_joint_circle")
    tr = sc.run(t_final=0.02)
    fixed_uuids()
    ours = record_html(sc.robot, tr, tmp_path / "rec.html", cmap=sc.cmap).read_text()
    fixed_uuids()
    vis = _stock_visualizer(stock_server)
    draw_recording(vis, sc.robot, tr, cmap=sc.cmap)
    ref = vis.static_html()
    vis.window.zmq_socket.close()
    import json

    import umsgpack

    m = re.search(r"const blobs = \[([^\]]*)\];\s*const kinds = (\[[^\]]*\]);", ours)
    raw = [base64.b64decode(b) for b in re.findall(r'"([^"]*)"', m.group(1))]
    kinds = json.loads(m.group(2))
    table = [
        r.decode("utf-8") if k == "s" else r if k == "b" else umsgpack.Ext(k, r)
        for r, k in zip(raw, kinds, strict=True)
    ]
    assert _filled(_commands(ours), table) == _commands(ref)
    files = {o.meshPath for o in sc.robot.visual_model().geometryObjects if o.meshPath}
    assert len(table) == len(set(table)) >= len(files) - 2  # (a primitive has no file)
    assert len(ours) < 0.8 * len(ref), (len(ours), len(ref))


def _msgpack_values():
    """What meshcat's commands hold: None, bools, ints of every width, doubles (NaN and ±∞
    included), text, bytes, numpy arrays as extension types, in lists and string-keyed maps."""
    import umsgpack
    from hypothesis import strategies as st

    leaf = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(2**63), max_value=2**64 - 1),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=300),
        st.binary(max_size=300),
        st.builds(umsgpack.Ext, st.integers(0, 127), st.binary(max_size=3000)),
    )
    return st.recursive(
        leaf,
        lambda kids: st.lists(kids, max_size=20) | st.dictionaries(st.text(max_size=40), kids),
        max_leaves=60,
    )


def test_the_packer_is_umsgpacks_byte_for_byte():
    """The page's commands are packed (and read back for the blob table) by the C packer where
    it is installed: the bytes meshcat's own umsgpack gives, and the values it reads back."""
    import umsgpack
    from hypothesis import given, settings

    from vddo.viz import static_page

    assert static_page.msgpack is not None  # (installed with distributed): else nothing is tested

    @settings(max_examples=200, deadline=None)
    @given(_msgpack_values())
    def check(x):
        data = umsgpack.packb(x)
        assert static_page.packb(x) == data
        back = static_page.unpackb(data)
        assert static_page.packb(back) == data and umsgpack.packb(back) == data

    check()
