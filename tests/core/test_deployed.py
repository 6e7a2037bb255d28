"""Issue 23: vddo.load_controller, the controller for a loop of the user's. Replaying the states
of a `vddo run` through compute gives the run's torques and logs (compiled ≤ 1e-12, the Python
twin ≤ 1e-9 relative); the outputs are read-only views, compute allocates no new array; the
spec is strict JSON; examples/external_loop.py equals the run."""

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

import vddo
from vddo import scenario
from vddo.control.base import Controller
from vddo.core import core
from vddo.exceptions import ConfigError

pytestmark = pytest.mark.skipif(core is None, reason="the compiled core is not built")

# a task controller with ZDA-VDDO (Cartesian), one on a joint coordinate with the spiric orbit,
# an energy law with the mid-interval prediction, the per-joint controller
CASES = {
    "panda_line_circle": 0.3,
    "planar3_joint_spiric": 1.0,
    "ur5_line_energy": 0.5,
    "double_pendulum_per_joint": 1.0,
    "ur5_vertical_orientation": 0.4,  # an orientation term
    "planar3_data_orbit": 0.5,  # a Fourier orbit
    "planar3_two_joints_antiphase": 0.5,  # k = 2 phase coordinates, coupled, the prediction
}


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, t in CASES.items():
        sc = scenario.load(name)
        tr = sc.run(t_final=t)
        assert tr.meta["loop"] == "compiled" and tr.incomputable_ticks == 0
        out[name] = tr
    return out


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("compiled", [True, False])
def test_replayed_states_give_the_runs_torques_and_logs(runs, name, compiled):
    tr = runs[name]
    ctrl = vddo.load_controller(name, compiled=compiled)
    assert ctrl.compiled is compiled
    tol = 1e-12 if compiled else 1e-9
    K = len(tr.tau)
    taus = np.array([ctrl.compute(tr.q[k], tr.v[k]).copy() for k in range(K)])
    assert _rel(taus, tr.tau) <= tol
    # the task quantities of the last call are the run's logs of the last tick
    assert set(ctrl.quantities) == set(tr.logs)
    for key, val in ctrl.quantities.items():
        assert _rel(val, tr.logs[key][K - 1]) <= tol, key
        assert getattr(ctrl, key) is val or np.array_equal(getattr(ctrl, key), val)
    # reset forgets the memory: the first tick again
    ctrl.reset()
    assert _rel(ctrl.compute(tr.q[0], tr.v[0]), tr.tau[0]) <= tol


def test_compute_returns_one_read_only_array_and_writes_out(runs):
    tr = runs["panda_line_circle"]
    ctrl = vddo.load_controller("panda_line_circle")
    a = ctrl.compute(tr.q[0], tr.v[0])
    b = ctrl.compute(tr.q[1], tr.v[1])
    assert a is b is ctrl.tau  # the controller's own array, overwritten each call
    with pytest.raises(ValueError):
        a[0] = 1.0
    with pytest.raises(ValueError):
        ctrl.x[0] = 1.0
    ctrl.reset()
    out = np.empty(ctrl.nv)
    assert ctrl.compute(tr.q[0], tr.v[0], out=out) is out
    assert _rel(out, tr.tau[0]) <= 1e-12
    with pytest.raises(ConfigError):
        ctrl.compute(tr.q[0][:-1], tr.v[0])
    with pytest.raises(AttributeError, match="does not log 'H'"):
        _ = ctrl.H


def test_a_scenario_object_path_and_toml_text_give_the_same_controller(runs):
    tr = runs["planar3_joint_spiric"]
    path = scenario.resolve_path("planar3_joint_spiric")
    sc = scenario.load(path)
    for src in (sc, path, path.read_text()):
        ctrl = vddo.load_controller(src)
        assert _rel(ctrl.compute(tr.q[0], tr.v[0]), tr.tau[0]) <= 1e-12
    # the scenario's own controller is shared: its simulator runs the same object
    assert vddo.load_controller(sc).controller is sc.simulator.controller


def test_python_controllers_run_as_themselves_and_have_no_spec():
    class Damping(Controller):
        def __init__(self, robot):
            self.robot = robot

        def compute(self, t, q, v):
            return -2.0 * v + t

    sc = scenario.load("planar3_joint_spiric")
    ctrl = vddo.DeployedController(Damping(sc.robot), dt=0.01)
    assert not ctrl.compiled
    v = np.array([1.0, -1.0, 0.5])
    ctrl.compute(sc.q0, v)
    np.testing.assert_allclose(ctrl.compute(sc.q0, v), -2.0 * v + 0.01)  # t = k·ΔT
    with pytest.raises(ConfigError, match="not built into the compiled core"):
        ctrl.spec()
    with pytest.raises(ConfigError, match="compiled = True"):
        vddo.DeployedController(Damping(sc.robot), compiled=True)


@pytest.mark.parametrize("name", CASES)
def test_spec_is_strict_json_with_the_specs_fields(name):
    ctrl = vddo.load_controller(name)
    doc = json.loads(ctrl.spec(), parse_constant=pytest.fail)
    assert doc["format"] == "vddo-controller" and doc["version"] == 1
    assert doc["kind"] == ("joint" if "per_joint" in name else "task")
    m = doc["model"]
    assert Path(m["urdf"]).is_file()
    assert (m["nq"], m["nv"]) == (ctrl.nq, ctrl.nv)
    M = np.array(m["check"]["M"])
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    spec = ctrl.controller.core_spec()
    c = doc["controller"]
    if doc["kind"] == "task":
        np.testing.assert_array_equal(np.array(c["constraint"]["K_x"]), spec.constraint.K_x)
        assert len(c["terms"]) == len(spec.terms) >= 1  # a term may hold several rows
        assert c["terms"][0]["kind"] == spec.terms[0].kind.name
    else:
        assert c["iq"] == list(spec.iq)


def test_the_external_loop_example_is_vddo_run():
    path = Path(__file__).parents[2] / "examples" / "external_loop.py"
    ns = runpy.run_path(str(path))
    Q, _, TAU, _, ref = ns["external_loop"](seconds=0.3)
    assert len(TAU) == 300
    assert _rel(TAU, ref.tau) <= 1e-9
    assert float(np.abs(Q - ref.q).max()) <= 1e-9
    assert ref.meta["loop"] == "compiled"


@pytest.mark.parametrize("compiled", [True, False])
def test_an_incomputable_tick_raises_incomputable_error(compiled):
    # VDDO (M4, with a constant gain: not the cancelled form) divides by ξ_ω ∝ ω̄, zero at rest
    text = scenario.resolve_path("double_pendulum_per_joint").read_text()
    text = text.replace(
        'law = { type = "zda", K_omega = 50.0, w_F = 0.01, u0 = 50.0 }',
        "law = { type = 'vddo', gain = 'constant' }",
    )
    ctrl = vddo.load_controller(text, compiled=compiled)
    assert ctrl.compiled is compiled
    with pytest.raises(vddo.IncomputableError):
        ctrl.compute(np.array([0.2, 0.1]), np.zeros(2))
    tau = ctrl.compute(np.array([0.2, 0.1]), np.array([0.3, 0.1])).copy()
    assert np.isfinite(tau).all()


def test_the_simulator_takes_the_same_controller(runs):
    sc = scenario.load("planar3_joint_spiric")
    ctrl = vddo.load_controller("planar3_joint_spiric")
    tr = vddo.Simulator(sc.simulator.plant, ctrl.controller, dt=ctrl.dt).run(sc.q0, sc.v0, 1.0)
    assert tr.meta["loop"] == "compiled"
    assert _rel(tr.tau, runs["planar3_joint_spiric"].tau) <= 1e-12


def test_compiled_compute_allocates_no_array(runs):
    import tracemalloc

    tr = runs["panda_line_circle"]
    Q, V = tr.q[:200], tr.v[:200]

    def peak(ctrl) -> int:
        ctrl.compute(Q[0], V[0])  # the first call sizes the work vectors
        tracemalloc.start()
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        for k in range(1, 200):
            ctrl.compute(Q[k], V[k])
        size = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.stop()
        return size

    # numpy's arrays are traced: the Python twin makes τ and its logs anew at every call
    assert peak(vddo.load_controller("panda_line_circle", compiled=False)) > 1000
    assert peak(vddo.load_controller("panda_line_circle")) < 1000
