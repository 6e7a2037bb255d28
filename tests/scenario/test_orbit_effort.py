"""The effort of the ideal motion along an orbit (vddo/scenario/orbit_effort.py) and the default
orbit speed it sets (issue 21: TIAGo's first try needed 1.04× an arm joint's limit)."""

import numpy as np
import pinocchio as pin
from first_try import SCENARIO, free_joint

from vddo import scenario
from vddo.scenario.orbit_effort import EFFORT_SHARE, orbit_effort
from vddo.scenario.preflight import preflight

JOINT = """name = "held"
[robot]
name = "planar_3dof"
[[constraint]]
type = "joints"
joints = ["joint2", "joint3"]
[nullspace]
type = "phase"
coordinate = { type = "joint", joint = "joint1" }
[orbit]
type = "circle"
alpha_theta = 1.5
alpha_omega = 0.3
theta_c = 0.2
[law]
type = "zda"
[simulation]
t_final = 1.0
"""


def test_joint_space_effort_equals_rnea_on_the_circle():
    """Holding joints 2–3, q(θ) is linear in θ: q̇ = e₁ω, q̈ = e₁ω̇ with the circle's flow
    ω̇ = −Ω²(θ − θ_c), Ω = α_θ/α_ω — the peak |τ_i|/τ_max,i from RNEA at those states."""
    sc = scenario.loads(JOINT, "<held>")
    e = orbit_effort(sc.cmap, sc.controller.nullspace.coord, sc.orbits[0], sc.q0)
    m, d = sc.robot.model, sc.robot.model.createData()
    lim, n = sc.robot.effort_limit, sc.orbits[0].norm
    peak = 0.0
    for phi in np.linspace(0, 2 * np.pi, 4001):
        th = n.theta_c + np.cos(phi) / n.alpha_theta
        om = np.sin(phi) / n.alpha_omega
        q = sc.q0.copy()
        q[0] = th
        e1 = np.eye(m.nv)[0]
        tau = pin.rnea(
            m, d, q, e1 * om, e1 * (-((n.alpha_theta / n.alpha_omega) ** 2)) * (th - 0.2)
        )
        peak = max(peak, float(np.max(np.abs(tau) / lim)))
    assert e is not None and abs(e.ratio - peak) <= 2e-3 * peak, (e, peak)


def test_cartesian_effort_converges_with_the_grid():
    sc = scenario.load("panda_line_circle")
    args = (sc.cmap, sc.controller.nullspace.coord, sc.orbits[0], sc.q0)
    coarse, fine = orbit_effort(*args), orbit_effort(*args, points=101)
    assert abs(coarse.ratio - fine.ratio) <= 0.02 * fine.ratio, (coarse, fine)


def _tiago(extra: str = ""):
    joint = free_joint("tiago")[0]
    text = SCENARIO.format(name="tiago", joint=joint, fixed="fixed_base = true")
    return scenario.loads(text.replace('type = "circle"', 'type = "circle"\n' + extra), "<t>")


def test_the_default_speed_keeps_the_motion_inside_the_limits():
    sc = _tiago()
    e = sc.orbit_effort
    assert any("slower by" in note for note in sc.notes), sc.notes
    # at the speed the run uses, the motion takes at most EFFORT_SHARE of what gravity leaves
    assert e.scale > 0.999 and e.ratio < 1.0, e
    again = orbit_effort(sc.cmap, sc.controller.nullspace.coord, sc.orbits[0], sc.q0, share=1.0)
    assert again.ratio == e.ratio
    assert not any("motion along the orbit" in w for w in preflight(sc).warnings)
    assert EFFORT_SHARE == 0.5


def test_a_given_speed_is_kept_and_warned():
    sc = _tiago("alpha_omega = 1.0")
    assert sc.orbits[0].norm.alpha_omega == 1.0
    assert sc.orbit_effort.ratio > 1.0
    warned = [w for w in preflight(sc).warnings if "motion along the orbit" in w]
    assert warned and "alpha_omega" in warned[0], warned


def test_unbounded_turning_points_are_not_estimated():
    """A super-ellipse n > 2 has flat θ-extremes (ω̇ ∝ 1/ω̄^{n−2} there): no estimate, no
    warning (it read 9e13× the limit); the circle, an ellipse, n ≤ 2 and the spiric are bounded."""
    from vddo.phase.orbits import Ellipse, SpiricSection, SuperEllipse
    from vddo.scenario.orbit_effort import bounded_flow

    assert [bounded_flow(SuperEllipse(n)) for n in (1.5, 2.0, 3.0, 4.0)] == [
        True,
        True,
        False,
        False,
    ]
    assert bounded_flow(Ellipse(1.0, 2.0)) and bounded_flow(SpiricSection())
    sc = scenario.load("planar3_cartesian_superellipse")
    assert sc.orbit_effort is None
    assert not any("motion along the orbit" in w for w in preflight(sc).warnings)
