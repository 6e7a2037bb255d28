"""Meshes and mimic joints of a user's URDF."""

from vddo import scenario
from vddo.cli import main


def _mesh_robot(tmp_path):
    from vddo.model import urdf_dir

    s = (urdf_dir() / "planar_3dof.urdf").read_text()
    s = s.replace(
        '<link name="link1">',
        '<link name="link1">\n    <visual><geometry><mesh filename="package://armpkg/meshes/l1.stl"/>'
        "</geometry></visual>",
        1,
    )
    (tmp_path / "arm.urdf").write_text(s)
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    return text.replace('name = "planar_3dof"', 'urdf = "arm.urdf"')


STL = (
    "solid c\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\n"
    "endloop\nendfacet\nendsolid c\n"
)


def test_missing_mesh_is_a_warning_and_a_plain_box(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(_mesh_robot(tmp_path))
    out = tmp_path / "run"
    rc = main(["run", str(tmp_path / "s.toml"), "--t-final", "0.3", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert (
        rc == 0 and "mesh 'package://armpkg/meshes/l1.stl' not found: drawn as a plain box" in err
    )
    assert (out / "recording.html").stat().st_size > 10_000


def test_package_meshes_resolve_from_package_dirs_and_ancestors(tmp_path, capsys):
    from vddo.model.resources import resolve_mesh

    text = _mesh_robot(tmp_path)
    (tmp_path / "meshes" / "armpkg" / "meshes").mkdir(parents=True)
    (tmp_path / "meshes" / "armpkg" / "meshes" / "l1.stl").write_text(STL)
    (tmp_path / "s.toml").write_text(
        text.replace('urdf = "arm.urdf"', 'urdf = "arm.urdf"\npackage_dirs = ["meshes"]')
    )
    rc = main(
        [
            "run",
            str(tmp_path / "s.toml"),
            "--t-final",
            "0.3",
            "--quiet",
            "--out",
            str(tmp_path / "r"),
        ]
    )
    assert rc == 0 and "not found" not in capsys.readouterr().err
    # the ROS convention: the URDF inside its package, package://armpkg/... = that folder
    pkg = tmp_path / "armpkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "l1.stl").write_text(STL)
    (pkg / "urdf" / "arm.urdf").write_text((tmp_path / "arm.urdf").read_text())
    found = resolve_mesh("package://armpkg/meshes/l1.stl", pkg / "urdf" / "arm.urdf", [])
    assert found == pkg / "meshes" / "l1.stl"


def test_mimic_joints_noted_or_built_as_pinocchio_mimics(tmp_path):
    import vddo
    from vddo.model import urdf_dir

    s = (urdf_dir() / "planar_3dof.urdf").read_text()
    j = s.index("</joint>", s.index('<joint name="joint3"'))
    s = s[:j] + '  <mimic joint="joint2" multiplier="1.0" offset="0.0"/>\n  ' + s[j:]
    f = tmp_path / "mimic.urdf"
    f.write_text(s)
    free = vddo.Robot.load(f)
    assert free.nv == 3 and any("mimic joints joint3" in n for n in free.notes)
    tied = vddo.Robot.load(f, mimic=True)
    assert tied.nv == 2 and tied.notes == []
    assert tied.model.joints[3].shortname() == "JointModelMimic"
