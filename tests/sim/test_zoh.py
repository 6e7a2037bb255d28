"""The sampled-loop (ZOH) stability analysis: modal and dense radii, long chains, the progress
bar."""

import time

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.bench import chain_urdf
from vddo.control.gains import OMEGA_X_DT
from vddo.sim import stability
from vddo.sim.zoh import (
    RadiusFunction,
    dense_limit_evaluations,
    dense_radii,
    modal_pairs,
    zoh_matrix,
    zoh_stability_limit,
)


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
