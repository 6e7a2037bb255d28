import numpy as np
import pytest

from vddo.model import Robot

ROBOTS = ["planar_3dof", "ur5", "panda", "double_pendulum_continuous"]


@pytest.fixture(scope="session")
def robots():
    return {n: Robot.load(n) for n in [*ROBOTS, "vertical_1dof", "double_pendulum"]}


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
