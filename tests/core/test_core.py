"""Issue 14: the compiled core's closed loop against its Python twin (the reference).

Every example scenario the core takes runs on both paths and must agree to 1e-9 relative on
the states, torques and logs; so must runs with the parts the examples leave out (friction,
noise, prediction, incomputable ticks held or stopping the run, a divergence), the controller
called alone, and runs on two threads."""

import threading

import numpy as np
import pytest

from vddo import scenario
from vddo.control.constraint import ConstraintPD
from vddo.control.nullspace import PhaseNullSpaceLaw
from vddo.control.task_controller import TaskController
from vddo.core import core
from vddo.dynamics.friction import Friction
from vddo.exceptions import DivergenceError
from vddo.phase.laws import VDDO, Gain
from vddo.plant.plant import Plant
from vddo.sim import compiled
from vddo.sim.simulator import Simulator

pytestmark = pytest.mark.skipif(core is None, reason="the compiled core is not built")

ELIGIBLE = [n for n in scenario.example_names() if compiled.plan(scenario.load(n).simulator)[0]]


def _close(a, b, what, rtol=1e-9):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=what)
    ok = ~np.isnan(b)
    scale = max(1.0, float(np.abs(b[ok]).max(initial=0.0)))
    err = float(np.abs(a[ok] - b[ok]).max(initial=0.0)) / scale
    assert err <= rtol, f"{what}: {err:.2e}"


def _both(make, t_final):
    """(compiled, python) trajectories of the simulator ``make(loop)`` builds."""
    a = make("auto")
    assert compiled.plan(a)[0] is not None, compiled.plan(a)[1]
    ta = a.run(*make.start, t_final)
    assert ta.meta["loop"] == "compiled"
    tb = make("python").run(*make.start, t_final)
    assert tb.meta["loop"] == "python"
    return ta, tb


def _same(ta, tb):
    _close(ta.t, tb.t, "t", 0)
    for k in ("q", "v", "tau"):
        _close(getattr(ta, k), getattr(tb, k), k)
    assert set(ta.logs) == set(tb.logs)
    for k in tb.logs:
        _close(ta.logs[k], tb.logs[k], f"log {k}")
    assert ta.incomputable_ticks == tb.incomputable_ticks
    assert ta.stopped_incomputable_at == tb.stopped_incomputable_at
    _close(ta.step_errors[:, 0], tb.step_errors[:, 0], "step-error times", 0)
    # the step-doubling differences are round-off sized themselves: compared absolutely
    np.testing.assert_allclose(ta.step_errors[:, 1:], tb.step_errors[:, 1:], atol=1e-12)


class _Make:
    """A simulator of scenario ``name`` with some parts replaced, for either loop."""

    def __init__(self, name, friction=None, noise=0.0, predict=0.0, law=None, stop=False, **sim):
        self.sc = scenario.load(name)
        self.kw = dict(friction=friction, noise=noise, predict=predict, law=law, stop=stop, **sim)
        self.start = (self.sc.q0, self.sc.v0)

    def __call__(self, loop):
        sc, kw = self.sc, self.kw
        old = sc.simulator
        c = old.controller
        ns = c.nullspace
        nullspace = PhaseNullSpaceLaw(c.robot, ns.coord, kw["law"] or ns.law, ns.sigma_min)
        K_x = kw.get("K_x")
        constraint = ConstraintPD(c.cmap.m, K_x, K_x / 10) if K_x else c.constraint
        ctrl = TaskController(c.robot, c.cmap, constraint, nullspace, predict_dt=kw["predict"])
        saturate = kw.get("saturate", old.plant.saturate)
        plant = Plant(
            old.plant.robot,
            friction=kw["friction"],
            saturate=saturate,
            external=kw.get("external", ()),
            holds=kw.get("holds", ()),
        )
        return Simulator(
            plant,
            ctrl,
            kw.get("dt", old.dt),
            substeps=kw.get("substeps", "auto"),
            noise_std=kw["noise"],
            seed=7,
            incomputable="stop" if kw["stop"] else "hold",
            loop=loop,
        )


def test_the_benchmarked_examples_take_the_compiled_loop():
    assert {"planar3_joint_spiric", "panda_line_circle", "ur5_line_energy"} <= set(ELIGIBLE)
    assert "vertical1_human_interaction" in ELIGIBLE  # holds, friction, noise, model error


@pytest.mark.parametrize("potential", ["joint", "task"])
def test_energy_law_with_prediction_equal(potential):
    """EnergyLaw (G24 + G29) with a joint or a task-coordinate potential, predicted mid-interval,
    with plant friction, on both loops; H and H̃ logged at the measured state."""
    from vddo.control.nullspace import EnergyLaw
    from vddo.control.potentials import JointPotential

    sc = scenario.load("ur5_line_energy")
    old = sc.simulator
    c = old.controller
    law = c.nullspace
    pot = law.potential if potential == "task" else JointPotential(c.robot, 2.0, sc.q0)

    def make(loop):
        ns = EnergyLaw(pot, law.d_n, law.H_d, law.coupling)
        ctrl = TaskController(c.robot, c.cmap, c.constraint, ns, predict_dt=0.5 * old.dt)
        plant = Plant(old.plant.robot, friction=Friction(viscous=0.05))
        return Simulator(plant, ctrl, old.dt, loop=loop)

    make.start = (sc.q0, sc.v0)
    ta, tb = _both(make, 1.0)
    _same(ta, tb)
    assert "H_tilde" in ta.logs


@pytest.mark.parametrize("name", ELIGIBLE)
def test_examples_equal_on_both_loops(name):
    sc = scenario.load(name)
    ta = sc.run(t_final=1.0)
    sc.simulator.loop = "python"
    tb = sc.run(t_final=1.0)
    _same(ta, tb)


@pytest.mark.parametrize(
    "extra",
    [
        {"friction": Friction(viscous=0.2, coulomb=0.1, eps=0.05)},
        {"noise": 0.02},
        {"predict": 0.0005, "noise": 0.01},
    ],
    ids=["friction", "noise", "prediction"],
)
def test_plant_and_sensing_parts_equal(extra):
    _same(*_both(_Make("planar3_joint_spiric", **extra), 1.0))


def test_panda_with_prediction_and_friction_equal():
    make = _Make("panda_line_circle", predict=0.0005, friction=Friction(viscous=0.1, coulomb=0.05))
    _same(*_both(make, 0.5))


@pytest.mark.parametrize("stop", [False, True], ids=["hold", "stop"])
def test_incomputable_ticks_equal(stop):
    """VDDO with a constant gain (not the cancelled form) divides by ξ_ω = 0 at ω̄ = 0: the
    start at rest is incomputable. (Its torques reach 7e3 N·m and the run is chaotic: beyond
    about 0.4 s the two loops' round-off differences grow past 1e-9, so 0.3 s are compared.)"""
    sc = scenario.load("planar3_joint_spiric")
    orbit = sc.simulator.controller.nullspace.law.orbit
    make = _Make("planar3_joint_spiric", law=VDDO(orbit, Gain(50.0, "constant")), stop=stop)
    ta, tb = _both(make, 0.3)
    _same(ta, tb)
    assert ta.incomputable_ticks >= 1
    assert (ta.stopped_incomputable_at == 0.0) == stop


def test_a_divergence_equal():
    make = _Make("planar3_joint_spiric", K_x=1e9, substeps=1, saturate=False)
    errs = []
    for loop in ("auto", "python"):
        with pytest.raises(DivergenceError) as e:
            make(loop).run(*make.start, 1.0)
        errs.append(e.value)
    a, b = errs
    assert a.t == b.t and a.trajectory.meta["loop"] == "compiled"
    _close(a.trajectory.q, b.trajectory.q, "q before the divergence")


def test_the_controller_alone_equals_compute():
    sc = scenario.load("panda_line_circle")
    p, _ = compiled.plan(sc.simulator)
    loop = core.ClosedLoop(
        p.controller, p.plant, dt=0.001, substeps=1, check_every=64, stop=False, vector_space=True
    )
    ctrl = sc.simulator.controller
    ctrl.reset()
    rng = np.random.default_rng(1)
    q, v = sc.q0.copy(), np.zeros(7)
    for _ in range(5):
        tau_c = loop.control(q, v)
        tau_p = ctrl.compute(0.0, q, v)
        ctrl.commit()
        _close(tau_c, tau_p, "tau")
        q, v = q + 0.01 * rng.standard_normal(7), v + 0.05 * rng.standard_normal(7)


def test_runs_on_two_threads_equal_serial_runs():
    scs = [scenario.load(None) for _ in range(2)]
    serial = [sc.run(t_final=0.5) for sc in scs]
    out = [None, None]

    def go(i):
        out[i] = scs[i].run(t_final=0.5)

    ths = [threading.Thread(target=go, args=(i,)) for i in range(2)]
    for t in ths:
        t.start()
    for t in ths:
        t.join()
    for a, b in zip(out, serial, strict=True):
        assert a.meta["loop"] == "compiled"
        np.testing.assert_array_equal(a.q, b.q)


def test_per_joint_controller_with_friction_and_noise_equal():
    """JointPhaseController (computed torque, one law per joint, held joints) with friction
    compensation, plant friction and velocity noise, on both loops."""
    from vddo.control.joint_space import JointPhaseController

    sc = scenario.load("double_pendulum_per_joint")
    old = sc.simulator
    laws = dict(zip(old.controller.names, old.controller.laws, strict=True))
    fr = Friction(viscous=0.05, coulomb=0.02, eps=0.05)

    def make(loop):
        ctrl = JointPhaseController(old.controller.robot, laws, friction_compensation=fr)
        plant = Plant(old.plant.robot, friction=fr)
        return Simulator(plant, ctrl, old.dt, noise_std=0.01, seed=3, loop=loop)

    make.start = (sc.q0, sc.v0)
    _same(*_both(make, 1.0))


def test_per_joint_with_a_held_joint_equal():
    """A per-joint run on the 3-DOF arm with one law: the two other joints held by PD."""
    from vddo.control.joint_space import JointPhaseController

    sc = scenario.load("planar3_joint_spiric")
    law = sc.simulator.controller.nullspace.law
    r = sc.robot

    def make(loop):
        ctrl = JointPhaseController(r, {"joint1": law})
        return Simulator(Plant(r), ctrl, 0.001, loop=loop)

    make.start = (np.array([0.1, 0.3, -0.2]), np.zeros(3))
    _same(*_both(make, 1.0))


def test_without_the_core_every_run_says_so_in_one_line(tmp_path):
    """VDDO_CORE=0 (as where the core could not be built): the run takes the Python loop and
    its first line says why."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "VDDO_CORE": "0"}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vddo.cli",
            "run",
            "--t-final",
            "0.2",
            "--no-figures",
            "--no-record",
            "--quiet",
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    first = out.stdout.splitlines()[0]
    assert "(Python loop: the compiled core is off (VDDO_CORE=0)" in first, out.stdout


def test_holds_and_external_torques_equal():
    """A person holding joint 1 from 0.2 to 0.5 s and all joints from 0.7 to 0.8 s, and an
    external torque from 0.1 to 0.3 s, with friction: both loops, with the anchors and their
    gains set at the holds' first ticks."""
    from vddo.plant.interaction import ExternalTorque, Hold

    holds = [Hold(0.2, 0.5, joints=["joint1"]), Hold(0.7, 0.8, omega=80.0)]
    ext = [ExternalTorque(0.1, 0.3, [0.5, -0.2, 0.1])]
    make = _Make("planar3_joint_spiric", holds=holds, external=ext, friction=Friction(viscous=0.05))
    ta, tb = _both(make, 1.0)
    _same(ta, tb)
    held = (ta.t[:-1] >= 0.2) & (ta.t[:-1] < 0.5)
    assert np.abs(ta.v[1:][held, 0]).max() < np.abs(ta.v[1:][~held, 0]).max()


# which classes write each of the core's log sets (their names are declared in control/logs.py)
_LOG_WRITERS = {
    "task": {"TaskController", "ConstraintPD", "PhaseNullSpaceLaw"},
    "energy": {"TaskController", "ConstraintPD", "EnergyLaw"},
    "joint": {"JointPhaseController"},
    "coordinates": {"TaskController", "ConstraintPD", "PhaseCoordinatesLaw"},
}


@pytest.mark.parametrize("kind", sorted(_LOG_WRITERS))
def test_the_cores_log_names_are_the_schemas(kind):
    """The names the C++ loop fills (controller.hpp, exported as _core.LOG_NAMES) are exactly what
    the schema declares for those writers, and compiled.py reads them from the core."""
    from vddo.control.logs import SCHEMA

    names = core.LOG_NAMES[kind]
    assert len(set(names)) == len(names), names
    declared = {f.name for f in SCHEMA.values() if set(f.writers) & _LOG_WRITERS[kind]}
    assert set(names) == declared, (kind, names, sorted(declared))
    assert compiled.LOG_NAMES[kind] == tuple(names)
    assert set(core.LOG_NAMES) == set(_LOG_WRITERS)


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("planar3_joint_spiric", "task"),
        ("panda_line_energy", "energy"),
        ("double_pendulum_per_joint", "joint"),
        ("planar3_two_joints_antiphase", "coordinates"),
    ],
)
def test_a_compiled_run_logs_the_cores_names(name, kind):
    tr = scenario.load(name).run(t_final=0.02)
    assert tr.meta["loop"] == "compiled", tr.meta
    assert set(tr.logs) == set(core.LOG_NAMES[kind])


# issue 22: a continuous joint-space energy scenario, with the plant's friction and its
# compensation as an additive torque (the built-in Compensation of [controller])
_CONTINUOUS = """
name = "planar3_joint_energy_continuous"
[robot]
name = "planar_3dof"
[[constraint]]
type = "joint"
joint = "joint2"
target = 0.0
[[constraint]]
type = "joint"
joint = "joint3"
target = 0.0
[constraint_controller]
K_x = 16.0
D_x = 4.0
[nullspace]
type = "energy"
potential = "joint"
k_n = 5.0
d_n = 8.0
H_d = 1.0
[controller]
friction_compensation = { viscous = 0.04, coulomb = 0.02 }
[simulation]
dt = 0.002
t_final = 1.0
sampled = false
q0 = [0.4, 0.6, -0.5]
plant = { viscous = 0.05, coulomb = 0.025 }
"""


def _q_equal(ta, tb, tol=1e-9):
    assert ta.meta["loop"] == "compiled" and tb.meta["loop"] == "python", (ta.meta, tb.meta)
    err = float(np.abs(ta.q - tb.q).max())
    assert err <= tol, err
    _same(ta, tb)


@pytest.mark.parametrize("case", ["joint", "cartesian_joint_potential", "cartesian_task_potential"])
def test_continuous_garofalo_cases_equal(case):
    """Garofalo et al.'s own setting (the controller at every RK4 stage): `vddo reproduce
    garofalo`'s continuous runs, 1 s of each case, compiled against the Python loop."""
    from vddo.model import Robot
    from vddo.reproduce import garofalo

    robot = Robot.load("planar_3dof")

    def make(loop):
        c = garofalo.controller(robot, case, sampled=False)
        return Simulator(Plant(robot, saturate=False), c, dt=0.002, loop=loop)

    make.start = (garofalo.Q0[case], None)
    ta, tb = _both(make, 1.0)
    assert not ta.meta["sampled"]
    _q_equal(ta, tb)


@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_scenario_with_friction_compensation_equal(sampled):
    """A scenario's [controller] friction compensation (an additive torque) on a plant with
    friction, continuous and sampled (with the energy law's default prediction), with
    velocity noise held across a tick's stages."""
    text = _CONTINUOUS if not sampled else _CONTINUOUS.replace("sampled = false", "")
    sc = scenario.loads(text)
    ctrl = sc.simulator.controller
    assert ctrl.additive and ctrl.sampled == sampled
    assert compiled.plan(sc.simulator)[0] is not None, compiled.plan(sc.simulator)[1]
    sc.simulator.noise_std, sc.simulator.seed = 0.01, 5
    ta = sc.run(t_final=0.5)
    sc.simulator.loop = "python"
    tb = sc.run(t_final=0.5)
    _q_equal(ta, tb)
    # the compensation acts: without it the compiled run differs by more than round-off
    ctrl.additive = []
    sc.simulator.loop = "auto"
    tc = sc.run(t_final=0.5)
    assert np.abs(tc.q - ta.q).max() > 1e-6


def test_continuous_phase_law_with_holds_equal():
    """A continuous VDDO-IR null-space law (memory-free) with a hold and an external torque:
    the stages see the tick's schedule."""
    from vddo.phase.laws import VDDOIR
    from vddo.plant.interaction import ExternalTorque, Hold

    sc = scenario.load("planar3_joint_spiric")
    c = sc.simulator.controller
    law = VDDOIR(c.nullspace.law.orbit, Gain(100.0), w_u=0.01)

    def make(loop):
        ns = PhaseNullSpaceLaw(c.robot, c.nullspace.coord, law)
        ctrl = TaskController(c.robot, c.cmap, c.constraint, ns, sampled=False)
        plant = Plant(
            sc.simulator.plant.robot,
            friction=Friction(viscous=0.05),
            holds=[Hold(0.2, 0.4, joints=["joint1"])],
            external=[ExternalTorque(0.1, 0.3, [0.3, -0.1, 0.1])],
        )
        return Simulator(plant, ctrl, 0.001, loop=loop)

    make.start = (sc.q0, sc.v0)
    _q_equal(*_both(make, 0.6))


def test_a_python_part_keeps_the_run_in_python_and_is_named():
    """A subclass of a built-in term (defined in Python) or a plain callable among the
    additive torques: plan names it, the run takes the Python loop."""
    from vddo.task.state import ConstraintMap
    from vddo.task.terms import JointOffset

    class MyOffset(JointOffset):
        pass

    sc = scenario.load("planar3_joint_spiric")
    c, r = sc.simulator.controller, sc.robot
    cmap = ConstraintMap(r, [MyOffset(r, "joint2"), JointOffset(r, "joint3")])
    ctrl = TaskController(r, cmap, c.constraint, c.nullspace)
    sim = Simulator(sc.simulator.plant, ctrl, 0.001)
    why = compiled.plan(sim)[1]
    assert "MyOffset" in why and "TaskController" in why, why
    assert sim.run(sc.q0, None, 0.01).meta["loop"] == "python"

    def push(q, v):
        return np.zeros(3)

    ctrl = TaskController(r, c.cmap, c.constraint, c.nullspace, additive=[push])
    assert "push" in compiled.plan(Simulator(sc.simulator.plant, ctrl, 0.001))[1]


# every operation and function of the formula language, on a perturbed circle (closed, around
# its centre): the compiled tape (vddo/core/tape.hpp) evaluates each as the NumPy tree does
EVERY_FUNCTION = (
    "tb**2 + wb**2 - 1 + 0.05*sin(tb)*cos(wb) + 0.01*tanh(tb*wb) + 0.01*(exp(0.1*tb) - "
    "cosh(0.1*wb)) + 0.001*atan(wb) + 0.001*abs(tb)*sign(wb) + 0.001*log(2 + tb**2) + "
    "0.001*sqrt(1 + wb**2) + 0.001*sinh(0.1*tb) + 0.001*tan(0.1*wb) - 0.001*tb/(2 + wb**2) - "
    "(-0.002)*arctan(tb)**3"
)


@pytest.mark.parametrize(
    "formula",
    [EVERY_FUNCTION, "(tb**2 + wb**2)**2 - 2*1.21*tb**2 - 2*wb**2 + 1"],
    ids=["every_function", "spiric"],
)
def test_a_formula_orbit_runs_compiled_and_equal(formula, tmp_path):
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    orbit = text[text.index("[orbit]") : text.index("alpha_theta")]
    path = tmp_path / "formula.toml"
    path.write_text(text.replace(orbit, f'[orbit]\ntype = "formula"\nformula = "{formula}"\n'))
    sc = scenario.load(path)
    assert compiled.plan(sc.simulator)[0] is not None
    ta = sc.run(t_final=2.0)
    sc.simulator.loop = "python"
    tb = sc.run(t_final=2.0)
    _same(ta, tb)
    assert np.ptp(ta.q[:, 0]) > 0.3  # it moved round the orbit: the law's terms were used
