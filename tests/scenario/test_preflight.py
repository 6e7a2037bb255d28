"""Issue 21: one pre-run analysis for ``vddo check`` and ``vddo run``: whatever check passes,
run does not refuse; every check warning is a run warning; a refusal names the key."""

import re
from importlib.resources import files

import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.scenario.preflight import preflight

from conftest import PLANAR_ENERGY, variant

DEFAULT = (files("vddo.scenario") / "default_scenario.toml").read_text()


def _both(tmp_path, f, capsys):
    """(exit of check, its stderr, exit of run, its stderr); the run has no figures or page."""
    rc_c = main(["check", str(f)])
    err_c = capsys.readouterr().err
    out = tmp_path / "run"
    rc_r = main(["run", str(f), "--out", str(out), "--quiet", "--no-record", "--no-figures"])
    err_r = capsys.readouterr().err
    return rc_c, err_c, rc_r, err_r


def _warnings(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("vddo: warning:")]


def test_a_hold_target_outside_the_limits_is_refused_by_both(tmp_path, capsys):
    f = variant(
        tmp_path, 'joint = "joint3"\ntarget = 0.0', 'joint = "joint3"\ntarget = 7.0', DEFAULT, 1
    )
    rc_c, err_c, rc_r, err_r = _both(tmp_path, f, capsys)
    assert rc_c == rc_r == 2
    for err in (err_c, err_r):
        assert "[[constraint]] 1 holds joint joint3 at target = 7" in err and "limits" in err
    assert not (tmp_path / "run").exists()


def test_an_orbit_beyond_the_joint_limits_is_warned_by_both(tmp_path, capsys):
    # θ ∈ ±7.5 rad on a joint limited to ±2π
    f = variant(tmp_path, "alpha_theta = 2.0", "alpha_theta = 0.2", DEFAULT, 1)
    rc_c, err_c, rc_r, err_r = _both(tmp_path, f, capsys)
    assert rc_c == rc_r == 0
    w = [x for x in _warnings(err_c) if "[orbit]" in x]
    assert w and "beyond its limits" in w[0] and w[0] in _warnings(err_r)


def test_a_zoh_capped_automatic_gain_is_warned_by_both(tmp_path, capsys):
    f = variant(tmp_path, "[constraint_controller]\nK_x = 16.0\nD_x = 4.0\n", "", DEFAULT, 1)
    f.write_text(f.read_text().replace("dt = 0.001", "dt = 0.05"))
    rc_c, err_c, rc_r, err_r = _both(tmp_path, f, capsys)
    assert rc_c == 0 and rc_r in (0, 3)  # at 50 ms the phase law itself diverges, warned first
    w = [x for x in _warnings(err_c) if "automatic constraint gains reach only" in x]
    assert w and w[0] in _warnings(err_r) and "[simulation] dt" in w[0]


def test_a_phase_joint_that_is_also_held_is_refused_by_both(tmp_path, capsys):
    f = variant(tmp_path, 'joint = "joint2"', 'joint = "joint1"', DEFAULT, 1)
    rc_c, err_c, rc_r, err_r = _both(tmp_path, f, capsys)
    assert rc_c == rc_r == 2
    for err in (err_c, err_r):
        assert "[nullspace] coordinate" in err and "cannot reach" in err, err


ENERGY = PLANAR_ENERGY.replace("t_final = 30.0", "t_final = 20.0")


def test_energy_start_and_settling_time_are_checked(tmp_path, capsys):
    f = tmp_path / "e.toml"
    # slow damping: the energy needs longer than t_final to settle
    f.write_text(ENERGY.replace("d_n = 8.0", "d_n = 0.05") + "v0 = [0.2, 0.0, 0.0]\n")
    rc_c, err_c, rc_r, err_r = _both(tmp_path, f, capsys)
    assert rc_c == rc_r == 0
    w = [x for x in _warnings(err_c) if "to reach 1 % of H_d" in x]
    assert w and w[0] in _warnings(err_r) and "t_final" in w[0]
    t = float(re.search(r"about ([\d.e+]+) s", w[0]).group(1))
    assert t > 20.0


@pytest.mark.parametrize("name", scenario.example_names())
def test_every_example_passes_the_preflight(name):
    sc = scenario.load(name)
    pf = preflight(sc)
    assert pf.blocking == [], pf.blocking
    assert pf.analysis is not None and pf.lines


def test_an_orbit_through_postures_too_heavy_to_hold_is_refused(capsys):
    """Bravo 7's joint 2 (effort limit 9 N·m) circled ±1 rad about its home: at θ = 2.06 rad
    gravity alone needs 1.14× its limit (the run saturated at 28× and missed the orbit)."""
    from first_try import SCENARIO

    sc = scenario.loads(SCENARIO.format(name="bravo7_gripper", joint="joint2", fixed=""), "<b>")
    pf = preflight(sc)
    assert (
        pf.blocking and "gravity load needs" in pf.blocking[0] and "joint joint2" in pf.blocking[0]
    )
    assert "alpha_theta" in pf.blocking[0]


ANTIPHASE = (files("vddo.examples") / "planar3_two_joints_antiphase.toml").read_text()


def test_k_phase_coordinates_are_reached_together():
    """Issue 26: the reach analysis of k phase coordinates projects every grid point of their
    orbits' ranges with all k coordinates fixed (n equations): on the example all 25 points
    of ±0.5 rad × ±0.5 rad are reached and [J; S] stays well conditioned."""
    pf = preflight(scenario.load("planar3_two_joints_antiphase"))
    assert pf.blocking == []
    line = next(ln for ln in pf.lines if "phase coordinates over their orbits' ranges" in ln)
    assert "[-0.5, 0.5] × [-0.5, 0.5]" in line
    assert 1.0 <= float(line.rsplit("= ", 1)[1]) < 10.0  # cond([J; S]) = 3.73 at the corners
    assert sum("orbit on joint joint" in ln for ln in pf.lines) == 2  # the joint ranges too


def test_k_phase_coordinates_held_by_a_constraint_are_refused_by_both(tmp_path, capsys):
    # the constraint holds joint 1 at 0 while coordinate 0 is joint 1: [J; S] is singular and
    # the grid points with θ₁ ≠ 0 are out of reach
    held = '[[constraint]]\ntype = "joint"\njoint = "joint1"\ntarget = 0.0\n'
    text = re.sub(r"\[\[constraint\]\]\n(.*\n){3}", held, ANTIPHASE, count=1)
    assert held in text
    f = tmp_path / "held.toml"
    f.write_text(text)
    rc_c, err_c, rc_r, err_r = _both(tmp_path, f, capsys)
    assert rc_c == rc_r == 2
    for err in (err_c, err_r):
        assert "[nullspace] coordinates" in err and "cannot reach" in err, err
    assert not (tmp_path / "run").exists()


def test_the_grid_of_k_coordinates():
    from vddo.scenario.preflight import _grid

    r = [(-1.0, 1.0), (0.0, 2.0)]
    g = _grid(r)
    assert g.shape == (25, 2) and {tuple(p) for p in g} >= {(-1.0, 0.0), (1.0, 2.0), (0.0, 1.0)}
    g4 = _grid([(-1.0, 1.0)] * 4)  # beyond 3: each coordinate at its two ends, 2k + 1 points
    assert g4.shape == (9, 4) and (g4[0] == 0).all()
    assert sorted(map(tuple, g4[1:])) == sorted(
        tuple(e if j == i else 0.0 for j in range(4)) for i in range(4) for e in (-1.0, 1.0)
    )
