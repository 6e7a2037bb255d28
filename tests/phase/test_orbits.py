import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vddo import ConfigError
from vddo.phase.laws import VDDO, VDDOIR, ZDAVDDO, Gain
from vddo.phase.orbits import Ellipse, FormulaOrbit, Normalisation, SpiricSection, SuperEllipse
from vddo.phase.smoother import ZDASmoother, zda_step

NORM = Normalisation(1.3, 0.2, 0.1, 0.0)
ORBITS = [
    Ellipse(1.0, 1.0, NORM),
    Ellipse(1.5, 0.7, NORM),
    SuperEllipse(4.0, NORM),
    SuperEllipse(3.0, NORM),
    SpiricSection(norm=NORM),
    FormulaOrbit("(tb**2 + wb**2)**2 - 2*1.21*tb**2 - 2*wb**2 + 1", NORM),
    FormulaOrbit("exp(tb) + sin(wb)**2 - 2 + abs(tb)*cosh(wb)/sqrt(4 + tb**2)", NORM),
]


@pytest.mark.parametrize("orbit", ORBITS, ids=lambda o: o.name)
def test_partials_against_finite_differences(orbit, rng):
    th, om = rng.uniform(-2, 2, 50) + 0.05, rng.uniform(-8, 8, 50) + 0.3
    _xi, xt, xw = orbit.partials(th, om)
    e = 1e-6
    np.testing.assert_allclose(
        xt, (orbit.xi(th + e, om) - orbit.xi(th - e, om)) / (2 * e), rtol=1e-5, atol=1e-6
    )
    np.testing.assert_allclose(
        xw, (orbit.xi(th, om + e) - orbit.xi(th, om - e)) / (2 * e), rtol=1e-5, atol=1e-6
    )


def test_formula_matches_builtin_spiric(rng):
    tb, wb = rng.normal(size=20), rng.normal(size=20)
    s, f = (
        SpiricSection(),
        FormulaOrbit("(theta_bar**2+omega_bar**2)**2-2.42*theta_bar**2-2*omega_bar**2+1"),
    )
    np.testing.assert_allclose(f.xi_bar(tb, wb), s.xi_bar(tb, wb), rtol=1e-13)
    np.testing.assert_allclose(f.grad_bar(tb, wb), s.grad_bar(tb, wb), rtol=1e-12)


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('true')",
        "tb.__class__",
        "open('x')",
        "[tb for tb in ()]",
        "lambda: 1",
        "tb if wb else 1",
        "eval('1')",
        "tb; wb",
        "import os",
        "x + 1",
        "sin(tb, wb)",
        "'a' * 3",
        "tb < wb",
        "f'{tb}'",
    ],
)
def test_formula_parser_refuses(text):
    with pytest.raises(ConfigError, match="orbit formula"):
        FormulaOrbit(text)


@pytest.mark.parametrize(
    "orbit", [Ellipse(), SuperEllipse(4.0), SpiricSection()], ids=lambda o: o.name
)
def test_cancelled_vddo_equals_m4_where_finite(orbit, rng):
    g = Gain(10.0)
    th, om = rng.uniform(-3, 3, 200), rng.uniform(-10, 10, 200)
    u1, ok1 = VDDO(orbit, g).u_masked(th, om)
    u2, ok2 = VDDO(orbit, g, cancel=False).u_masked(th, om)
    assert VDDO(orbit, g).cancelled
    m = ok1 & ok2
    assert m.sum() > 190
    np.testing.assert_allclose(u1[m], u2[m], rtol=1e-9, atol=1e-9)


def test_circle_cancelled_form_is_m14():
    th, om = np.array([0.3, -1.0]), np.array([0.0, 2.0])
    a_t, a_w, K = 1.0, 0.2, 10.0
    expect = -(a_t**2 / a_w**2) * th - 0.5 * K * om * (a_t**2 * th**2 + a_w**2 * om**2 - 1)
    u, ok = VDDO(Ellipse(), Gain(K)).u_masked(th, om)
    assert ok.all()
    np.testing.assert_allclose(u, expect)


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(th=finite, om=finite, up=finite, which=st.integers(0, 2), on_zero=st.booleans())
def test_regularised_laws_are_always_finite(th, om, up, which, on_zero):
    orbit = [Ellipse(), SuperEllipse(4.0), SpiricSection()][which]
    if on_zero:  # exactly on ξ_ω = 0
        om = 0.0
    for law in (VDDOIR(orbit, Gain(10.0)), ZDAVDDO(orbit, Gain(10.0))):
        u, ok = law.u_masked(np.array([th]), np.array([om]), np.array([up]))
        assert ok.all() and np.isfinite(u).all()


@settings(max_examples=300, deadline=None)
@given(th=st.floats(-3, 3), om=st.one_of(st.just(0.0), st.floats(1e-6, 10), st.floats(-10, -1e-6)))
def test_vddo_incomputable_exactly_where_divisor_vanishes(th, om):
    se = VDDO(SuperEllipse(4.0), Gain(10.0))
    _, ok = se.u_masked(np.array([th]), np.array([om]))
    assert bool(ok[0]) == (om != 0.0)
    sp = VDDO(SpiricSection(), Gain(100.0))
    tb, wb = th, 0.2 * om
    _, ok = sp.u_masked(np.array([th]), np.array([om]))
    assert bool(ok[0]) == (2.0 * (tb * tb + wb * wb - 1.0) != 0.0)
    # on the circle C2 = 1 it is incomputable
    _, ok = sp.u_masked(np.array([1.0]), np.array([0.0]))
    assert not ok[0]


def test_smoother_limits(rng):
    y_prev, b = rng.normal(size=10), rng.normal(size=10)
    w = 0.3
    np.testing.assert_allclose(zda_step(y_prev, 1.0, b, w), w / (1 + w) * y_prev + b / (1 + w))
    np.testing.assert_array_equal(zda_step(y_prev, 0.0, b, w), y_prev)
    a = rng.uniform(0.5, 2, 10)
    wa = w / a**2
    np.testing.assert_allclose(
        zda_step(y_prev, a, b, w), wa / (1 + wa) * y_prev + (b / a) / (1 + wa)
    )
    s = ZDASmoother(w, y0=1.0)
    assert s.step(0.0, 5.0) == 1.0
    with pytest.raises(ConfigError):
        ZDASmoother(0.0)


def test_curves_lie_on_the_orbits():
    for o in ORBITS[:5]:
        pts = np.vstack(o.curve_bar())
        assert np.abs(o.xi_bar(pts[:, 0], pts[:, 1])).max() < 0.02
    assert len(SpiricSection().curve_bar()) >= 2


def test_phase_law_raises_with_fields_where_incomputable():
    """One way to fail: u() raises IncomputableError with the law and the state as fields
    (the batch form u_masked keeps its masks for the phase batch)."""
    from vddo.exceptions import IncomputableError

    law = VDDO(SpiricSection(), Gain(10.0, "constant"))
    with pytest.raises(IncomputableError) as e:
        law.u(0.0, 0.0)  # ξ_ω = 0 at the origin while ξ = C3 ≠ 0
    assert (e.value.law, e.value.theta, e.value.omega) == ("VDDO", 0.0, 0.0)
    assert isinstance(law.u(0.3, 0.4), float)


def test_the_contour_is_kept_per_shape_and_grid_not_per_normalisation():
    """_contour_polylines keeps the curve on the orbit: the same polylines as a fresh orbit's,
    recomputed when the shape changes, shared across normalisations (the curve is in θ̄, ω̄)."""
    from vddo.phase.orbits import Normalisation, _contour_polylines

    o = Ellipse(1.0, 0.5)
    first = _contour_polylines(o, 201)
    first[0][:] = 0.0  # a caller's edit of its copy leaves the kept curve alone
    again = _contour_polylines(o, 201)
    fresh = _contour_polylines(Ellipse(1.0, 0.5), 201)
    assert all(np.array_equal(a, b) for a, b in zip(again, fresh, strict=True))
    o.norm = Normalisation(alpha_theta=3.0, alpha_omega=0.2, theta_c=0.4)
    assert all(np.array_equal(a, b) for a, b in zip(_contour_polylines(o, 201), fresh, strict=True))
    o.a = 2.0  # a new shape: its own curve (θ̄ reaches 2)
    assert max(np.abs(p[:, 0]).max() for p in _contour_polylines(o, 201)) > 1.9
    assert max(np.abs(p[:, 0]).max() for p in _contour_polylines(o, 101)) > 1.9


def test_orbit_checks_are_kept_per_process_by_value(monkeypatch):
    """closed_orbit_problem and the contour are computed once per process for equal parameters
    (a sweep's every build of one scenario), again for other parameters or another
    normalisation, and never shared for an orbit with an attribute that is not plain data."""
    from vddo.phase import orbit_memo
    from vddo.phase.orbits import closed_orbit_problem

    calls = []
    xi = SpiricSection.xi_bar
    monkeypatch.setattr(SpiricSection, "xi_bar", lambda s, t, w: calls.append(1) or xi(s, t, w))
    monkeypatch.setattr(orbit_memo, "_SHARED", {})
    assert closed_orbit_problem(SpiricSection(1.21, 1.0, 1.0)) is None
    n = len(calls)
    assert n > 0
    assert closed_orbit_problem(SpiricSection(1.21, 1.0, 1.0)) is None  # a new, equal orbit
    assert len(calls) == n
    assert closed_orbit_problem(SpiricSection(1.3, 1.0, 1.0)) is None  # another shape: computed
    assert len(calls) > n
    # the same shape, another normalisation: its own verdict (ω_c = 20: never at rest)
    assert closed_orbit_problem(Ellipse(1.0, 1.0)) is None
    off = Ellipse(1.0, 1.0, Normalisation(omega_c=20.0))
    assert "does not cross ω = 0" in closed_orbit_problem(off)
    o = SpiricSection(1.21, 1.0, 1.0)
    o.extra = object()  # its repr names an address: nothing kept for the process
    assert orbit_memo.shared_key(o, "closed") is None
    assert orbit_memo.shared_key(SpiricSection(1.21, 1.0, 1.0), "closed") is not None
