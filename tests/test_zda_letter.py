import json

import numpy as np
import pytest

from vddo.reproduce import zda_letter as z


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
