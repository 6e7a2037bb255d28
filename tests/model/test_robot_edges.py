"""Robots that used to end in a traceback.

- example-robot-data robots with duplicate frame names (a joint and a link named alike),
  inconsistent limits, no joint but the free flyer, or an SDF model: ``vddo inspect`` ends with
  its report or one ``vddo: error:`` line, exit 0 or 2;
- URDFs the parser complains about: one line naming the file, with what urdfdom printed on fd 2
  folded in (nothing else on stderr).
"""

import numpy as np
import pytest

from vddo.cli.bench import chain_urdf
from vddo.cli.commands import main
from vddo.model import Robot, erd_names


def _inspect(capfd, *argv):
    """(exit code, stdout, stderr) of ``vddo inspect ...``, fd-level output included (what a
    C++ library writes to fd 2 shows up here too)."""
    rc = main(["inspect", *argv])
    out, err = capfd.readouterr()
    return rc, out, err


def _clean_end(rc, out, err, what):
    assert rc in (0, 2), (what, rc, err)
    assert "Traceback" not in out + err, (what, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vddo: error: "), (what, err)
    else:
        assert out.startswith("robot "), (what, out)


def _inspect_as_a_user_would(capfd, name):
    """``vddo inspect NAME``, and with ``--fixed-base`` where the error says to weld the base."""
    rc, out, err = _inspect(capfd, name)
    _clean_end(rc, out, err, name)
    if rc == 2 and "--fixed-base" in err:
        rc, out, err = _inspect(capfd, name, "--fixed-base")
        _clean_end(rc, out, err, f"{name} --fixed-base")
    return rc, out, err


# what each ends with: a report (0) or one error line naming why (2, with these words)
TROUBLE = {
    "anymal_c": (0, None),  # duplicate frame names in the reduction that welds the base
    "b1_z1": (0, None),
    "so100": (0, None),
    "talos_legs": (0, None),  # lower velocity limits above the upper ones
    "hector": (2, "no joint besides its free-flyer base"),
    "iris": (2, "no joint besides its free-flyer base"),
    "cassie": (2, "is an SDF model"),  # no SDFormat in this Pinocchio
}


@pytest.mark.parametrize("name", sorted(TROUBLE))
def test_robots_that_ended_in_a_traceback_end_cleanly(name, capfd):
    rc, out, err = _inspect_as_a_user_would(capfd, name)
    want, words = TROUBLE[name]
    if want == 2 and rc == 0:  # cassie on a Pinocchio built with SDFormat: a report is fine
        assert name == "cassie"
        return
    assert rc == want, (name, err)
    if words:
        assert words in err and repr(name) in err, err
    else:
        assert err == "", err  # nothing from the parsers either
        assert f"robot {name!r}: nq = " in out and "cond(M) = " in out


def test_duplicate_frame_names_survive_welding_and_the_body_frame_is_chosen():
    r = Robot.load("anymal_c", fixed_base=True)
    kinds = dict((t, i) for i, t in r.frame_choices("LF_HAA"))
    assert set(kinds) == {"BODY", "JOINT"}  # both kept, under their own name
    assert r.frame_id("LF_HAA") == kinds["BODY"]
    assert not any("\x1f" in f.name for f in r.model.frames)  # the reduction's names are gone
    # locking a joint whose name a link shares: its frame becomes a FIXED_JOINT one
    r2 = Robot.load("anymal_c", fixed_base=True, locked_joints={"LF_HAA": 0.1})
    assert r2.nv == r.nv - 1
    assert {t for _, t in r2.frame_choices("LF_HAA")} == {"BODY", "FIXED_JOINT"}
    assert r2.frame_id("LF_HAA") == next(i for i, t in r2.frame_choices("LF_HAA") if t == "BODY")


def test_a_link_named_like_a_joint_in_a_urdf_can_be_locked_and_used(tmp_path):
    text = chain_urdf(3).replace('"l2"', '"j2"')  # link l2 is now "j2", like the joint
    f = tmp_path / "dup.urdf"
    f.write_text(text)
    r = Robot.load(f, locked_joints={"j3": 0.2})
    ids = r.frame_choices("j2")
    assert [t for _, t in ids] == ["JOINT", "BODY"]
    assert r.frame_id("j2") == ids[1][0]
    # the BODY frame is the link: its placement follows the joint j2's child
    s = r.update(np.array([0.0, 0.0]), np.zeros(2))
    assert s.data.oMf[r.frame_id("j2")].translation[2] == pytest.approx(1 / 3)


def test_a_non_utf8_joint_name_is_one_line_naming_the_file(tmp_path, capfd):
    f = tmp_path / "latin.urdf"
    f.write_bytes(chain_urdf(3).replace('name="j2"', 'name="j\xff2"').encode("latin-1"))
    rc, out, err = _inspect(capfd, str(f))
    _clean_end(rc, out, err, "latin")
    assert rc == 2 and str(f) in err and "UTF-8" in err and "0xff" in err, err
    assert out == ""


def test_what_the_urdf_parser_prints_is_folded_into_the_one_line(tmp_path, capfd):
    f = tmp_path / "axis.urdf"
    f.write_text(chain_urdf(2).replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1"/>', 1))
    rc, out, err = _inspect(capfd, str(f))
    _clean_end(rc, out, err, "axis")
    assert rc == 2 and str(f) in err
    assert "Malformed axis element for joint [j1]" in err, err  # urdfdom's own words
    assert "at line" not in err and "Error:" not in err  # but not its C++ source lines


def test_a_urdf_that_loads_despite_the_parser_says_so_in_a_note(tmp_path, capfd):
    f = tmp_path / "nomass.urdf"
    f.write_text(chain_urdf(2).replace('<mass value="1"/>', "", 1))
    rc, out, err = _inspect(capfd, str(f))
    assert rc == 0 and err == "", err  # nothing leaks on fd 2
    assert "the URDF parser said: Inertial element must have a mass element" in out
    assert Robot.load(f).notes


@pytest.mark.slow
def test_every_example_robot_data_robot_inspects_cleanly(capfd):
    ends = {}
    for name in erd_names():
        rc, _, _ = _inspect_as_a_user_would(capfd, name)
        ends[name] = rc
    # every robot with a joint and a URDF gives its report; the three that cannot, one line
    assert {n for n, rc in ends.items() if rc == 2} <= {"cassie", "hector", "iris"}, ends
    assert len(ends) > 60
