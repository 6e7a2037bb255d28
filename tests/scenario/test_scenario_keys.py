"""Scenario keys read as the user meant them: K_x as a matrix, an ambiguous frame name as the
body frame."""

import numpy as np
import pinocchio as pin

from vddo import scenario
from vddo.model import urdf_dir

from conftest import GOOD, variant


def test_K_x_as_a_matrix(tmp_path):
    f = variant(tmp_path, "K_x = 16.0", "K_x = [[16.0, 1.0], [1.0, 16.0]]")
    sc = scenario.load(f)
    assert np.array_equal(sc.controller.constraint.K_x, [[16.0, 1.0], [1.0, 16.0]])


def test_an_ambiguous_frame_name_means_the_body_frame(tmp_path):
    urdf = (urdf_dir() / "planar_3dof.urdf").read_text()
    # a joint and a link both named "link3" make two frames with one name
    urdf = urdf.replace('<joint name="joint3"', '<joint name="link3"')
    f = tmp_path / "dup.urdf"
    f.write_text(urdf)
    sc = tmp_path / "s.toml"
    sc.write_text(
        GOOD.replace('name = "planar_3dof"', f'urdf = "{f}"')
        .replace('joint = "joint3"', 'joint = "link3"')
        .replace(
            '[[constraint]]\ntype = "joint"\njoint = "joint2"',
            '[[constraint]]\ntype = "position"\nframe = "link3"\naxis = "x"',
        )
    )
    loaded = scenario.load(sc)
    robot = loaded.robot
    fid = robot.frame_id("link3")
    assert robot.model.frames[fid].type == pin.FrameType.BODY
    assert {t for _, t in robot.frame_choices("link3")} >= {"JOINT", "BODY"}
    pos = [t for t in loaded.cmap.terms if hasattr(t, "fid")]
    assert pos and pos[0].fid == fid
