"""Issue 21: defaults a first try can trust — the energy law exact on average and started on its
level, its potential centred at home, orbits centred at home inside the limits, errors that
blame the right key."""

from importlib.resources import files

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main

from conftest import PLANAR_ENERGY

DEFAULT = (files("vddo.scenario") / "default_scenario.toml").read_text()
ENERGY = PLANAR_ENERGY


def test_the_energy_law_starts_on_its_level_and_predicts_by_default():
    sc = scenario.loads(ENERGY, "<e>")
    assert sc.controller.predict_dt == pytest.approx(0.001)  # predict on, for sampled energy
    assert any("predict = true by default" in n for n in sc.notes)
    tr = sc.run()
    H0 = sc.controller.nullspace.measure(
        __import__("vddo").TaskState(sc.cmap).update(sc.q0, sc.v0)
    )["H"]
    assert H0 == pytest.approx(1.0, rel=1e-12)  # v0 = Zᵀν₀ puts H = H_d at the start
    s = sc.summarize(tr)
    assert s["verdict"] == "converged" and s["energy_error_relative"] < 1e-3, s["reasons"]
    # and without the prediction (stated explicitly) the hold's bias is the criterion's size
    plain = scenario.loads(
        ENERGY.replace("t_final = 30.0", "t_final = 30.0\npredict = false"), "<e>"
    )
    s_plain = plain.summarize(plain.run())
    assert s_plain["energy_error_relative"] > 30 * s["energy_error_relative"]


def test_the_potential_is_centred_at_home_not_at_the_start():
    """q0 = [0.4, 0.05, -0.05]: the start's potential is ½k·0.4² = 0.4 J (the issue's case
    started at 0.0125 J because q_d followed the start)."""
    text = ENERGY.replace("t_final = 30.0", "t_final = 40.0\nq0 = [0.4, 0.05, -0.05]")
    sc = scenario.loads(text, "<e>")
    assert np.allclose(sc.controller.nullspace.potential.q_d, 0.0, atol=1e-9)
    s = sc.summarize(sc.run())
    assert s["verdict"] == "converged", s["reasons"]


def test_an_orbit_is_centred_at_home_and_kept_inside_the_limits(tmp_path):
    text = DEFAULT.replace(
        '[robot]\nname = "planar_3dof"',
        '[robot]\nname = "planar_3dof"\nq_default = [0.3, 0.0, 0.0]',
    )
    sc = scenario.loads(text, "<o>")
    assert sc.orbits[0].norm.theta_c == pytest.approx(0.3)
    assert any("orbit centre theta_c = 0.3" in n for n in sc.notes)
    # an explicit theta_c is the user's
    sc = scenario.loads(
        text.replace("alpha_theta = 2.0", "alpha_theta = 2.0\ntheta_c = 0.0"), "<o>"
    )
    assert sc.orbits[0].norm.theta_c == 0.0
    # TALOS's shoulder: home 0.2585 rad, limit 0.524, orbit ±0.5: moved inside
    sc = scenario.load("talos_fixed_joint_circle")
    c = sc.orbits[0].norm.theta_c
    assert c + 0.5 <= 0.524 - 0.02 * (0.524 + 1.571) + 1e-9 and c < 0.2585


def test_plain_vddo_at_rest_says_why_nothing_moves(tmp_path, capsys):
    f = tmp_path / "v.toml"
    f.write_text(
        DEFAULT.replace('type = "zda"', 'type = "vddo"')
        .replace("w_F = 0.01\nu0 = 30.0\n", "")
        .replace("q0 = [0.0, 0.2, -0.15]", "q0 = [0.0, 0.0, 0.0]")
    )
    assert (
        main(
            [
                "run",
                str(f),
                "--out",
                str(tmp_path / "r"),
                "--quiet",
                "--no-record",
                "--no-figures",
                "--t-final",
                "3",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "never left its start" in err and "v0" in err


def test_a_target_out_of_reach_blames_the_constraints_not_q0(tmp_path, capsys):
    text = """name = "reach"
[robot]
name = "planar_3dof"
[[constraint]]
type = "position"
axis = "x"
target = 50.0
[[constraint]]
type = "joint"
joint = "joint3"
[nullspace]
type = "phase"
coordinate = { type = "joint", joint = "joint1" }
[orbit]
type = "circle"
[law]
type = "zda"
[simulation]
dt = 0.001
t_final = 1.0
"""
    f = tmp_path / "r.toml"
    f.write_text(text)
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "[constraint]" in err and "q_default" in err and "[simulation.q0]" not in err, err
    assert "largest residual: [[constraint]] 0" in err, err  # the row out of reach, named
