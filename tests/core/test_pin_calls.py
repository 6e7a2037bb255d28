"""The identities the core's calls into libpinocchio_default rest on (vddo/core/pin_calls.hpp),
checked on Pinocchio's own Python bindings of the same library."""

import re

import numpy as np
import pinocchio as pin
import pytest
from example_robot_data import robots_loader as erd

from vddo.model import Robot


@pytest.mark.parametrize("name", ["planar_3dof", "double_pendulum_continuous", "panda", "talos"])
def test_minverse_after_a_world_aba_is_computeMinverse_bit_for_bit(name):
    """lib::minverse: aba in the WORLD convention, then computeMinverse(model, data), is
    pin.computeMinverse(model, data, q) exactly (after a LOCAL aba it is not: that pass leaves
    other quantities in the data), at random configurations."""
    # TALOS with its free-flyer root (example-robot-data's model as it is), the others as vddo
    m = erd.load(name).model if name == "talos" else Robot.load(name).model
    rng = np.random.default_rng(3)
    zero = np.zeros(m.nv)
    worst_local = 0.0
    for _ in range(5):
        q = pin.randomConfiguration(m)
        ref = pin.computeMinverse(m, m.createData(), q).copy()
        d = m.createData()
        pin.aba(m, d, q, zero, zero, pin.Convention.WORLD)
        assert np.array_equal(np.triu(pin.computeMinverse(m, d)), np.triu(ref))
        pin.aba(m, d, q, rng.standard_normal(m.nv), zero, pin.Convention.LOCAL)
        got = np.triu(pin.computeMinverse(m, d))
        worst_local = max(worst_local, float(np.abs(got - np.triu(ref)).max()))
    assert worst_local > 1e-6  # the check can fail: the wrong pass is seen


def test_the_core_instantiates_no_pinocchio_algorithm():
    """Every Pinocchio algorithm the core calls runs from libpinocchio_default's exported
    instantiations: no ``pinocchio::impl::`` function and no algorithm pass (``…Step``,
    ``…Step1`` …) is defined in the extension. One call outside them (the three-argument
    computeMinverse) had put 125 such symbols in it and cost the install 73 s of compiling."""
    import shutil
    import subprocess

    core = pytest.importorskip("vddo.core._core")
    if shutil.which("nm") is None:
        pytest.skip("binutils' nm is not installed")
    out = subprocess.run(
        ["nm", "-C", core.__file__], capture_output=True, text=True, check=True
    ).stdout
    defined = [ln for ln in out.splitlines() if ln[17:19] in ("t ", "T ", "w ", "W ")]
    assert len(defined) > 1000  # the symbol table is there (not stripped): the check can fail
    own = [ln for ln in defined if "pinocchio::impl::" in ln or re.search(r"Step\d?<", ln)]
    assert own == [], own[:5]
