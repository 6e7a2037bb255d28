"""Issue 26, orbits from data: [orbit] type = "data" / "fourier" (vddo.phase.fourier) and
``vddo orbit fit`` (vddo.cli.orbit).

How "fits back within 1e-3 in ξ" is measured: the fitted curve ξ̄_fit = 0 traced at 4000 points
(its exact parametrisation r(φ)) and mapped to the original orbit's normalised plane, where (a)
max |ξ̄_orig| ≤ 1e-3 and (b) the largest Euclidean distance to the original curve
(vddo.sim.orbit_distance.distance_to_orbit) ≤ 1e-3; and (c) max |ξ̄_fit| over the samples
≤ 1e-3 (the fitted ξ vanishes on the original curve)."""

import tomllib

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.cli.orbit import orbit_toml
from vddo.exceptions import ConfigError, ScenarioError
from vddo.phase.fourier import FourierOrbit, fit_fourier
from vddo.phase.orbits import Ellipse, Normalisation, SpiricSection, SuperEllipse
from vddo.sim.orbit_distance import distance_to_orbit

NORM = Normalisation(2.0, 0.5, 0.1, 0.0)
ORIGINALS = {
    "circle": Ellipse(norm=NORM),
    "ellipse": Ellipse(1.0, 0.6, norm=NORM),
    "superellipse": SuperEllipse(4.0, norm=NORM),
    "spiric": SpiricSection(1.21, 1.0, 1.0, norm=NORM),
}


def _samples_bar(name: str, n: int = 600) -> np.ndarray:
    """n points (θ̄, ω̄) on the original curve. The letter's spiric section is two circles
    (θ̄ ∓ √0.42/2)² + ω̄² = 1.105 crossing at (0, ±1): (ρ̄² − 1)² − 0.42θ̄² factors so; a run
    follows one of them (planar3_joint_spiric: the left one), so that one is sampled."""
    if name == "spiric":
        s = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.c_[-np.sqrt(0.42) / 2 + np.sqrt(1.105) * np.cos(s), np.sqrt(1.105) * np.sin(s)]
    return ORIGINALS[name].curve_bar(n + 1)[0][:-1]


def _fit_error(fit: FourierOrbit, orig, th: np.ndarray, om: np.ndarray) -> tuple[float, ...]:
    c = fit.curve_bar(4000)[0]
    on = np.c_[
        orig.norm.theta_bar(fit.norm.theta(c[:, 0])), orig.norm.omega_bar(fit.norm.omega(c[:, 1]))
    ]
    xi_orig = float(np.abs(orig.xi_bar(on[:, 0], on[:, 1])).max())
    dist = distance_to_orbit(on, orig)
    return (
        xi_orig,
        float(dist.max()),
        float(np.sqrt(np.mean(dist**2))),
        float(np.abs(fit.xi(th, om)).max()),
    )


@pytest.mark.parametrize("given_norm", [False, True], ids=["data_norm", "orbit_norm"])
@pytest.mark.parametrize("name", list(ORIGINALS))
def test_samples_of_each_builtin_orbit_fit_back(name, given_norm):
    P = _samples_bar(name)
    th, om = NORM.theta(P[:, 0]), NORM.omega(P[:, 1])
    fit = fit_fourier(th, om, norm=NORM if given_norm else None)
    xi_orig, dmax, _, xi_fit = _fit_error(fit, ORIGINALS[name], th, om)
    assert xi_orig <= 1e-3 and dmax <= 1e-3 and xi_fit <= 1e-3, (fit.fit.describe(), xi_orig, dmax)
    if given_norm and name in ("circle", "ellipse"):
        # 1/r² of an ellipse about its centre is c₀ + a₂ cos 2φ: exactly order 0 and 2
        assert fit.order == {"circle": 0, "ellipse": 2}[name], fit.fit.describe()
        assert xi_orig < 1e-12


@pytest.mark.parametrize("name", list(ORIGINALS))
def test_noisy_samples_fit_within_the_noise(name):
    """σ = 1e-3 Gaussian noise on θ̄ and ω̄ of 600 samples: the fitted curve lies within 2σ of
    the true one everywhere and within σ in RMS (least squares averages the noise out)."""
    sigma, rng = 1e-3, np.random.default_rng(1)
    P = _samples_bar(name) + sigma * rng.standard_normal((600, 2))
    th, om = NORM.theta(P[:, 0]), NORM.omega(P[:, 1])
    fit = fit_fourier(th, om)
    _, dmax, drms, _ = _fit_error(fit, ORIGINALS[name], th, om)
    assert dmax <= 2 * sigma and drms <= sigma, (fit.fit.describe(), dmax, drms)


def test_the_gradient_is_exact_and_the_centre_regular():
    o = FourierOrbit([1.0, 0.1, -0.05, 0.02], [0.03, 0.04, -0.01])
    rng = np.random.default_rng(0)
    tb, wb = rng.uniform(-1.5, 1.5, 200), rng.uniform(-1.5, 1.5, 200)
    gt, gw = o.grad_bar(tb, wb)
    h = 1e-6
    assert np.allclose(gt, (o.xi_bar(tb + h, wb) - o.xi_bar(tb - h, wb)) / (2 * h), atol=1e-7)
    assert np.allclose(gw, (o.xi_bar(tb, wb + h) - o.xi_bar(tb, wb - h)) / (2 * h), atol=1e-7)
    for k in range(5):  # the scalar form the loop calls equals the array form
        assert o.xi_bar(float(tb[k]), float(wb[k])) == pytest.approx(float(o.xi_bar(tb, wb)[k]))
    assert float(o.xi_bar(0.0, 0.0)) == -1.0 and o.grad_bar(0.0, 0.0) == (0.0, 0.0)
    with pytest.raises(ConfigError, match="does not close"):
        FourierOrbit([0.1, 0.5])  # g = 0.1 + 0.5 cos φ < 0 near φ = π


@pytest.fixture(scope="module")
def spiric_run(tmp_path_factory):
    """A run of planar3_joint_spiric (compiled, 12 s), written by vddo run."""
    d = tmp_path_factory.mktemp("spiric")
    assert main(["run", "planar3_joint_spiric", "--out", str(d / "run"), "--no-record",
                 "--no-figures", "--quiet"]) == 0  # fmt: skip
    return d / "run" / "trajectory.npz"


def _with_orbit(table: str) -> str:
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    i, j = text.index("[orbit]"), text.index("[law]")
    return text[:i] + table + "\n" + text[j:]


def test_cli_round_trip_and_the_fitted_orbit_behaves_as_the_original(spiric_run, tmp_path, capsys):
    """vddo orbit fit RUN.npz --coordinate joint1 → orbit.toml → a scenario on it converges, and
    its motion stays on the ORIGINAL spiric orbit: over the last 1.5 s of a 4 s run, orbit
    distance (to the spiric, in its normalisation) RMS ≤ 1e-3 (measured 4.4e-4; the original
    run's own 3.7e-4), and the same period within 1 % (measured equal to 1e-5 s)."""
    out = tmp_path / "orbit.toml"
    assert main(["orbit", "fit", str(spiric_run), "--coordinate", "joint1", "--out", str(out)]) == 0
    assert "order" in capsys.readouterr().out
    table = tomllib.loads(out.read_text())["orbit"]
    assert table["type"] == "fourier"
    sc = scenario.loads(_with_orbit(out.read_text()), str(tmp_path / "fitted.toml"))
    fitted = sc.orbits[0]
    assert isinstance(fitted, FourierOrbit)
    assert list(fitted.cosine) == table["cosine"]  # inline coefficients load bit for bit
    tr = sc.run(t_final=4.0)
    assert sc.summarize(tr)["verdict"] == "converged"
    orig = scenario.load("planar3_joint_spiric")
    o = orig.orbits[0]
    keep = tr.t_ticks >= 2.5
    th, om = tr.logs["s"][keep], tr.logs["s_dot"][keep]
    d = distance_to_orbit(np.c_[o.norm.theta_bar(th), o.norm.omega_bar(om)], o)
    assert float(np.sqrt(np.mean(d**2))) <= 1e-3
    from vddo.sim.trajectory import Trajectory

    ref = Trajectory.load(spiric_run)
    T_ref, T_fit = _period(ref.t, ref.v[:, 0]), _period(tr.t_ticks, tr.logs["s_dot"])
    assert abs(T_fit - T_ref) <= 0.01 * T_ref, (T_fit, T_ref)


def _period(t: np.ndarray, omega: np.ndarray) -> float:
    """The last period [s]: between the last two turns of ω from > 0 to ≤ 0."""
    cut = np.nonzero((omega[:-1] > 0) & (omega[1:] <= 0))[0]
    return float(t[cut[-1]] - t[cut[-2]])


def test_the_data_example_fits_its_csv_and_reports_it():
    sc = scenario.load("planar3_data_orbit")
    assert isinstance(sc.orbits[0], FourierOrbit)
    assert any(
        "fitted to 'planar3_data_orbit.csv'" in n and "radial residual" in n for n in sc.notes
    )


def _refused(args, capsys) -> str:
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vddo: error: "), err
    return err[0]


def test_bad_files_are_refused_with_one_line(tmp_path, capsys, spiric_run):
    out = tmp_path / "o.toml"
    cases = {
        "missing.csv": None,
        "letters.csv": "theta,omega\n1,x\n",
        "columns.csv": "a,b\n1,2\n",
        "ragged.csv": "theta,omega\n1,2\n3\n",
        "flat.csv": "theta,omega\n" + "".join(f"{np.cos(s)},0\n" for s in np.linspace(0, 6, 40)),
        "half.csv": "theta,omega\n"
        + "".join(f"{np.cos(s)},{np.sin(s)}\n" for s in np.linspace(0, np.pi, 40)),
        "eight.csv": "theta,omega\n"  # a figure eight through its centre: no orbit
        + "".join(f"{np.sin(s)},{np.sin(2 * s)}\n" for s in np.linspace(0.01, 6.27, 80)),
        "garbage.npz": "not a zip file",
    }
    for name, text in cases.items():
        p = tmp_path / name
        if text is not None:
            p.write_text(text)
        msg = _refused(["orbit", "fit", str(p), "--out", str(out)], capsys)
        assert name in msg and not out.exists(), msg
    _refused(["orbit", "fit", str(spiric_run), "--coordinate", "nope", "--out", str(out)], capsys)
    _refused(["orbit", "fit", str(spiric_run), "--order", "-1"], capsys)
    out.write_text("mine\n")
    msg = _refused(["orbit", "fit", str(spiric_run), "--out", str(out)], capsys)
    assert "exists" in msg and out.read_text() == "mine\n"  # never overwritten


def test_a_scenario_names_the_data_files_problem(tmp_path):
    text = _with_orbit('[orbit]\ntype = "data"\nfile = "nowhere.csv"\n')
    with pytest.raises(ScenarioError, match=r"\[orbit\.file\].*nowhere\.csv"):
        scenario.loads(text, str(tmp_path / "s.toml"))
    (tmp_path / "d.csv").write_text("t,q\n0,0\n1,1\n2,2\n")
    text = _with_orbit('[orbit]\ntype = "data"\nfile = "d.csv"\norder = "many"\n')
    with pytest.raises(ScenarioError, match=r"\[orbit\.order\]"):
        scenario.loads(text, str(tmp_path / "s.toml"))


def test_orbit_toml_is_a_loadable_table():
    P = _samples_bar("ellipse")
    o = fit_fourier(NORM.theta(P[:, 0]), NORM.omega(P[:, 1]), norm=NORM)
    t = tomllib.loads(orbit_toml(o, "test"))["orbit"]
    assert t["alpha_theta"] == 2.0 and t["omega_c"] == 0.0 and len(t["cosine"]) == o.order + 1
