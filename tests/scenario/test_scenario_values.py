"""Issue 20, part 6: values are checked where they are read. A hostile scenario value — an
integer too large for its field or below its range, NaN, a wrong-length per-joint vector, a
string or a table where numbers go, arrays nested thousands deep — is one line
``vddo: error: FILE: [table.key] ...``, exit 2, with nothing written, through ``vddo run`` and
``vddo check`` alike."""

import math

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.dynamics.friction import Friction
from vddo.exceptions import ConfigError, ScenarioError
from vddo.scenario.table import INT64, Table, brief, check_document

GOOD = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
Q0 = "q0 = [0.0, 0.2, -0.15]"  # the last line of [simulation]: keys and tables go after it
ROBOT = 'name = "planar_3dof"'
DEEP = "[" * 3000 + "1.0" + "]" * 3000
HUGE = "1000000000000000000000000000000"  # 10³⁰: beyond int64, and any count

# (text replaced, replacement, the key path the one line must name, a word of its message)
CASES = {
    "K_omega_huge_int": ("K_omega = 100.0", f"K_omega = {HUGE}", "[law.K_omega]", "64-bit"),
    "K_omega_4000_digits": ("K_omega = 100.0", "K_omega = " + "9" * 4000, "[law.K_omega]", "bits"),
    "K_omega_5000_digits": (
        "K_omega = 100.0",
        "K_omega = " + "9" * 5000,
        "[law.K_omega] (line",
        "4300 digits",
    ),
    "substeps_huge": (Q0, f"{Q0}\nsubsteps = {HUGE}", "[simulation.substeps]", "64-bit"),
    "substeps_absurd": (Q0, f"{Q0}\nsubsteps = 100000000", "[simulation.substeps]", "1024"),
    "substeps_zero": (Q0, f"{Q0}\nsubsteps = 0", "[simulation.substeps]", "'auto'"),
    "substeps_negative": (Q0, f"{Q0}\nsubsteps = -3", "[simulation.substeps]", "'auto'"),
    "seed_negative": (Q0, f"{Q0}\nseed = -1", "[simulation.seed]", "2⁶³ − 1"),
    "seed_negative_noisy": (
        Q0,
        f"{Q0}\nnoise_std = 0.1\nseed = -5",
        "[simulation.seed]",
        "[0, 2⁶³ − 1]",
    ),
    "seed_huge": (Q0, f"{Q0}\nseed = {HUGE}", "[simulation.seed]", "64-bit"),
    "seed_int64_overflow": (Q0, f"{Q0}\nseed = {2**63}", "[simulation.seed]", "64-bit"),
    "seed_float": (Q0, f"{Q0}\nseed = 1.5", "[simulation.seed]", "integer"),
    "q0_3000_deep": (Q0, f"q0 = {DEEP}", "[simulation.q0] (line", "nested too deeply"),
    "v0_3000_deep_tables": (
        Q0,
        f"{Q0}\nv0 = " + "{a = " * 3000 + "1" + "}" * 3000,
        "[simulation.v0] (line",
        "nested too deeply",
    ),
    "q0_20_deep": (Q0, "q0 = " + "[" * 20 + "1.0" + "]" * 20, "[simulation.q0]", "nested"),
    "q0_huge_int": (Q0, f"q0 = [0.0, 0.2, {HUGE}]", "[simulation.q0]", "64-bit"),
    "q0_string": (Q0, 'q0 = [0.0, "0.2", -0.15]', "[simulation.q0]", "array of numbers"),
    "q0_table": (Q0, "q0 = [0.0, {a = 1}, -0.15]", "[simulation.q0]", "array of numbers"),
    "q0_nested": (Q0, "q0 = [[0.0], [0.2], [-0.15]]", "[simulation.q0]", "array of numbers"),
    "q0_nan": (Q0, "q0 = [0.0, nan, -0.15]", "[simulation.q0]", "array of numbers"),
    "v0_inf": (Q0, f"{Q0}\nv0 = [0.0, inf, 0.0]", "[simulation.v0]", "array of numbers"),
    "K_x_deep": ("K_x = 16.0", f"K_x = {DEEP}", "[constraint_controller.K_x]", "too deeply"),
    "K_x_length": ("K_x = 16.0", "K_x = [16.0, 1.0, 2.0]", "[constraint_controller.K_x]", "2"),
    "K_x_3x3": (
        "K_x = 16.0",
        "K_x = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        "[constraint_controller.K_x]",
        "2×2",
    ),
    "K_x_not_positive": ("K_x = 16.0", "K_x = -1.0", "[constraint_controller.K_x]", "definite"),
    "D_x_not_symmetric": (
        "D_x = 4.0",
        "D_x = [[1.0, 2.0], [0.0, 1.0]]",
        "[constraint_controller.D_x]",
        "symmetric",
    ),
    "locked_string": (
        ROBOT,
        f'{ROBOT}\nlocked_joints = {{ joint3 = "a" }}',
        "[robot.locked_joints.joint3]",
        "number",
    ),
    "locked_nan": (
        ROBOT,
        f"{ROBOT}\nlocked_joints = {{ joint3 = nan }}",
        "[robot.locked_joints.joint3]",
        "number",
    ),
    "locked_array": (
        ROBOT,
        f"{ROBOT}\nlocked_joints = {{ joint3 = [0.1] }}",
        "[robot.locked_joints.joint3]",
        "number",
    ),
    "locked_not_a_table": (
        ROBOT,
        f"{ROBOT}\nlocked_joints = [1]",
        "[robot.locked_joints]",
        "table",
    ),
    "base_pose_length": (ROBOT, f"{ROBOT}\nbase_pose = [1.0]", "[robot.base_pose]", "needs 7"),
    "q_default_length": (ROBOT, f"{ROBOT}\nq_default = [1.0]", "[robot.q_default]", "nq = 3"),
    "package_dir_nul": (
        ROBOT,
        f'{ROBOT}\npackage_dirs = ["a\\u0000b"]',
        "[robot.package_dirs]",
        "NUL",
    ),
    "urdf_nul": (ROBOT, 'urdf = "a\\u0000b.urdf"', "[robot.urdf]", "NUL"),
    "urdf_too_long": (ROBOT, f'urdf = "{"a" * 5000}.urdf"', "[robot.urdf]", "too long"),
    "robot_name_too_long": (ROBOT, f'name = "{"a" * 5000}"', "[robot.name]", "too long"),
    "ee_frame_unknown": (ROBOT, f'{ROBOT}\nee_frame = "nope"', "[robot.ee_frame]", "'nope'"),
    "frame_unknown": (
        'coordinate = { type = "joint", joint = "joint1" }',
        'coordinate = { type = "position", frame = "nope", axis = "x" }',
        "[nullspace.coordinate.frame]",
        "'nope'",
    ),
    "description_nul": ('description = "', 'description = "\\u0000', "[description]", "NUL"),
    "plant_viscous_length": (
        Q0,
        f"{Q0}\n[simulation.plant]\nviscous = [1.0, 2.0]",
        "[simulation.plant.viscous]",
        "nv = 3",
    ),
    "plant_coulomb_length": (
        Q0,
        f"{Q0}\n[simulation.plant]\ncoulomb = [1.0, 2.0, 3.0, 4.0]",
        "[simulation.plant.coulomb]",
        "nv = 3",
    ),
    "plant_viscous_nested": (
        Q0,
        f"{Q0}\n[simulation.plant]\nviscous = [[1.0, 2.0, 3.0]]",
        "[simulation.plant.viscous]",
        "a number or an array",
    ),
    "plant_eps_inf": (
        Q0,
        f"{Q0}\n[simulation.plant]\neps = inf",
        "[simulation.plant.eps]",
        "number",
    ),
    "compensation_viscous_length": (
        Q0,
        f"{Q0}\n[controller.friction_compensation]\nviscous = [1.0]",
        "[controller.friction_compensation.viscous]",
        "nv = 3",
    ),
    "compensation_coulomb_string": (
        Q0,
        f'{Q0}\n[controller.friction_compensation]\ncoulomb = ["a", 1.0, 1.0]',
        "[controller.friction_compensation.coulomb]",
        "a number or an array",
    ),
    "external_tau_length": (
        Q0,
        f"{Q0}\n[[simulation.external]]\nt_start = 0.0\nt_end = 0.05\ntau = [1.0]",
        "[simulation.external[0].tau]",
        "nv = 3",
    ),
    "hold_joint_not_a_name": (
        Q0,
        f"{Q0}\n[[simulation.hold]]\nt_start = 0.0\nt_end = 0.05\njoints = [1]",
        "[simulation.hold[0].joints]",
        "unknown joint 1",
    ),
    "hold_joints_string": (
        Q0,
        f'{Q0}\n[[simulation.hold]]\nt_start = 0.0\nt_end = 0.05\njoints = "joint1"',
        "[simulation.hold[0].joints]",
        "array of joint names",
    ),
    "hold_not_a_table": (Q0, f"{Q0}\nhold = [1, 2]", "[simulation.hold[0]]", "table"),
}


def _refused(capsys, argv, key, needle):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, (rc, err)
    assert "Traceback" not in err
    assert err.startswith("vddo: error:") and err.count("\n") == 1, err
    assert key in err and needle in err, err
    assert len(err) < 600, err  # a value is shown cut, not as its 4000 digits


@pytest.mark.parametrize("case", list(CASES))
def test_bad_value_is_one_line_naming_its_key(tmp_path, monkeypatch, capsys, case):
    old, new, key, needle = CASES[case]
    assert old in GOOD, old
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(GOOD.replace(old, new, 1))
    out = tmp_path / "out"
    argv = ["run", "s.toml", "--out", str(out), "--quiet", "--t-final", "0.1"]
    _refused(capsys, argv, key, needle)
    _refused(capsys, ["check", "s.toml"], key, needle)
    _refused(capsys, ["run", "s.toml", "--quiet", "--t-final", "0.1"], key, needle)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]  # no out/, no results/


def test_the_edges_of_the_ranges_are_accepted():
    """The checks refuse what is out of range, not what is at its edge."""
    text = GOOD.replace(Q0, f"{Q0}\nseed = {2**63 - 1}\nsubsteps = 1\nnoise_std = 0.01")
    text = text.replace("K_omega = 100.0", "K_omega = 100")  # an integer where a float is read
    sc = scenario.loads(text, "edge.toml")
    assert sc.simulator.seed == 2**63 - 1 and sc.simulator.substeps_requested == 1
    assert sc.run(t_final=0.01).t.size > 1  # the NumPy generator takes the largest seed
    with_plant = GOOD.replace(
        Q0, f"{Q0}\n[simulation.plant]\nviscous = [0.1, 0.2, 0.3]\ncoulomb = 0.5"
    )
    fr = scenario.loads(with_plant, "p.toml").simulator.plant.friction
    assert np.allclose(fr._bv, [0.1, 0.2, 0.3]) and np.allclose(fr._bc, 0.5)
    locked = GOOD.replace(ROBOT, f"{ROBOT}\nlocked_joints = {{ joint3 = 1 }}").replace(
        Q0, "q0 = [0.0, 0.2]"
    )
    locked = locked.replace('[[constraint]]\ntype = "joint"\njoint = "joint3"\ntarget = 0.0\n', "")
    assert scenario.loads(locked, "l.toml").robot.nq == 2


def test_table_getters_check_range_size_and_type():
    t = Table({"n": 7, "big": 2**80, "v": [1, 2.5], "g": [[1, 0], [0, 1]], "s": "a\x00"}, "x", "f")
    assert t.get("n", int, bounds=(0, 7)) == 7
    with pytest.raises(ScenarioError, match=r"\[x.n\] must be an integer in \[0, 6\]") as e:
        t.get("n", int, bounds=(0, 6))
    assert e.value.key == "x.n" and e.value.file == "f"
    with pytest.raises(ScenarioError, match=r"\[x.big\] must be an integer in \[−2⁶³, 2⁶³ − 1\]"):
        t.get("big", int)
    assert t.get("big", float) == 2.0**80  # a float key takes any integer a double holds
    assert t.get("v", "vector", size=2).tolist() == [1.0, 2.5]
    with pytest.raises(ScenarioError, match=r"\[x.v\] has 2 entries; needs 3 \(one per joint\)"):
        t.get("v", "vector", size=3, per="one per joint")
    assert t.get("g", "gain", size=2).shape == (2, 2)
    with pytest.raises(ScenarioError, match=r"\[x.g\] is a 2×2 matrix; needs 3×3"):
        t.get("g", "gain", size=3)
    with pytest.raises(ScenarioError, match=r"\[x.v\] has 2 entries; needs 3"):
        t.get("v", "gain", size=3)
    with pytest.raises(ScenarioError, match=r"\[x.s\] contains a NUL character"):
        t.get("s", str)
    with pytest.raises(ScenarioError, match=r"\[x.g\] must be an array of numbers"):
        t.get("g", "vector")


def test_numbers_refuses_each_value_at_its_own_key():
    t = Table({"locked": {"a": 1, "b": 0.5}}, "robot", "f")
    assert t.numbers("locked") == {"a": 1.0, "b": 0.5}
    assert Table({}, "robot", "f").numbers("locked", default={}) == {}
    for bad in ["x", math.nan, math.inf, [1.0], {"c": 1}, True]:
        with pytest.raises(ScenarioError, match=r"\[robot.locked.b\] must be a number") as e:
            Table({"locked": {"a": 1, "b": bad}}, "robot", "f").numbers("locked")
        assert e.value.key == "robot.locked.b"


def test_brief_keeps_an_error_one_short_line():
    assert brief(10**400).endswith("…") and len(brief(10**400)) == 60
    assert brief(np.array([1.0, 2.0])) == "[1.0, 2.0]"
    assert brief("x") == "'x'"


def test_document_check_names_the_deep_or_huge_value():
    deep = v = []
    for _ in range(40):
        v.append([])
        v = v[0]
    with pytest.raises(ScenarioError, match=r"\[simulation.q0\] tables or arrays nested more"):
        check_document({"simulation": {"q0": deep}}, "f")
    doc = {"constraint": [{"type": "joint"}, {"target": [1.0, INT64[1] + 1]}]}
    with pytest.raises(ScenarioError, match=r"\[constraint\[1\].target\] is an integer of 64 bits"):
        check_document(doc, "f")
    check_document({"a": [INT64[0], INT64[1]], "b": {"c": [[1.0, 2.0]]}}, "f")  # in range: fine


def test_friction_refuses_a_wrong_length_or_a_string():
    assert Friction([0.1, 0.2, 0.3]).bind(3).active
    for bad in ([1.0, 2.0], [[1.0, 2.0, 3.0]], "a", [math.nan, 0.0, 0.0], [1.0, "a", 2.0]):
        with pytest.raises(ConfigError, match="friction viscous must be a finite number or 3"):
            Friction(viscous=bad).bind(3)
    with pytest.raises(ConfigError, match="friction coulomb"):
        Friction(coulomb=[1.0] * 4).bind(3)
