import json

import numpy as np
import pytest

from vddo import NotSupportedError, Robot
from vddo.analysis import sweep as sw
from vddo.reproduce import zda_letter as z
from vddo.sim.metrics import final_window


@pytest.fixture(scope="module")
def results():
    return z.run()


def test_json_shape(results):
    js = z.as_json(results)
    assert set(js) == {"circle", "superellipse", "spiric"}
    for o in js.values():
        assert set(o) == set(z.CONTROLLERS)
        for c in o.values():
            assert set(c) == {"e_W", "e_WO", "incomputable", "still"}
    json.dumps(js)


def test_pwo_never_leaves_omega_zero(results):
    _th0, om0 = z.initial_states()
    for o in z.ORBIT_NAMES:
        b = results[o]["P-WO"].batch
        still = b.still
        assert np.array_equal(still, om0 == 0.0), o


def test_vddo_ir_trapped_at_omega_zero(results):
    b = results["circle"]["VDDO-IR"].batch
    moving = ~b.still
    # moving trials end (nearly) stopped on ω = 0, far from the orbit
    assert np.abs(b.omega[-1, moving]).max() < 0.05
    assert results["circle"]["VDDO-IR"].e_WO > 1.0


def test_psw_converges_from_every_initial_state(results):
    for o in z.ORBIT_NAMES:
        c = results[o]["P-SW"]
        assert c.incomputable == 0 and c.still == 0
        assert np.abs(c.xi[-1]).max() < 0.15, o
        assert c.e_W == c.e_WO < 0.05


def test_vddo_incomputable_sets(results):
    assert results["circle"]["VDDO"].incomputable == 0
    # super-ellipse: the ω̄₀ = 0 trials at least, from the start
    assert results["superellipse"]["VDDO"].incomputable_from_start == 5
    # spiric: the four grid points on θ̄² + ω̄² = C₂
    assert results["spiric"]["VDDO"].incomputable_from_start == 4


def test_table_prints(results):
    text = z.table(results)
    assert "P-SW" in text and "spiric" in text


@pytest.mark.parametrize(
    "orbit,controller",
    [("spiric", "P-SW"), ("circle", "VDDO-IR"), ("superellipse", "P-LW"), ("circle", "VDDO")],
)
def test_batch_equals_per_trial_loop(results, orbit, controller):
    _, th, om = z.loop_reference(orbit, controller)
    b = results[orbit][controller].batch
    ok = np.isfinite(th)
    assert np.array_equal(ok, b.computable)
    np.testing.assert_allclose(b.theta[-1, ok], th[ok], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b.omega[-1, ok], om[ok], rtol=1e-9, atol=1e-9)


def _batch_arrays(batches):
    return [
        np.concatenate([getattr(b, k).ravel() for b in batches])
        for k in ("theta", "omega", "u", "incomputable_at")
    ]


@pytest.mark.core
def test_compiled_batch_equals_numpy_bit_for_bit():
    """The core's phase_batch runs the exact-step batch with the NumPy branch's arithmetic:
    identical bits on the letter's 375 trials and on variants (constant gain, shifted centre, a ≠ b,
    a cubic super-ellipse); a fractional exponent takes the NumPy branch."""
    import vddo.sim.phase_batch as sim
    from vddo.phase.laws import VDDO, VDDOIR, ZDAVDDO, Gain
    from vddo.phase.orbits import Ellipse, Normalisation, SpiricSection, SuperEllipse

    assert sim._core is not None, "the compiled core was not built"
    robot = Robot.load("vertical_1dof")
    th0, om0 = z.initial_states()
    orb = z.orbits()
    letter = [z.make_law(c, *orb[o]) for o in z.ORBIT_NAMES for c in z.CONTROLLERS]
    norm = Normalisation(alpha_theta=0.8, alpha_omega=0.3, theta_c=0.2, omega_c=-0.1)
    g = Gain(5.0, "constant")
    variants = [
        ZDAVDDO(Ellipse(1.2, 0.7, norm), g, w_F=0.02, u0=1.0),
        VDDOIR(SuperEllipse(3.0, norm), Gain(8.0), w_u=0.05),
        VDDO(SpiricSection(1.3, 1.0, 1.0, norm), g),
    ]
    for laws in (letter, variants):
        out = {
            be: _batch_arrays(
                sim.simulate_phase_batch(laws, th0, om0, robot, z.DT, 2.0, backend=be)
            )
            for be in ("compiled", "numpy")
        }
        for a, b in zip(out["compiled"], out["numpy"], strict=True):
            assert np.array_equal(a, b, equal_nan=True)
    fractional = VDDOIR(SuperEllipse(2.5), Gain(8.0), w_u=0.05)
    with pytest.raises(NotSupportedError, match="whole super-ellipse exponent"):
        sim.simulate_phase_batch(fractional, th0, om0, robot, backend="compiled")
    assert sim.simulate_phase_batch(fractional, th0, om0, robot, t_final=0.1).theta.shape[1] == 25


@pytest.mark.parametrize("e", [0.0, 1.0, 2.0, 3.0, 4.0, 7.0, 2.5])
def test_power_is_x_to_the_e(e, rng):
    from vddo.phase.orbits import power

    x = np.abs(rng.normal(size=200)) * 3
    np.testing.assert_allclose(power(x, e), x**e, rtol=4e-16 * max(e, 1))


def _letter_sweep_set(orbit, controller):
    from vddo.reproduce import zda_letter_sweep as zs

    pts, sets = zs.points()
    rows = []
    for i, (p, s) in enumerate(zip(pts, sets, strict=True)):
        if s == (orbit, controller):
            rows.append({"id": i, **sw.run_point(zs.SCENARIO, "<zda-letter>", p)})
    return zs.table_from_rows(rows, sets)[orbit][controller]


@pytest.mark.parametrize("orbit,controller", [("spiric", "P-WO"), ("circle", "VDDO")])
def test_a_set_run_as_scenarios_equals_the_batch(results, orbit, controller):
    """Each trial a full scenario run (computed torque, RK4 under ZOH): the set's e_W, e_WO
    and counts equal the batch's to round-off (both sets have still trials)."""
    got, ref = _letter_sweep_set(orbit, controller), results[orbit][controller]
    assert (got.incomputable, got.still) == (ref.incomputable, ref.still)
    assert got.still > 0
    assert got.e_W == pytest.approx(ref.e_W, rel=1e-9)
    assert got.e_WO == pytest.approx(ref.e_WO, rel=1e-9)


@pytest.mark.slow
def test_table_ii_through_the_sweep_on_two_workers(results, tmp_path, capsys):
    """`vddo reproduce zda-letter --sweep`: the printed table equals the batch's, except the
    round-off driven VDDO super-ellipse e values (its incomputable count equal)."""
    from vddo.cli import main

    assert (
        main(["reproduce", "zda-letter", "--sweep", "--workers", "2", "--out", str(tmp_path / "t")])
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    ref = z.table(results).splitlines()
    for got, want in zip(lines[:7], ref, strict=True):
        if got.startswith("VDDO "):
            g, w = got.split(), want.split()
            assert g[:5] == w[:5] and g[7:] == w[7:]  # super-ellipse e_W, e_WO are g[5:7]
        else:
            assert got == want


def test_fine_basin_holds_the_tables_starts(results):
    b = z.basins(9)
    for o in z.ORBIT_NAMES:
        for c in z.CONTROLLERS:
            cell = results[o][c]
            w = final_window(cell.batch.t, 2.0)
            with np.errstate(over="ignore", invalid="ignore"):
                r = np.sqrt(np.mean(cell.xi[w] ** 2, axis=0))
            coarse = b[o][c].rmse[::2, ::2].ravel()  # θ̄₀ major, as initial_states()
            np.testing.assert_array_equal(np.isnan(coarse), ~cell.batch.computable)
            ok = cell.batch.computable
            np.testing.assert_allclose(coarse[ok], r[ok], rtol=1e-12)
