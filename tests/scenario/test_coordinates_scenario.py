"""[nullspace] type = "phase" with [[nullspace.coordinates]] and [nullspace.coupling]: what the
loader builds, the default start, and every refusal (one line, exit 2, nothing written)."""

import copy
import json
import tomllib

import numpy as np
import pytest

from vddo import ScenarioError, scenario
from vddo.cli.commands import main
from vddo.control import PhaseCoordinatesLaw
from vddo.core import core
from vddo.phase.coupling import wrap
from vddo.scenario.build import build
from vddo.sim import compiled
from vddo.task import PhaseCoordinateMap, TaskState

from conftest import one_error_line, variant

EXAMPLE = (scenario.examples_dir() / "planar3_two_joints_antiphase.toml").read_text()


def test_the_example_builds_k_coordinates_for_the_compiled_loop():
    sc = scenario.load("planar3_two_joints_antiphase")
    law = sc.controller.nullspace
    assert isinstance(sc.cmap, PhaseCoordinateMap) and isinstance(law, PhaseCoordinatesLaw)
    assert (sc.cmap.m, sc.cmap.null_dim) == (1, 2)
    assert sc.orbit_coordinates == ["joint joint1", "joint joint2"]
    assert law.coupling.pairs == [(0, 1)] and law.coupling.phase_offset[0] == np.pi
    assert any("2 phase coordinates" in n for n in sc.notes)
    if core is None:  # the core not built: the Python loop, and plan says why
        assert compiled.plan(sc.simulator)[0] is None
        return
    spec = sc.controller.core_spec()
    assert len(spec.coordinates) == 2 and spec.phase is None and spec.energy is None
    assert len(spec.phase_coordinates.laws) == 2
    assert spec.phase_coordinates.coupling.pairs == [(0, 1)]
    plan, why = compiled.plan(sc.simulator)
    assert plan is not None, why


def test_without_a_start_each_coordinate_starts_at_rest_in_step():
    """No q0/v0: on the submanifold, each joint at its orbit's point at rest, the coupled pair
    at the rest points that match its offset (π: opposite ends), so the phase error starts at 0."""
    text = EXAMPLE.split("q0 =")[0]  # the [simulation] table without q0 and v0
    sc = scenario.loads(text, "start.toml")
    ts = TaskState(sc.cmap).update(sc.q0, sc.v0)
    assert np.abs(ts.x).max() < 1e-10 and not np.any(sc.v0)
    np.testing.assert_allclose(ts.s, [0.5, -0.5], atol=1e-9)  # θ̄ = +1 and −1
    phi = sc.controller.nullspace.coupling.phases(ts.s, ts.s_dot)
    assert abs(wrap(phi[1] - phi[0] - np.pi)) < 1e-9
    e = sc.run(t_final=1.0).logs["phase_error"][:, 0]
    # the ZDA smoothers' common u₋₁ (the orbit's peak acceleration, +2 rad/s² for both) is right
    # for one end only: a transient, which the coupling takes back
    assert abs(e[0]) < 1e-9 and np.abs(e).max() < 0.2 and abs(e[-1]) < 0.5 * np.abs(e).max()


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        (  # a second constraint row: m = 2 for k = 2 on n = 3
            "target = 0.0\n\n[nullspace]",
            'target = 0.0\n\n[[constraint]]\ntype = "joint"\njoint = "joint3"\n\n[nullspace]',
            "need n − k = 1 constraint rows; [[constraint]] gives 2",
        ),
        (
            '[nullspace]\ntype = "phase"',
            '[nullspace]\ntype = "energy"',
            "choices: 'phase'",
        ),
        (
            '[nullspace]\ntype = "phase"',
            '[nullspace]\ntype = "phase"\ncoordinate = { type = "joint", joint = "joint1" }',
            "not both",
        ),
        ("[nullspace.coupling]", '[orbit]\ntype = "circle"\n\n[nullspace.coupling]', "[orbit]"),
        ("pairs = [[0, 1]]", "pairs = [[0, 2]]", "two different coordinate indices in [0, 1]"),
        ("pairs = [[0, 1]]", "pairs = [0, 1]", "[i, j] index pairs"),
        (
            "phase_offset = [3.141592653589793]",
            "phase_offset = [3.14, 0.0]",
            "one per pair (1)",
        ),
        ("gain = 1.0 ", "gain = 1.5 ", "gain must be in (0, 1]"),
        ("gain = 1.0 ", "gain = -1.0 ", "must be > 0"),
        ("gain = 1.0 ", "gain = 1.0\nlag = 2 ", "[nullspace.coupling.lag] unknown key"),
        (
            'law = { type = "zda", K_omega = 40.0 }\n\n[nullspace.coupling]',
            'law = { type = "zda", K_omega = 40.0 }\nperiod = 3.0\n\n[nullspace.coupling]',
            "[nullspace.coordinates[1].period] unknown key",
        ),
        (
            'coordinate = { type = "joint", joint = "joint2" }',
            'coordinate = { type = "joint", joint = "joint9" }',
            "joint9",
        ),
        (  # the same joint twice: [J; S] is singular everywhere, said as what it is
            'coordinate = { type = "joint", joint = "joint2" }',
            'coordinate = { type = "joint", joint = "joint1" }',
            "'joint joint1' is given more than once",
        ),
    ],
)
def test_refusals_are_one_line_and_exit_2(tmp_path, monkeypatch, capsys, old, new, needle):
    f = variant(tmp_path, old, new, EXAMPLE, count=1)
    with pytest.raises(ScenarioError) as e:
        scenario.load(f)
    assert needle in str(e.value) and "\n" not in str(e.value), str(e.value)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(f), "--quiet", "--out", "out"]) == 2
    assert needle in one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_one_coordinate_or_all_of_them_are_refused():
    raw = tomllib.loads(EXAMPLE)
    one = copy.deepcopy(raw)
    one["nullspace"]["coordinates"].pop()
    del one["nullspace"]["coupling"]
    with pytest.raises(ScenarioError, match="for two or more"):
        build(one, "one.toml")
    three = copy.deepcopy(raw)  # the three joints: no constraint row is left
    extra = copy.deepcopy(three["nullspace"]["coordinates"][1])
    extra["coordinate"]["joint"] = "joint3"
    three["nullspace"]["coordinates"].append(extra)
    with pytest.raises(ScenarioError, match="leave no constraint row"):
        build(three, "three.toml")


def test_the_terminal_summary_shows_each_coordinate_and_pair(tmp_path, monkeypatch, capsys):
    """A k-coordinate run prints each coordinate's orbit distance and each pair's phase error
    beside the verdict (they were in summary.json only); a one-coordinate run prints neither."""
    monkeypatch.chdir(tmp_path)
    flags = ["--no-record", "--no-figures"]
    assert (
        main(["run", "planar3_two_joints_antiphase", "--t-final", "2", *flags, "--out", "k"]) == 0
    )
    out = capsys.readouterr().out
    rows = dict(ln.split() for ln in out.splitlines() if ln.startswith("  ") and "[" in ln)
    assert set(rows) == {"orbit_distance_rms[0]", "orbit_distance_rms[1]", "phase_error_rms[0,1]"}
    summary = json.loads((tmp_path / "k" / "summary.json").read_text())
    assert float(rows["phase_error_rms[0,1]"]) == pytest.approx(
        summary["phase_pairs"][0]["phase_error_rms"], rel=1e-3
    )
    assert main(["run", "--t-final", "1", *flags, "--out", "d"]) in (0, 3)
    assert "[0]" not in capsys.readouterr().out
