"""Where robots come from: an unknown name is one helpful line."""

import pytest

from vddo import Robot, RobotError


def test_an_unknown_robot_names_its_near_matches_and_where_the_list_is():
    with pytest.raises(RobotError) as e:
        Robot.load("pand")
    msg = str(e.value)
    assert "did you mean 'panda'?" in msg and "vddo list --robots" in msg
    assert "more)" not in msg  # no truncated list of example-robot-data names
    assert "panda" in e.value.choices and len(e.value.choices) == len(set(e.value.choices))
