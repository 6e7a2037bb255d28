"""Robots that used to end in a traceback, and a pre-run analysis bounded at large n.

- example-robot-data robots with duplicate frame names (a joint and a link named alike),
  inconsistent limits, no joint but the free flyer, or an SDF model: ``vddo inspect`` ends with
  its report or one ``vddo: error:`` line, exit 0 or 2;
- URDFs the parser complains about: one line naming the file, with what urdfdom printed on fd 2
  folded in (nothing else on stderr);
- the stability analysis before a run of a 200-joint chain: seconds, not hours.
"""

import time

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.bench import chain_urdf
from vddo.cli.commands import main
from vddo.control.gains import OMEGA_X_DT
from vddo.model import Robot, erd_names
from vddo.sim import stability
from vddo.sim.zoh import (
    RadiusFunction,
    dense_limit_evaluations,
    dense_radii,
    modal_pairs,
    zoh_matrix,
    zoh_stability_limit,
)


def _inspect(capfd, *argv):
    """(exit code, stdout, stderr) of ``vddo inspect ...``, fd-level output included (what a
    C++ library writes to fd 2 shows up here too)."""
    rc = main(["inspect", *argv])
    out, err = capfd.readouterr()
    return rc, out, err


def _clean_end(rc, out, err, what):
    assert rc in (0, 2), (what, rc, err)
    assert "Traceback" not in out + err, (what, err)
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vddo: error: "), (what, err)
    else:
        assert out.startswith("robot "), (what, out)


def _inspect_as_a_user_would(capfd, name):
    """``vddo inspect NAME``, and with ``--fixed-base`` where the error says to weld the base."""
    rc, out, err = _inspect(capfd, name)
    _clean_end(rc, out, err, name)
    if rc == 2 and "--fixed-base" in err:
        rc, out, err = _inspect(capfd, name, "--fixed-base")
        _clean_end(rc, out, err, f"{name} --fixed-base")
    return rc, out, err


# what each ends with: a report (0) or one error line naming why (2, with these words)
TROUBLE = {
    "anymal_c": (0, None),  # duplicate frame names in the reduction that welds the base
    "b1_z1": (0, None),
    "so100": (0, None),
    "talos_legs": (0, None),  # lower velocity limits above the upper ones
    "hector": (2, "no joint besides its free-flyer base"),
    "iris": (2, "no joint besides its free-flyer base"),
    "cassie": (2, "is an SDF model"),  # no SDFormat in this Pinocchio
}


@pytest.mark.parametrize("name", sorted(TROUBLE))
def test_robots_that_ended_in_a_traceback_end_cleanly(name, capfd):
    rc, out, err = _inspect_as_a_user_would(capfd, name)
    want, words = TROUBLE[name]
    if want == 2 and rc == 0:  # cassie on a Pinocchio built with SDFormat: a report is fine
        assert name == "cassie"
        return
    assert rc == want, (name, err)
    if words:
        assert words in err and repr(name) in err, err
    else:
        assert err == "", err  # nothing from the parsers either
        assert f"robot {name!r}: nq = " in out and "cond(M) = " in out


def test_duplicate_frame_names_survive_welding_and_the_body_frame_is_chosen():
    r = Robot.load("anymal_c", fixed_base=True)
    kinds = dict((t, i) for i, t in r.frame_choices("LF_HAA"))
    assert set(kinds) == {"BODY", "JOINT"}  # both kept, under their own name
    assert r.frame_id("LF_HAA") == kinds["BODY"]
    assert not any("\x1f" in f.name for f in r.model.frames)  # the reduction's names are gone
    # locking a joint whose name a link shares: its frame becomes a FIXED_JOINT one
    r2 = Robot.load("anymal_c", fixed_base=True, locked_joints={"LF_HAA": 0.1})
    assert r2.nv == r.nv - 1
    assert {t for _, t in r2.frame_choices("LF_HAA")} == {"BODY", "FIXED_JOINT"}
    assert r2.frame_id("LF_HAA") == next(i for i, t in r2.frame_choices("LF_HAA") if t == "BODY")


def test_a_link_named_like_a_joint_in_a_urdf_can_be_locked_and_used(tmp_path):
    text = chain_urdf(3).replace('"l2"', '"j2"')  # link l2 is now "j2", like the joint
    f = tmp_path / "dup.urdf"
    f.write_text(text)
    r = Robot.load(f, locked_joints={"j3": 0.2})
    ids = r.frame_choices("j2")
    assert [t for _, t in ids] == ["JOINT", "BODY"]
    assert r.frame_id("j2") == ids[1][0]
    # the BODY frame is the link: its placement follows the joint j2's child
    s = r.update(np.array([0.0, 0.0]), np.zeros(2))
    assert s.data.oMf[r.frame_id("j2")].translation[2] == pytest.approx(1 / 3)


def test_a_non_utf8_joint_name_is_one_line_naming_the_file(tmp_path, capfd):
    f = tmp_path / "latin.urdf"
    f.write_bytes(chain_urdf(3).replace('name="j2"', 'name="j\xff2"').encode("latin-1"))
    rc, out, err = _inspect(capfd, str(f))
    _clean_end(rc, out, err, "latin")
    assert rc == 2 and str(f) in err and "UTF-8" in err and "0xff" in err, err
    assert out == ""


def test_what_the_urdf_parser_prints_is_folded_into_the_one_line(tmp_path, capfd):
    f = tmp_path / "axis.urdf"
    f.write_text(chain_urdf(2).replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1"/>', 1))
    rc, out, err = _inspect(capfd, str(f))
    _clean_end(rc, out, err, "axis")
    assert rc == 2 and str(f) in err
    assert "Malformed axis element for joint [j1]" in err, err  # urdfdom's own words
    assert "at line" not in err and "Error:" not in err  # but not its C++ source lines


def test_a_urdf_that_loads_despite_the_parser_says_so_in_a_note(tmp_path, capfd):
    f = tmp_path / "nomass.urdf"
    f.write_text(chain_urdf(2).replace('<mass value="1"/>', "", 1))
    rc, out, err = _inspect(capfd, str(f))
    assert rc == 0 and err == "", err  # nothing leaks on fd 2
    assert "the URDF parser said: Inertial element must have a mass element" in out
    assert Robot.load(f).notes


@pytest.mark.slow
def test_every_example_robot_data_robot_inspects_cleanly(capfd):
    ends = {}
    for name in erd_names():
        rc, _, _ = _inspect_as_a_user_would(capfd, name)
        ends[name] = rc
    # every robot with a joint and a URDF gives its report; the three that cannot, one line
    assert {n for n, rc in ends.items() if rc == 2} <= {"cassie", "hector", "iris"}, ends
    assert len(ends) > 60


# ------------------------------------------------------------------ the ZOH analysis


def _spd(rng, m):
    A = rng.standard_normal((m, m))
    return A @ A.T + m * np.eye(m)


def test_modal_zoh_radius_equals_the_dense_one_for_commuting_gains():
    rng = np.random.default_rng(3)
    m = 12
    L_now, L_star = _spd(rng, m), _spd(rng, m)
    Li = np.linalg.inv(L_now)
    dts = np.geomspace(1e-4, 0.1, 40)
    cases = {
        "inertia-shaped": (Li @ (40.0**2 * L_star), Li @ (80.0 * L_star)),  # a fixed ω = 40
        "scalar": (Li * 400.0, Li * 28.0),
    }
    for what, (A_K, A_D) in cases.items():
        rho = RadiusFunction(A_K, A_D)
        assert rho.pairs is not None, what
        np.testing.assert_allclose(rho(dts), dense_radii(dts, A_K, A_D), rtol=1e-9, err_msg=what)
        assert rho.evaluations == 0
        dense = RadiusFunction(A_K, A_D)
        dense.pairs = None  # force the dense search
        lim, lim_dense = (
            zoh_stability_limit(1e-3, A_K, A_D),
            zoh_stability_limit(1e-3, A_K, A_D, dense),
        )
        assert np.isfinite(lim) and lim == pytest.approx(lim_dense, rel=1e-9), what


def test_non_commuting_gains_take_the_dense_path_with_a_bounded_search():
    rng = np.random.default_rng(4)
    m = 30
    Li = np.linalg.inv(_spd(rng, m))
    A_K, A_D = Li @ np.diag(rng.uniform(100, 900, m)), Li @ np.diag(rng.uniform(5, 60, m))
    assert modal_pairs(A_K, A_D) is None
    rho = RadiusFunction(A_K, A_D)
    assert not rho.cheap
    lim = zoh_stability_limit(1e-3, A_K, A_D, rho)
    assert 0 < rho.evaluations <= dense_limit_evaluations() <= 30
    # the bracket's ends: stable just below, unstable at the limit
    assert dense_radii([lim * (1 - 2e-4)], A_K, A_D)[0] < 1 <= dense_radii([lim], A_K, A_D)[0]


# ------------------------------------------------------------------ a long chain


CHAIN = """name = "chain{n}"
[robot]
urdf = "{urdf}"
[[constraint]]
type = "joints"
joints = "*"
except = ["j1"]
[nullspace]
type = "phase"
coordinate = {{ type = "joint", joint = "j1" }}
[orbit]
type = "circle"
alpha_theta = 2.0
alpha_omega = 1.0
[law]
type = "zda"
[simulation]
dt = 0.001
t_final = 0.2
saturate = false
"""


def _chain(tmp_path, n):
    """n joints hanging under gravity, n − 1 of them held, a circle orbit on j1."""
    urdf = tmp_path / f"chain{n}.urdf"
    urdf.write_text(chain_urdf(n, hanging=True))
    f = tmp_path / f"chain{n}.toml"
    f.write_text(CHAIN.format(n=n, urdf=urdf))
    return scenario.load(f)


def _timed_analysis(sc, **kw):
    t = time.perf_counter()
    a = sc.simulator.analyse(sc.q0, sc.v0, **kw)
    return a, time.perf_counter() - t


def test_the_analysis_of_a_60_joint_chain_is_quick_and_the_run_starts(tmp_path, capfd):
    sc = _chain(tmp_path, 60)
    a, seconds = _timed_analysis(sc)
    # before: ~200 dense 118×118 eigenvalue problems for the ZOH limit alone (15 s); now one
    # 59×59 eigendecomposition per state
    assert seconds < 8.0, seconds
    # the automatic gains' modes are scalar critically damped pairs at ω·ΔT = OMEGA_X_DT
    w = OMEGA_X_DT / sc.simulator.dt
    pair = zoh_matrix(sc.simulator.dt, np.array([[w * w]]), np.array([[2.0 * w]]))
    assert a.zoh_rho == pytest.approx(max(abs(np.linalg.eigvals(pair))), abs=5e-3)
    assert a.zoh_dt_limit > 0.01
    assert capfd.readouterr().err == ""  # stderr is no terminal here: no progress bar
    tr = sc.run(t_final=0.02, analysis=a)
    assert len(tr.t) == 21 and np.isfinite(tr.q).all()


@pytest.mark.slow
def test_the_analysis_of_a_200_joint_chain_takes_seconds_and_shows_progress(tmp_path, capfd):
    sc = _chain(tmp_path, 200)
    a, seconds = _timed_analysis(sc, progress=True)
    assert seconds < 60.0, seconds
    err = capfd.readouterr().err
    if seconds > 1.5:  # the bar appears once the analysis has taken a second
        assert "stability analysis" in err, err
    tr = sc.run(t_final=0.01, analysis=a)
    assert len(tr.t) == 11 and np.isfinite(tr.q).all()


def test_the_progress_bar_stays_hidden_when_not_asked(tmp_path, capfd):
    sc = _chain(tmp_path, 8)
    stability.analyse(sc.simulator, sc.q0, sc.v0, progress=False)
    assert capfd.readouterr().err == ""
