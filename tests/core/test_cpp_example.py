"""Issue 23: the C++ entry point. examples/cpp is built with CMake against the pin wheel's
Pinocchio (vddo_DIR and the cmeel prefix from ``python -m vddo.core.cmake_args``), reads the spec
that ``load_controller(...).spec()`` writes and runs 1,000 ticks of the scenario's controller on
the states of a `vddo run`: its torques equal the Python-driven compiled controller's to ≤ 1e-12.
The spec reader is strict: unknown keys, malformed JSON and a model that is not the spec's are
refused with a message. The build takes minutes (slow; CI runs it: .ci/run)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vddo
from vddo.core import core

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(core is None, reason="the compiled core is not built"),
    pytest.mark.skipif(shutil.which("cmake") is None, reason="no cmake"),
]

EXAMPLE = Path(__file__).parents[2] / "examples" / "cpp"
CASES = [
    "panda_line_circle",
    "ur5_line_energy",
    "planar3_joint_spiric",
    "double_pendulum_per_joint",
    "talos_fixed_joint_circle",  # a welded free-flyer base, locked joints, rotor inertia
    "ur5_vertical_orientation",  # an orientation term
    "planar3_data_orbit",  # a Fourier orbit
    "formula",  # planar3_joint_spiric's section written as a formula (postfix tapes)
    "planar3_two_joints_antiphase",  # k = 2 phase coordinates and their coupling
]


def _scenario(name: str):
    if name != "formula":
        return vddo.load_scenario(name), name
    text = vddo.scenario.resolve_path("planar3_joint_spiric").read_text()
    old = 'type = "spiric"\nC1 = 1.21\nC2 = 1.0\nC3 = 1.0\n'
    assert old in text
    text = text.replace(
        old, 'type = "formula"\nformula = "(tb**2 + wb**2)**2 - 2*1.21*tb**2 - 2*wb**2 + 1"\n'
    )
    return vddo.scenario.loads(text), text


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    build = tmp_path_factory.mktemp("cpp_build")
    args = subprocess.run(
        [sys.executable, "-m", "vddo.core.cmake_args"], capture_output=True, text=True, check=True
    ).stdout.split()
    for cmd in (
        ["cmake", "-S", str(EXAMPLE), "-B", str(build), *args],
        ["cmake", "--build", str(build), "-j", "2"],
    ):
        p = subprocess.run(cmd, capture_output=True, text=True)
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return build / "vddo_controller_example"


def _run(program, spec: Path, states: Path):
    return subprocess.run([str(program), str(spec), str(states)], capture_output=True, text=True)


@pytest.mark.parametrize("name", CASES)
def test_cpp_example_equals_the_compiled_controller(program, tmp_path, name):
    K = 1000
    sc, src = _scenario(name)
    tr = sc.run(t_final=K * sc.simulator.dt)
    assert len(tr.tau) >= K
    ctrl = vddo.load_controller(src)
    assert ctrl.compiled
    spec, states = tmp_path / "spec.json", tmp_path / "states.csv"
    spec.write_text(ctrl.spec())
    np.savetxt(states, np.hstack([tr.q[:K], tr.v[:K]]), delimiter=",", fmt="%.17g")
    ref = np.array([ctrl.compute(tr.q[k], tr.v[k]).copy() for k in range(K)])
    p = _run(program, spec, states)
    assert p.returncode == 0, p.stderr
    out = np.loadtxt(p.stdout.splitlines(), delimiter=",", ndmin=2)
    assert out.shape == ref.shape
    assert float(np.abs(out - ref).max() / max(1.0, np.abs(ref).max())) <= 1e-12
    assert "1000 ticks" in p.stderr


def test_cpp_spec_reader_is_strict(program, tmp_path):
    ctrl = vddo.load_controller("planar3_joint_spiric")
    doc = json.loads(ctrl.spec())
    states = tmp_path / "states.csv"
    np.savetxt(states, np.zeros((1, ctrl.nq + ctrl.nv)), delimiter=",")

    def refused(text: str, expect: str):
        f = tmp_path / "bad.json"
        f.write_text(text)
        p = _run(program, f, states)
        assert p.returncode == 1 and expect in p.stderr, p.stderr

    good = json.dumps(doc)
    assert _run(program, tmp_path / "none.json", states).returncode == 1
    refused(good[:-1] + ', "extra": 1}', "spec: unknown key 'extra'")
    refused(good[:-1] + ",}", "not valid JSON")
    refused(good.replace('"kind": "task"', '"kind": "tasks"'), "none of task, joint")
    bad = json.loads(good)
    bad["controller"]["terms"][0]["kind"] = "angle"
    refused(json.dumps(bad), "controller.terms[0].kind: 'angle' is none of")
    bad = json.loads(good)
    del bad["controller"]["cond_max"]
    refused(json.dumps(bad), "controller: no key 'cond_max'")
    bad = json.loads(good)
    bad["model"]["check"]["M"][0][0] *= 1.001  # the URDF is not the model it was written for
    refused(json.dumps(bad), "is not the one the spec was written for")
    bad = json.loads(good)
    bad["model"]["inertias"][1][0] *= 2.0  # a heavier first link: M changes with it
    refused(json.dumps(bad), "is not the one the spec was written for")
    bad = json.loads(good)
    bad["model"]["locked_joints"] = {"nope": 0.0}
    refused(json.dumps(bad), "no joint 'nope' to lock")
    bad = json.loads(good)
    bad["model"]["urdf"] = str(tmp_path / "missing.urdf")
    refused(json.dumps(bad), "error:")
    bad = json.loads(good)
    bad["controller"]["constraint"]["K_x"] = [[1.0]]
    refused(json.dumps(bad), "K_x and D_x must be m × m")
