import os

import numpy as np
import pytest

from vddo import core as _core
from vddo.model import Robot

COMPILED = pytest.param("compiled", marks=pytest.mark.core)
"""The "compiled" value of a backend parameter: skipped where the core is off."""


def pytest_sessionstart(session):
    # CI builds the core and must not pass by skipping its tests
    if os.environ.get("VDDO_REQUIRE_CORE") == "1" and _core.core is None:
        raise pytest.UsageError(f"VDDO_REQUIRE_CORE=1 but {_core.unavailable}")


def pytest_collection_modifyitems(config, items):
    if _core.core is not None:
        return
    skip = pytest.mark.skip(reason=_core.unavailable)
    for item in items:
        if "core" in item.keywords:
            item.add_marker(skip)


ROBOTS = ["planar_3dof", "ur5", "panda", "double_pendulum_continuous"]


@pytest.fixture(scope="session")
def robots():
    return {n: Robot.load(n) for n in [*ROBOTS, "vertical_1dof", "double_pendulum"]}


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


PLANAR_ENERGY = """name = "planar_energy"
[robot]
name = "planar_3dof"
[[constraint]]
type = "joint"
joint = "joint2"
[[constraint]]
type = "joint"
joint = "joint3"
[nullspace]
type = "energy"
potential = "joint"
k_n = 5.0
d_n = 8.0
H_d = 1.0
[simulation]
dt = 0.002
t_final = 30.0
"""
"""The planar arm's joint-space energy case (Garofalo's G32 set-up), sampled, no start given."""
