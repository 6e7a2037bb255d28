"""k phase coordinates in the closed loop (vddo/control/coordinates.py, vddo/phase/coupling.py):
the law's torque against the one-coordinate law's, s̈ = u along each coordinate, two uncoupled
circles reached from generic starts, and the coupling's phase difference converging to its
offset at the rate the phase model predicts (docs/phase_coordinates.md)."""

import tomllib

import numpy as np
import pytest

from vddo import ConfigError, IncomputableError, SingularityError, scenario
from vddo.control import ConstraintPD, PhaseCoordinatesLaw, PhaseNullSpaceLaw, TaskController
from vddo.phase import VDDOIR, ZDAVDDO, Ellipse, Gain, Normalisation, PhaseCoupling
from vddo.phase.coupling import wrap
from vddo.plant import Plant
from vddo.scenario.build import build
from vddo.sim import Simulator
from vddo.task import (
    ConstraintMap,
    FramePlanarAngle,
    FramePosition,
    JointOffset,
    PhaseCoordinateMap,
    TaskState,
)

EXAMPLE = scenario.examples_dir() / "planar3_two_joints_antiphase.toml"


def _example(**simulation):
    """The anti-phase example's document, [simulation] updated (None removes a key)."""
    raw = tomllib.loads(EXAMPLE.read_text())
    for k, v in simulation.items():
        if v is None:
            raw["simulation"].pop(k, None)
        else:
            raw["simulation"][k] = v
    return raw


def _circle():
    return Ellipse(norm=Normalisation(2.0, 1.0))


@pytest.mark.parametrize("robot", ["planar_3dof", "ur5"])
def test_one_coordinate_gives_the_one_dimensional_laws_torque(robots, rng, robot):
    """k = 1 on a PhaseCoordinateMap (base with S Zᵀ = 1) and PhaseNullSpaceLaw (|Z| = 1) ask
    the same ẍ and s̈, so the same torque: the torque does not depend on the base."""
    r = robots[robot]
    if robot == "planar_3dof":
        terms, coord = [JointOffset(r, "joint2"), JointOffset(r, "joint3")], "joint1"
    else:
        terms = [FramePosition(r, "tool0", a, 0.3) for a in "xyz"]
        terms += [JointOffset(r, "shoulder_pan_joint"), JointOffset(r, "wrist_3_joint")]
        coord = "elbow_joint"
    law = VDDOIR(_circle(), Gain(10.0))
    pd = ConstraintPD(len(terms), 25.0, 10.0)
    cm1 = ConstraintMap(r, terms)
    one = TaskController(r, cm1, pd, PhaseNullSpaceLaw(r, JointOffset(r, coord), law))
    cmk = PhaseCoordinateMap(r, terms, [JointOffset(r, coord)])
    k = TaskController(r, cmk, pd, PhaseCoordinatesLaw(cmk, [law]))
    checked = 0
    for _ in range(12):
        q, v = r.random_state(rng)
        try:
            t1 = one.compute(0.0, q, v)
            tk = k.compute(0.0, q, v)
        except (SingularityError, IncomputableError):  # a state where either refuses
            continue
        np.testing.assert_allclose(tk, t1, rtol=1e-8, atol=1e-8 * np.abs(t1).max())
        checked += 1
    assert checked >= 6


def test_each_law_acts_along_its_own_coordinate(robots):
    """Continuous VDDO-IR from a start on the submanifold (x = 0, v = Zᵀν): s̈_i = u_i of each
    coordinate (central differences of the logged ṡ against the logged u), the constraint held."""
    r = robots["planar_3dof"]
    cm = PhaseCoordinateMap(
        r, [FramePlanarAngle(r, "ee", 0.0)], [JointOffset(r, "joint1"), JointOffset(r, "joint2")]
    )
    laws = [VDDOIR(_circle(), Gain(10.0)), VDDOIR(Ellipse(0.8, 1.0, Normalisation(2.5)), Gain(5.0))]
    ctl = TaskController(
        r, cm, ConstraintPD(1, 400.0, 40.0), PhaseCoordinatesLaw(cm, laws), sampled=False
    )
    q0 = np.array([0.2, -0.4, 0.2])
    ts = TaskState(cm).update(q0, np.zeros(3))
    v0 = ts.Z.T @ np.array([0.6, -0.3])
    dt = 0.001
    tr = Simulator(Plant(r), ctl, dt=dt, substeps=2).run(q0, v0, 0.6)
    u, sd = tr.logs["u"], tr.logs["s_dot"]
    sdd = (sd[2:] - sd[:-2]) / (2 * dt)
    assert np.abs(u).max() > 0.5  # the laws do act
    np.testing.assert_allclose(sdd, u[1:-1], atol=1e-3 * np.abs(u).max())
    assert np.abs(tr.logs["x"]).max() < 1e-9


@pytest.mark.parametrize(
    ("q0", "v0"), [([0.3, 0.2, -0.35], [0.0, 0.8, 0.0]), ([-0.45, 0.35, 0.2], [1.1, -0.6, 0.2])]
)
def test_two_uncoupled_circles_reached_from_generic_starts(q0, v0):
    """Without [nullspace.coupling] each joint reaches its own circle (orbit distance of each),
    the constraint holds, and the phase difference stays where the starts put it."""
    raw = _example(q0=q0, v0=v0, t_final=6.0)
    del raw["nullspace"]["coupling"]
    sc = build(raw, str(EXAMPLE))
    assert sc.controller.nullspace.coupling is None
    tr = sc.run()
    s = sc.summarize(tr)
    assert s["verdict"] == "converged", s["reasons"]
    each = s["orbit_distances"]
    assert [e["coordinate"] for e in each] == ["joint joint1", "joint joint2"]
    assert all(e["orbit_distance_rms"] < 1e-3 for e in each), each
    assert "phase_pairs" not in s
    phi = tr.logs["phase"]
    k3, k6 = int(3.0 / 0.002), len(phi) - 1
    d3, d6 = (wrap(phi[k, 1] - phi[k, 0]) for k in (k3, k6))
    assert abs(wrap(d6 - d3)) < 0.05  # uncoupled: equal rates Ω keep the difference


@pytest.mark.parametrize("offset", [np.pi, 0.0])
def test_coupled_phase_difference_converges_to_the_offset(offset):
    """With phase_offset = π (0) the measured phase difference φ₂ − φ₁ converges to π (0), and
    its error decays as the phase model says: tan(e/2) ∝ exp(−2κt) on the orbits."""
    raw = _example(t_final=6.0)
    raw["nullspace"]["coupling"]["phase_offset"] = [offset]
    sc = build(raw, str(EXAMPLE))
    kappa = sc.controller.nullspace.coupling.gain
    tr = sc.run()
    s = sc.summarize(tr)
    assert s["verdict"] == "converged", s["reasons"]
    (pair,) = s["phase_pairs"]
    assert abs(wrap(pair["phase_difference_final"] - offset)) < 2e-3, pair
    assert pair["phase_error_rms"] < 2e-3
    e, t = tr.logs["phase_error"][:, 0], tr.t_ticks
    assert abs(e[0]) > 0.9  # a generic start, far from the offset
    on = (t > 1.5) & (t < 4.0)  # both on their orbits, the error still above the ZOH floor
    slope = np.polyfit(t[on], np.log(np.abs(np.tan(e[on] / 2))), 1)[0]
    assert abs(slope + 2 * kappa) < 0.15 * 2 * kappa, slope


def test_the_coupling_phase_model(rng):
    """λ solves λ = 1 + (κ/Ω)c(φ(λ)) to 1e-13; on the time-scaled circles φ̇ = λΩ, so λ̇ from
    the phase rates equals the derivative of λ along the exact motion there (θ̄ = cos φ,
    ω̄ = −λ sin φ with φ advancing at λΩ)."""
    orbits = [Ellipse(norm=Normalisation(2.0, 1.0)), Ellipse(norm=Normalisation(3.0, 1.2))]
    cp = PhaseCoupling(orbits, [[0, 1]], 2.0, 0.9)
    Om = cp.rate
    for _ in range(20):
        th, om = rng.uniform(-0.8, 0.8, 2), rng.uniform(-1.5, 1.5, 2)
        lam, _, phi, e = cp.scales(th, om)
        c = np.array([np.sin(e[0]), -np.sin(e[0])])
        np.testing.assert_allclose(lam, 1 + cp.gain / Om * c, atol=1e-12)
        np.testing.assert_allclose(phi, cp.phases(th, om, lam), atol=1e-12)

    def state(p):  # the coordinates at phases p on their time-scaled circles
        e = wrap(p[1] - p[0] - cp.phase_offset[0])
        lam = 1 + cp.gain / Om * np.array([np.sin(e), -np.sin(e)])
        th = np.array([o.norm.theta(np.cos(x)) for o, x in zip(orbits, p, strict=True)])
        aw = np.array([o.norm.alpha_omega for o in orbits])
        return th, -lam * np.sin(p) / aw, lam

    for _ in range(5):
        p = rng.uniform(-np.pi, np.pi, 2)
        th, om, lam = state(p)
        lam_s, lam_dot, phi, _ = cp.scales(th, om)
        np.testing.assert_allclose(phi, wrap(p), atol=1e-9)
        np.testing.assert_allclose(lam_s, lam, atol=1e-12)
        h = 1e-6
        lp = state(p + h * lam * Om)[2]
        lm = state(p - h * lam * Om)[2]
        np.testing.assert_allclose(lam_dot, (lp - lm) / (2 * h), rtol=1e-5, atol=1e-8)


def test_refusals_and_incomputable(robots):
    o = [_circle(), _circle()]
    with pytest.raises(ConfigError, match=r"gain must be in \(0, 1\]"):
        PhaseCoupling(o, [[0, 1]], 0.0, 1.5)  # Ω/(2 p) = 2/2
    for bad in ([[0, 0]], [[True, False]], [[0, 1.0]], [[0, 1, 2]]):
        with pytest.raises(ConfigError, match="two different"):
            PhaseCoupling(o, bad)
    with pytest.raises(ConfigError, match="given twice"):
        PhaseCoupling(o, [[0, 1], [1, 0]])
    with pytest.raises(ConfigError, match="one per pair"):
        PhaseCoupling(o, [[0, 1]], [0.0, 1.0])
    r = robots["planar_3dof"]
    cm = PhaseCoordinateMap(
        r, [JointOffset(r, "joint3")], [JointOffset(r, "joint3"), JointOffset(r, "joint1")]
    )
    law = PhaseCoordinatesLaw(cm, [ZDAVDDO(x, Gain(40.0)) for x in o], PhaseCoupling(o))
    with pytest.raises(ConfigError, match="one law per phase coordinate"):
        PhaseCoordinatesLaw(cm, [ZDAVDDO(o[0], Gain(40.0))])
    ts = TaskState(cm).update(np.array([0.1, 0.2, 0.3]), np.zeros(3))
    with pytest.raises(IncomputableError, match="do not parametrise"):
        law.tau_n(ts)


def test_memory_keeps_each_laws_own_input(robots):
    """ZDA-VDDO's u_{k−1} is the law's own u' (in its orbit's time scale), not the coupled u."""
    r = robots["planar_3dof"]
    cm = PhaseCoordinateMap(
        r, [FramePlanarAngle(r, "ee", 0.0)], [JointOffset(r, "joint1"), JointOffset(r, "joint2")]
    )
    o = [_circle(), _circle()]
    laws = [ZDAVDDO(x, Gain(40.0)) for x in o]
    law = PhaseCoordinatesLaw(cm, laws, PhaseCoupling(o, [[0, 1]], np.pi, 1.0))
    q, v = np.array([0.3, 0.2, -0.5]), np.array([0.1, 0.8, -0.9])
    ts = TaskState(cm).update(q, v)
    law.tau_n(ts)
    law.commit()
    lam = law.coupling.scales(ts.s, ts.s_dot)[0]
    for i, zda in enumerate(laws):
        own = zda.u(ts.s[i], ts.s_dot[i] / lam[i], zda.initial_input())
        assert law.u_prev[i] == pytest.approx(own, rel=1e-14)
    logged = law.log(ts)["u"]
    assert not np.allclose(logged, law.u_prev)  # λ ≠ 1 here: the coupling changes u


def test_one_diverging_coordinate_is_not_converged():
    """One coordinate far from its orbit at the end (its law's gain tiny, a short run): the
    verdict is not converged and the reason names that coordinate."""
    raw = _example(t_final=2.5)
    del raw["nullspace"]["coupling"]
    raw["nullspace"]["coordinates"][1]["law"]["K_omega"] = 0.05
    sc = build(raw, str(EXAMPLE))
    s = sc.summarize(sc.run())
    assert s["verdict"] == "not_converged"
    d = [e["orbit_distance_rms"] for e in s["orbit_distances"]]
    assert d[0] < 0.05 < d[1], d
    assert any("orbit distance (RMS, normalised) of joint joint2" in x for x in s["reasons"])


@pytest.mark.slow
def test_floquet_multiplier_of_the_locked_cycle_is_the_phase_models():
    """The anti-phase cycle's largest nontrivial Floquet multiplier is the phase model's
    contraction of the phase error over one period, exp(−2κT) with T = 2π/Ω (vddo analyze)."""
    from vddo.analysis.analyze import analyze

    sc = scenario.load("planar3_two_joints_antiphase")
    res = analyze(sc)
    cp = sc.controller.nullspace.coupling
    T = 2 * np.pi / cp.rate[0]
    assert abs(res["period"] - T) < 1e-3 * T
    expected = np.exp(-2 * cp.gain * T)
    assert abs(res["max_nontrivial_modulus"] - expected) < 0.02 * expected, res["multipliers"]
