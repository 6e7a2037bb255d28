"""Issue 24: the orbit distance by projection on ξ̄ (vddo/sim/orbit_distance.py) — exact where
the curve has a closed form, equal to the fine contour away from pinch points, better than it
near them, and the summary's figure with it."""

import numpy as np
import pytest

from vddo import scenario
from vddo.phase.fourier import FourierOrbit
from vddo.phase.orbits import Ellipse, FormulaOrbit, SpiricSection, SuperEllipse
from vddo.sim import orbit_distance
from vddo.sim.orbit_distance import distance_multi_seed, distance_to_curve, distance_to_orbit


def _spiric_points(C1=1.21, C2=1.0, C3=1.0, n=400001):
    """Dense exact samples of the spiric section: in polar form r² = A ± √(A² − C₃),
    A = C₁cos²φ + C₂sin²φ."""
    phi = np.linspace(0, 2 * np.pi, n)
    A = C1 * np.cos(phi) ** 2 + C2 * np.sin(phi) ** 2
    disc = A**2 - C3
    pts = []
    for sgn in (1, -1):
        r2 = A + sgn * np.sqrt(np.maximum(disc, 0))
        ok = (disc >= 0) & (r2 > 0)
        r = np.sqrt(r2[ok])
        pts.append(np.c_[r * np.cos(phi[ok]), r * np.sin(phi[ok])])
    return np.vstack(pts)


def test_exact_on_the_unit_circle():
    P = np.random.default_rng(1).uniform(-1.8, 1.8, (3000, 2))
    r = np.hypot(*P.T)
    d = distance_to_orbit(P, Ellipse())
    far = r > 0.3  # away from the centre, where every foot is as near
    np.testing.assert_allclose(d[far], np.abs(r - 1)[far], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d, np.abs(r - 1), rtol=0, atol=2e-6)


@pytest.mark.parametrize(
    "orbit",
    [
        SuperEllipse(4.0),
        SpiricSection(1.5, 1.0, 0.5),
        FormulaOrbit("tb**2 + wb**2 + 0.3*tb*wb**2 - 1"),
    ],
    ids=["superellipse", "spiric_two_loops", "formula"],
)
def test_equal_to_the_fine_contour_where_the_curve_is_smooth(orbit):
    P = np.random.default_rng(2).uniform(-1.8, 1.8, (1500, 2))
    fine = distance_to_curve(P, orbit.curve_bar(2000))
    d = distance_to_orbit(P, orbit)
    # the contour's own error (linear interpolation on a 0.0026 grid) is about 1e-6; the
    # projection is on the curve
    np.testing.assert_allclose(d, fine, rtol=0, atol=6e-6)
    assert np.median(np.abs(d - fine)) < 3e-6


def test_better_than_the_fine_contour_at_the_spiric_pinch():
    """The letter's spiric section has pinch points at (0, ±1): the 2000 × 2000 contour is off by
    up to 7.6e-4 there; the projection is within the exact samples' own spacing."""
    o = SpiricSection()
    C = _spiric_points()
    P = np.c_[
        np.random.default_rng(3).uniform(-0.15, 0.15, 300),
        np.random.default_rng(4).uniform(-1.15, -0.85, 300),
    ]
    exact = np.array([np.sqrt(((C - p) ** 2).sum(axis=1).min()) for p in P])
    d = distance_to_orbit(P, o)
    fine = distance_to_curve(P, o.curve_bar(2000))
    assert np.abs(d - exact).max() < 2e-6
    assert np.abs(fine - exact).max() > 1e-4  # what the old figure carried


def test_the_default_runs_figure_is_the_exact_distance():
    sc = scenario.load("planar3_joint_spiric")
    tr = sc.run()
    s = sc.summarize(tr)
    o = sc.orbits[0]
    K = len(tr.t_ticks)
    th = o.norm.theta_bar(tr.logs["s"].reshape(K, -1)[:, 0])
    om = o.norm.omega_bar(tr.logs["s_dot"].reshape(K, -1)[:, 0])
    w = tr.t_ticks >= tr.t_ticks[-1] - 2.0 - 0.5e-3
    C = _spiric_points()
    P = np.c_[th, om][w][::4]
    exact = np.array([np.sqrt(((C - p) ** 2).sum(axis=1).min()) for p in P])
    d = distance_to_orbit(P, o)
    assert np.abs(d - exact).max() < 2e-6
    assert s["orbit_distance_rms"] == pytest.approx(np.sqrt(np.mean(exact**2)), rel=0.05)


def _default_run_points():
    sc = scenario.load("planar3_joint_spiric")
    tr = sc.run()
    o = sc.orbits[0]
    K = len(tr.t_ticks)
    th = o.norm.theta_bar(tr.logs["s"].reshape(K, -1)[:, 0])
    om = o.norm.omega_bar(tr.logs["s_dot"].reshape(K, -1)[:, 0])
    w = tr.t_ticks >= tr.t_ticks[-1] - 2.0 - 0.5e-3  # the summary's window
    return np.c_[th, om][w], o


def test_one_seed_equals_the_multi_seed_search_on_the_default_run(monkeypatch):
    """The default run's final-window points (2001, through the letter's pinch points): the same
    distances as the multi-seed search (the former distance_to_orbit, kept as the reference),
    and nearly all of them from one seed (the point of it: the search's cost)."""
    P, o = _default_run_points()
    ref = distance_multi_seed(P, o)
    seen = []
    inner = orbit_distance._seeded_once
    monkeypatch.setattr(
        orbit_distance, "_seeded_once", lambda orb, Q, it: seen.append(len(Q)) or inner(orb, Q, it)
    )
    d = distance_to_orbit(P, o)
    assert np.isfinite(ref).all()
    np.testing.assert_allclose(d, ref, rtol=0, atol=1e-9)
    assert sum(seen) <= 0.1 * len(P), seen  # 131 of 2001 at the time of writing


@pytest.mark.parametrize(
    "orbit",
    [
        Ellipse(),
        Ellipse(1.0, 0.6),
        SuperEllipse(4.0),
        SpiricSection(),
        SpiricSection(1.5, 1.0, 0.5),
        FormulaOrbit("tb**2 + wb**2 + 0.3*tb*wb**2 - 1"),
        FormulaOrbit("tb**2 + wb**2 + 0.3*sin(3*tb)*wb - 1"),
        FourierOrbit([1.0, 0.2, 0.05], [0.1, -0.08]),
    ],
    ids=[
        "circle",
        "ellipse",
        "superellipse",
        "spiric_letter",
        "spiric_two_loops",
        "formula",
        "formula_sin",
        "fourier",
    ],
)
def test_one_seed_equals_the_multi_seed_search_on_every_orbit(orbit):
    """Points near the curve (trajectory-like: consecutive, within 0.03), around the letter's
    pinch points (0, ±1) and anywhere in a box well beyond the curve, with non-finite ones
    among them: every distance as the multi-seed search's to 1e-9."""
    rng = np.random.default_rng(8)
    c = np.vstack(orbit.curve_bar(400))
    near = c[rng.integers(len(c), size=1500)] + rng.normal(0.0, 0.03, (1500, 2))
    pinch = np.c_[
        rng.uniform(-0.2, 0.2, 800), rng.choice([-1, 1], 800) * rng.uniform(0.8, 1.2, 800)
    ]
    far = rng.uniform(-3.0, 3.0, (800, 2))
    P = np.vstack((near, pinch, far, [[np.nan, 0.0], [0.0, np.inf]]))
    d = distance_to_orbit(P, orbit)
    ref = distance_multi_seed(P[:-2], orbit)
    assert np.isfinite(ref).all()
    np.testing.assert_allclose(d[:-2], ref, rtol=0, atol=1e-9)
    assert np.isnan(d[-2:]).all()
