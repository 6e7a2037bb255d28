"""Issue 26: k phase coordinates in the compiled core (vddo/core/coordinate_state.hpp,
coordinates_law.hpp, coordinates_controller.hpp) against the Python loop (the reference): the
anti-phase example, without its coupling, a coupled pair of ellipses at offset 0, with and
without the prediction; the compiled controller alone against its Python twin at random states;
the example's phase difference going to π on the compiled loop; a chain of three coupled
coordinates on ur5 and k = 1, controller alone; a subclass staying in Python."""

import tomllib

import numpy as np
import pytest

import vddo
from vddo import scenario
from vddo.control import PhaseCoordinatesLaw
from vddo.core import core
from vddo.phase.coupling import wrap
from vddo.scenario.build import build
from vddo.sim import compiled

pytestmark = pytest.mark.skipif(core is None, reason="the compiled core is not built")

EXAMPLE = scenario.examples_dir() / "planar3_two_joints_antiphase.toml"


def _raw(coupling=True, orbit=None, offset=None, **simulation):
    """The example's document: [simulation] updated, the coupling removed or its offset set,
    both coordinates' orbit replaced."""
    raw = tomllib.loads(EXAMPLE.read_text())
    raw["simulation"].update(simulation)
    if not coupling:
        del raw["nullspace"]["coupling"]
    elif offset is not None:
        raw["nullspace"]["coupling"]["phase_offset"] = [offset]
    for c in raw["nullspace"]["coordinates"]:
        c["orbit"] = orbit or c["orbit"]
    return raw


def _close(a, b, what, rtol=1e-9):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (what, a.shape, b.shape)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=what)
    ok = ~np.isnan(b)
    scale = max(1.0, float(np.abs(b[ok]).max(initial=0.0)))
    err = float(np.abs(a[ok] - b[ok]).max(initial=0.0)) / scale
    assert err <= rtol, f"{what}: {err:.2e}"


def _both(raw, t_final):
    sc = build(raw, str(EXAMPLE))
    sim = sc.simulator
    plan, why = compiled.plan(sim)
    assert plan is not None, why
    ta = sim.run(sc.q0, sc.v0, t_final)
    sim.loop = "python"
    tb = sim.run(sc.q0, sc.v0, t_final)
    assert (ta.meta["loop"], tb.meta["loop"]) == ("compiled", "python")
    return ta, tb


def _same(ta, tb):
    _close(ta.t, tb.t, "t", 0)
    for k in ("q", "v", "tau"):
        _close(getattr(ta, k), getattr(tb, k), k)
    assert set(ta.logs) == set(tb.logs)
    for k in tb.logs:
        _close(ta.logs[k], tb.logs[k], f"log {k}")
    assert ta.incomputable_ticks == tb.incomputable_ticks


ELLIPSE = {"type": "ellipse", "a": 1.0, "b": 0.7, "alpha_theta": 2.0, "alpha_omega": 1.0}
RUNS = {
    "example": dict(),
    "uncoupled": dict(coupling=False),
    "offset0_ellipse": dict(orbit=ELLIPSE, offset=0.0),
    "no_predict": dict(predict=False),
    "uncoupled_no_predict": dict(coupling=False, predict=False),
}


@pytest.mark.parametrize("case", RUNS)
def test_the_compiled_loop_is_the_python_loop(case):
    ta, tb = _both(_raw(**RUNS[case]), 1.0)
    _same(ta, tb)
    coupled = RUNS[case].get("coupling", True)
    assert ("phase_error" in ta.logs) is coupled
    assert ta.logs["s"].shape == (len(ta.tau), 2) and ta.logs["nu"].shape == (len(ta.tau), 2)
    if coupled:
        assert ta.logs["phase_difference"].shape == (len(ta.tau), 1)


def test_the_example_locks_into_anti_phase_on_the_compiled_loop():
    sc = scenario.load("planar3_two_joints_antiphase")
    tr = sc.run()
    assert tr.meta["loop"] == "compiled" and tr.incomputable_ticks == 0
    d = tr.logs["phase_difference"][:, 0]
    late = tr.t[:-1] > tr.t[-1] - 2.0
    assert abs(wrap(d[0] - np.pi)) > 1.0  # it starts far from anti-phase …
    assert np.abs(wrap(d[late] - np.pi)).max() < 1e-3  # … and ends there
    lam = tr.logs["speed_factor"]
    assert np.abs(lam[late] - 1.0).max() < 1e-3 and np.abs(lam[0] - 1.0).max() > 0.3


@pytest.mark.parametrize("coupling", [True, False])
def test_the_compiled_controller_is_its_python_twin_at_random_states(coupling):
    sc = build(_raw(coupling=coupling), str(EXAMPLE))
    a = vddo.DeployedController(sc.controller, sc.simulator.dt, compiled=True)
    b = vddo.DeployedController(sc.controller, sc.simulator.dt, compiled=False)
    rng = np.random.default_rng(7)
    for _ in range(40):  # near the submanifold, ω across the orbits' range
        q = rng.uniform(-0.5, 0.5, 3)
        q[2] = -q[0] - q[1] + rng.normal(0.0, 0.05)
        v = rng.uniform(-1.5, 1.5, 3)
        ta = a.compute(q, v).copy()
        tb = b.compute(q, v)
        _close(ta, tb, "tau")
        assert set(a.quantities) == set(b.quantities)
        for k in b.quantities:
            _close(a.quantities[k], b.quantities[k], k)


def test_the_spec_round_trips_through_json_with_the_coordinates():
    """The JSON for the C++ library holds the coordinates and the coupling by name."""
    import json

    ctrl = vddo.load_controller("planar3_two_joints_antiphase")
    assert ctrl.compiled
    c = json.loads(ctrl.spec())["controller"]
    assert [t["kind"] for t in c["coordinates"]] == ["joint", "joint"]
    pc = c["phase_coordinates"]
    assert len(pc["laws"]) == 2 and pc["coupling"]["pairs"] == [[0, 1]]
    assert pc["coupling"]["phase_offset"] == [np.pi] and c["phase"] is None


def test_a_subclass_of_the_law_runs_in_python():
    class Mine(PhaseCoordinatesLaw):
        pass

    sc = build(_raw(), str(EXAMPLE))
    ns = sc.controller.nullspace
    sc.controller.nullspace = Mine(sc.cmap, ns.laws, ns.coupling)
    assert sc.controller.core_spec() is None
    plan, why = compiled.plan(sc.simulator)
    assert plan is None and "Mine" in why
    tr = sc.simulator.run(sc.q0, sc.v0, 0.01)
    assert tr.meta["loop"] == "python"


def test_an_unparametrised_state_is_incomputable_on_both(robots):
    """A coordinate that the constraint also holds (cond([J; S]) = ∞): both refuse the tick."""
    from vddo.control import ConstraintPD, TaskController
    from vddo.phase import ZDAVDDO, Ellipse, Gain, Normalisation, PhaseCoupling
    from vddo.task import JointOffset, PhaseCoordinateMap

    r = robots["planar_3dof"]
    o = [Ellipse(norm=Normalisation(2.0, 1.0)) for _ in range(2)]
    cm = PhaseCoordinateMap(
        r, [JointOffset(r, "joint3")], [JointOffset(r, "joint3"), JointOffset(r, "joint1")]
    )
    law = PhaseCoordinatesLaw(cm, [ZDAVDDO(x, Gain(40.0)) for x in o], PhaseCoupling(o))
    ctrl = TaskController(r, cm, ConstraintPD(1, 400.0, 40.0), law)
    a = vddo.DeployedController(ctrl, compiled=True)
    b = vddo.DeployedController(ctrl, compiled=False)
    q, v = np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.5, 0.0])
    for c in (a, b):
        with pytest.raises(vddo.IncomputableError, match=r"incomputable|parametrise"):
            c.compute(q, v)


def _twins(ctrl, states):
    """The compiled DeployedController and its Python twin give the same τ and quantities at
    each state, in order (the laws' memory moving on in both)."""
    a = vddo.DeployedController(ctrl, compiled=True)
    b = vddo.DeployedController(ctrl, compiled=False)
    assert a.compiled and not b.compiled
    for q, v in states:
        _close(a.compute(q, v).copy(), b.compute(q, v), "tau")
        for k in b.quantities:
            _close(a.quantities[k], b.quantities[k], k)
    return a


def _random_states(r, cm, rng, count):
    from vddo.exceptions import SingularityError
    from vddo.task import TaskState

    ts, out = TaskState(cm), []
    while len(out) < count:
        q, v = r.random_state(rng)
        try:
            ts.update(q, v)
        except SingularityError:
            continue
        if ts.coordinates_ok and ts.coordinate_cond < 1e3:
            out.append((q, v))
    return out


def test_a_chain_of_three_coupled_coordinates_and_one_alone(robots):
    """ur5 with three coordinates coupled as a chain (the middle one in two pairs: the Newton
    matrix is 3 × 3 with both off-diagonals) at mixed offsets, ZDA-VDDO and VDDO-IR; and k = 1
    on planar_3dof (the k-D controller with one coordinate)."""
    from vddo.control import ConstraintPD, TaskController
    from vddo.phase import VDDOIR, ZDAVDDO, Ellipse, Gain, Normalisation, PhaseCoupling
    from vddo.task import FramePosition, JointOffset, PhaseCoordinateMap

    rng = np.random.default_rng(3)
    r = robots["ur5"]
    cm = PhaseCoordinateMap(
        r,
        [
            FramePosition(r, "tool0", "z", 0.4),
            JointOffset(r, "shoulder_pan_joint", 0.2),
            JointOffset(r, "wrist_3_joint"),
        ],
        [
            JointOffset(r, "shoulder_lift_joint"),
            FramePosition(r, "tool0", "x"),
            JointOffset(r, "wrist_1_joint"),
        ],
    )
    o = [Ellipse(a, 1.0, Normalisation(2.0, 1.0)) for a in (1.0, 1.2, 0.9)]
    laws = [ZDAVDDO(o[0], Gain(40.0)), VDDOIR(o[1], Gain(20.0)), ZDAVDDO(o[2], Gain(40.0))]
    law = PhaseCoordinatesLaw(cm, laws, PhaseCoupling(o, None, [np.pi, 0.5], 0.5))
    ctrl = TaskController(r, cm, ConstraintPD(cm.m, 400.0, 40.0), law)
    a = _twins(ctrl, _random_states(r, cm, rng, 30))
    assert a.quantities["phase_error"].shape == (2,) and a.quantities["s"].shape == (3,)

    p = robots["planar_3dof"]
    cm1 = PhaseCoordinateMap(
        p, [JointOffset(p, "joint3"), JointOffset(p, "joint2")], [JointOffset(p, "joint1")]
    )
    law1 = PhaseCoordinatesLaw(cm1, [ZDAVDDO(Ellipse(norm=Normalisation(2.0, 1.0)), Gain(40.0))])
    ctrl1 = TaskController(p, cm1, ConstraintPD(2, 400.0, 40.0), law1)
    a1 = _twins(ctrl1, _random_states(p, cm1, rng, 20))
    assert "phase_error" not in a1.quantities and a1.quantities["nu"].shape == (1,)
