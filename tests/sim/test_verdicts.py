"""Issue 21: a verdict that means settled, the right diagnosis, orbits the law can follow."""

import dataclasses
import json
import re

import numpy as np
import pytest

import vddo
from vddo import scenario
from vddo.cli.commands import main
from vddo.phase.orbits import FormulaOrbit, closed_orbit_problem, vertical_tangent_problem


def _default_text() -> str:
    from importlib.resources import files

    return (files("vddo.scenario") / "default_scenario.toml").read_text()


def _energy_run(t_final: float):
    """The planar arm's joint-space energy case, sampled, d_n small: H̃ rises through zero on
    its way to a steady +8 % bias (the zero-order hold's)."""
    robot = vddo.Robot.load("planar_3dof")
    cmap = vddo.ConstraintMap(
        robot, [vddo.JointOffset(robot, "joint2"), vddo.JointOffset(robot, "joint3")]
    )
    law = vddo.TaskController(
        robot,
        cmap,
        vddo.ConstraintPD(2, K_x=0.25, D_x=0.75),
        vddo.EnergyLaw(vddo.JointPotential(robot, k_n=5.0), d_n=0.25, H_d=1.0),
        sampled=True,
    )
    sim = vddo.Simulator(vddo.Plant(robot), law, dt=0.002)
    tr = sim.run(np.array([0.4, 0.6, -0.5]), None, t_final=t_final)
    return tr, robot, cmap


def test_an_error_passing_through_its_tolerance_is_still_settling():
    tr, robot, cmap = _energy_run(21.0)
    s = vddo.summarize(tr, robot, cmap, H_d=1.0)
    # the mean over the last 2 s is within 1 %: the old verdict's energy criterion held
    assert s["energy_error_relative"] < 0.01
    e0, e1 = s["settling"]["halves"]["energy_error_relative"]
    assert abs(e1 - e0) > 0.1 * 0.01 and s["settling"]["tested"]
    assert s["verdict"] == "not_converged"
    assert any(r.startswith("still settling: energy error") for r in s["reasons"]), s["reasons"]
    assert s["criteria"]["settle_fraction"] == 0.1
    # and where it really settles, it says so: the steady bias, not a pass
    tr, robot, cmap = _energy_run(60.0)
    s = vddo.summarize(tr, robot, cmap, H_d=1.0)
    assert s["energy_error_relative"] > 0.05 and s["verdict"] == "not_converged"


def test_a_recovery_within_the_window_before_is_settled():
    """The interaction example: a hold ends 3.2 s before the end; the last window is steady."""
    sc = scenario.load("vertical1_human_interaction")
    s = sc.summarize(sc.run())
    h = s["settling"]["halves"]["orbit_distance_rms"]
    assert abs(h[1] - h[0]) < 0.1 * 0.05 and s["verdict"] == "converged", s["reasons"]


def test_a_tick_rate_oscillation_is_named_as_the_zoh_limit(tmp_path, capsys):
    f = tmp_path / "d.toml"
    f.write_text(_default_text().replace("dt = 0.001", "dt = 0.0025"))
    assert main(["run", str(f), "--out", str(tmp_path / "r"), "--quiet", "--no-record"]) == 0
    err = capsys.readouterr().err
    assert "tick-rate oscillation" in err and "2.39 ms" in err and "raise substeps" not in err
    summ = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summ["verdict"] == "not_converged" and summ["tick_oscillation"]["amplitude"] > 1.0
    assert summ["qv_consistency_max"] < 0.02  # the q–v check no longer divides 1e-7 by 1e-7


def test_a_run_at_the_default_dt_has_no_tick_oscillation():
    sc = scenario.loads(_default_text(), "<default>")
    s = sc.summarize(sc.run(t_final=4.0))
    assert s["tick_oscillation"] is None and s["verdict"] == "converged", s["reasons"]


def test_a_state_that_runs_away_without_a_nan_is_diverged():
    sc = scenario.loads(_default_text(), "<default>")
    tr = sc.run(t_final=4.0)
    s = sc.summarize(tr)
    assert s["verdict"] == "converged" and s["max_joint_travel"] < 100, s["reasons"]
    far = dataclasses.replace(tr, q=tr.q + np.linspace(0, 300.0, len(tr.q))[:, None])
    s = sc.summarize(far)
    assert s["verdict"] == "diverged" and "ran away" in s["reasons"][0]
    assert s["max_joint_travel"] == pytest.approx(300.0, rel=1e-9, abs=0.5)


BAD = "tb**2 + 0.5*wb**2 + 0.1*sin(tb)*wb - 1"


def test_an_orbit_with_a_vertical_tangent_off_omega_zero_is_refused(tmp_path, capsys):
    why = vertical_tangent_problem(FormulaOrbit(BAD))
    assert why is not None and "away from ω = 0" in why
    at = re.search(r"\(θ̄, ω̄\) = \(([-\d.e]+), ([-\d.e]+)\)", why)
    tb, wb = float(at.group(1)), float(at.group(2))
    # it is a point of the curve where ∂ξ/∂ω̄ = wb + 0.1 sin(tb) vanishes
    assert (
        abs(wb + 0.1 * np.sin(tb)) < 1e-2
        and abs(tb**2 + 0.5 * wb**2 + 0.1 * np.sin(tb) * wb - 1) < 1e-2
    )
    text = re.sub(
        r'type = "spiric"[^\[]*',
        f'type = "formula"\nformula = "{BAD}"\n\n',
        _default_text(),
        count=1,
    )
    f = tmp_path / "f.toml"
    f.write_text(text)
    for cmd in (["check", str(f)], ["run", str(f), "--out", str(tmp_path / "r"), "--quiet"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "[orbit]" in err and "∂ξ/∂ω̄ vanishes" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "orbit",
    [
        vddo.Ellipse(),
        vddo.SuperEllipse(4.0),
        vddo.SpiricSection(),
        FormulaOrbit("tb**2 + wb**2 + 0.3*tb*wb**2 - 1"),  # even in wb: tangents at ω = 0
    ],
    ids=["circle", "superellipse", "spiric", "formula_even"],
)
def test_orbits_the_law_can_follow_pass(orbit):
    assert closed_orbit_problem(orbit) is None
