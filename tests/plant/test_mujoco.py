"""The second engine: ``[simulation] engine = "mujoco"`` (vddo.plant.mujoco_plant) equals the
Pinocchio engine where nothing but the rigid bodies act, refuses a robot whose MuJoCo dynamics
differ, and handles contact with obstacles without crashing a run."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("mujoco", reason="MuJoCo is not installed (pip install mujoco, or .[dev])")

from vddo import scenario
from vddo.analysis import sweep
from vddo.cli.commands import main
from vddo.exceptions import DivergenceError, ScenarioError
from vddo.model import Robot
from vddo.plant import MujocoOptions, MujocoPlant
from vddo.scenario.build import build
from vddo.sim import compiled
from vddo.sim.metrics import VERDICTS

EXAMPLES = scenario.examples_dir()
URDF = Path(scenario.__file__).resolve().parents[2] / "urdf" / "planar_3dof.urdf"


def _raw(name: str, engine: str) -> dict:
    raw = tomllib.loads((EXAMPLES / f"{name}.toml").read_text())
    raw["simulation"]["engine"] = engine
    return raw


def _pair(name: str, t_final: float | None):
    """(MuJoCo, Pinocchio) trajectories of an example (the Pinocchio engine as vddo runs it:
    the compiled loop where it qualifies)."""
    out = []
    for engine in ("mujoco", "pinocchio"):
        sc = build(_raw(name, engine), str(EXAMPLES / f"{name}.toml"))
        out.append((sc, sc.run(t_final=t_final)))
    return out


# joint constraints + phase law; Cartesian constraints + phase law; a Cartesian line + the
# energy law (the Panda, fingers locked); a per-joint controller with holds and an external
# torque on a robot with continuous joints (MuJoCo's vectors mapped, not the identity)
CASES = [
    ("planar3_joint_spiric", 1.0),
    ("planar3_cartesian_superellipse", 1.0),
    ("panda_line_energy", 0.4),
    ("double_pendulum_per_joint_holds", 1.0),
]


@pytest.mark.parametrize(("name", "t_final"), CASES)
def test_contact_free_runs_equal_the_pinocchio_engine(name, t_final):
    (sm, tm), (sp, tp) = _pair(name, t_final)
    assert tm.meta["loop"] == "python" and tm.meta["engine"] == "mujoco"
    assert "engine" not in tp.meta
    assert np.abs(tm.q - tp.q).max() <= 1e-6
    np.testing.assert_allclose(tm.tau, tp.tau, rtol=0, atol=1e-6)
    s = sm.summarize(tm)
    assert s["engine"] == "mujoco" and s["contact_ticks"] == 0 and s["max_contact_force"] == 0.0
    assert s["model_mismatch"]["M_relative"] < 1e-12
    assert s["verdict"] == sp.summarize(tp)["verdict"]


@pytest.mark.slow
@pytest.mark.parametrize("name", [c[0] for c in CASES] + ["planar3_table_near"])
def test_whole_contact_free_runs_equal_the_pinocchio_engine(name):
    (_, tm), (_, tp) = _pair(name, None)
    assert np.abs(tm.q - tp.q).max() <= 1e-6, np.abs(tm.q - tp.q).max()


@pytest.mark.core  # with the core off, plan() says that first
def test_the_compiled_loop_refuses_the_mujoco_plant():
    sc = scenario.load("planar3_table_near")
    assert isinstance(sc.simulator.plant, MujocoPlant)
    args, why = compiled.plan(sc.simulator)
    assert args is None and why == "the plant MujocoPlant is not built into the core"


def test_m_and_bias_equal_pinocchio_on_mapped_robots():
    """Locked fingers (Panda), continuous joints (their (cos, sin) slots mapped to MuJoCo's
    angle), rotor inertia in Pinocchio's model (TALOS' arm): M and c + g agree."""
    for name in ("panda", "double_pendulum_continuous", "talos_arm"):
        p = MujocoPlant(Robot.load(name))
        mm = p.model_mismatch
        assert mm["M_relative"] < 1e-12 and mm["bias_relative"] < 1e-12, (name, mm)
    assert not MujocoPlant(Robot.load("double_pendulum_continuous")).mj.identity


def _other_urdf(tmp_path: Path) -> Path:
    """planar_3dof whose MuJoCo extension takes the inertias from the geometry."""
    text = URDF.read_text().replace(
        '<robot name="planar_3dof">',
        '<robot name="planar_3dof"><mujoco><compiler inertiafromgeom="true"/></mujoco>',
    )
    f = tmp_path / "planar_3dof_geom.urdf"
    f.write_text(text)
    return f


def _scenario_on(tmp_path: Path, urdf: Path, extra: str = "") -> Path:
    text = (EXAMPLES / "planar3_joint_spiric.toml").read_text()
    text = text.replace('name = "planar_3dof"', f'urdf = "{urdf}"')
    text = text.replace("[simulation]", '[simulation]\nengine = "mujoco"')
    f = tmp_path / "s.toml"
    f.write_text(text + extra)
    return f


def test_a_robot_whose_mujoco_dynamics_differ_is_refused(tmp_path, capsys):
    f = _scenario_on(tmp_path, _other_urdf(tmp_path))
    with pytest.raises(ScenarioError, match=r"\[simulation.engine\].*M\[joint\d, joint\d\]"):
        scenario.load(str(f))
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "differ from Pinocchio's beyond 1e-09 relative" in err[0]


def test_mujocos_own_modelling_is_run_and_reported(tmp_path):
    extra = "\n[simulation.mujoco]\ndamping = 0.05\narmature = [0.0, 0.01, 0.0]\n"
    sc = scenario.load(str(_scenario_on(tmp_path, _other_urdf(tmp_path), extra)))
    s = sc.summarize(sc.run(t_final=0.2))
    mm = s["model_mismatch"]
    assert mm["own_modelling"] and mm["M_relative"] > 1e-3  # the geometry's inertias
    assert mm["damping"] == [0.05] * 3 and mm["armature"] == [0.0, 0.01, 0.0]
    assert s["verdict"] in VERDICTS


def test_damping_slows_the_free_robot():
    """MuJoCo's joint damping acts: with τ = 0 the arm falls from rest, less fast with damping
    (and exactly as Pinocchio without it)."""
    r = Robot.load("planar_3dof")
    q, v = np.array([0.5, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    free = MujocoPlant(r).acceleration(0.0, q, v, np.zeros(3))
    damped = MujocoPlant(r, options=MujocoOptions(damping=2.0)).acceleration(0.0, q, v, np.zeros(3))
    np.testing.assert_allclose(
        free, pin.aba(r.model, r.model.createData(), q, v, 0 * q), atol=1e-12
    )
    Minv = pin.computeMinverse(r.model, r.model.createData(), q)
    Minv = np.triu(Minv) + np.triu(Minv, 1).T
    np.testing.assert_allclose(damped - free, Minv @ (-2.0 * v), atol=1e-12)


def test_the_table_near_the_orbit_is_not_touched():
    sc = scenario.load("planar3_table_near")
    tr = sc.run(t_final=2.1)  # past the orbit's lowest point
    assert tr.logs["contact_count"].shape == (len(tr.tau),)
    s = sc.summarize(tr)
    assert s["contact_ticks"] == 0 and s["max_contact_force"] == 0.0
    assert not any("obstacle" in r for r in s["reasons"])


def test_a_table_in_the_orbit_blocks_it_with_a_reason():
    sc = scenario.load("planar3_table_blocks")
    tr = sc.run(t_final=2.1)  # the first touch is at t = 1.8 s
    c, f = tr.logs["contact_count"], tr.logs["contact_force"]
    assert np.isfinite(c).all() and (c > 0).any()
    # a contact may carry no force where the tool lifts off; none carries force without contact
    assert (f[c > 0] >= 0).all() and f.max() > 10.0 and (f[c == 0] == 0).all()
    s = sc.summarize(tr)
    assert s["contact_ticks"] == int((c > 0).sum()) and s["max_contact_force"] == f.max()
    assert s["verdict"] == "not_converged"
    assert any("touched an obstacle" in r and "blocks" in r for r in s["reasons"])
    assert s["integration_error_max"] < 0.02  # the soft contact is resolved by RK4


def test_a_start_inside_an_obstacle_ends_with_a_verdict(tmp_path):
    """The arm starts deep inside a box: the run ends (or diverges) with a verdict and a
    reason naming the contact, never with a crash."""
    text = (EXAMPLES / "planar3_table_near.toml").read_text()
    text = text.replace("position = [0.85, 0.0, 0.6]", "position = [0.0, 0.0, 1.4]")
    text = text.replace("size = [0.8, 0.6, 0.04]", "size = [2.0, 0.6, 0.6]")
    f = tmp_path / "inside.toml"
    f.write_text(text)
    sc = scenario.load(str(f))
    try:
        tr, div = sc.run(t_final=0.5), None
    except DivergenceError as e:
        tr, div = e.trajectory, e
    s = sc.summarize(tr, div)
    assert s["verdict"] in VERDICTS and s["verdict"] != "converged"
    assert s["contact_ticks"] > 0 and any("touched an obstacle" in r for r in s["reasons"])
    json.dumps(s)


def test_sweep_varies_the_engine_and_mujocos_damping(tmp_path):
    text = (EXAMPLES / "planar3_table_near.toml").read_text() + "\n[simulation.mujoco]\n"
    file = str(tmp_path / "s.toml")
    pts = sweep.grid(
        sweep.parse_vary(
            ["simulation.mujoco.damping=0:0.5:2", 'simulation.engine=["mujoco", "pinocchio"]']
        )
    )
    sweep.validate(text, file, pts)
    rows = [sweep.run_point(text, file, p, t_final=0.1) for p in pts]
    assert [r["verdict"] for r in rows if r["verdict"] == "error"] == [], rows
    # the damped MuJoCo point moved otherwise than the undamped one (the mean orbit error)
    assert rows[0]["orbit_rmse"] != rows[2]["orbit_rmse"]
    assert abs(rows[0]["orbit_rmse"] - rows[1]["orbit_rmse"]) < 1e-9  # the engines agree


def test_mujoco_warnings_are_kept_not_written_to_the_current_folder(tmp_path, monkeypatch):
    """MuJoCo's own handler appends its warnings to MUJOCO_LOG.TXT in the current folder (seen
    in the repository after a test run); vddo keeps them in MUJOCO_WARNINGS instead."""
    from vddo.plant.mujoco_model import MUJOCO_WARNINGS, mujoco_module

    monkeypatch.chdir(tmp_path)
    urdf = (
        '<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="0" upper="0" effort="1" velocity="1"/></joint></robot>'
    )
    n = len(MUJOCO_WARNINGS)
    mujoco_module().MjModel.from_xml_string(urdf)
    assert any("equal lower and upper limits" in w for w in MUJOCO_WARNINGS[n:])
    assert list(tmp_path.iterdir()) == []
