"""What a run ends as: incomputable ticks NaN in the logs and their verdict, the examples'
verdicts, the orbit distance against every segment."""

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main

from conftest import strict_load

INCOMPUTABLE = """
name = "inc"
[robot]
name = "vertical_1dof"
[[joint_orbit]]
joint = "joint1"
orbit = { type = "spiric", alpha_theta = 1.0, alpha_omega = 0.2 }
law = { type = "vddo", K_omega = 200.0, gain = "constant" }
[simulation]
dt = 0.002
t_final = 3.0
q0 = [0.0]
incomputable = "hold"
"""


def test_incomputable_everywhere_is_its_verdict_with_nulls(user_folder):
    """VDDO at rest at the bottom: a = ξ_ω = 0 while ξ ≠ 0 at every tick (the held torque is
    zero and the pendulum stays): verdict "incomputable", NaN-marked logs, null metrics."""
    (user_folder / "inc.toml").write_text(INCOMPUTABLE)
    assert main(["run", "inc.toml", "--quiet", "--out", "inc", "--no-record"]) == 0
    s = strict_load(user_folder / "inc" / "summary.json")
    assert s["verdict"] == "incomputable" and s["incomputable_ticks"] == 1500
    assert s["orbit_rmse"] is None and s["orbit_distance_rms"] is None
    assert s["constraint_error_final"] is None  # per-joint: no constraint


def test_incomputable_ticks_are_nan_in_the_logs():
    kick = "\n[[simulation.external]]\nt_start = 0.02\nt_end = 0.04\ntau = [0.5]\n"
    sc = scenario.loads(INCOMPUTABLE.replace("t_final = 3.0", "t_final = 0.2") + kick)
    tr = sc.run()  # at rest (incomputable) until the kick at 20 ms sets it moving
    xi = tr.logs["xi"][:, 0]
    assert tr.incomputable_ticks >= 10 and np.isnan(xi[: tr.incomputable_ticks]).all()
    assert np.isnan(xi).sum() == tr.incomputable_ticks and np.isfinite(xi[-1])


@pytest.mark.parametrize("name", [None, "vertical1_human_interaction"])
def test_default_and_interaction_example_earn_converged(name):
    """The other shipped examples are run in full, with the same assertion, in
    test_phase_multibody.py and test_controllers.py."""
    sc = scenario.load(name)
    s = sc.summarize(sc.run())
    assert s["verdict"] == "converged", s["reasons"]
    assert s["max_effort_ratio"] <= 1.0


def test_orbit_distance_equals_the_distance_to_every_segment():
    from vddo.phase.orbits import Ellipse, SpiricSection, SuperEllipse
    from vddo.sim.metrics import distance_to_curve

    rng = np.random.default_rng(5)
    for o in (SpiricSection(), Ellipse(1.0, 0.5), SuperEllipse(4.0)):
        curves = o.curve_bar(2000)
        pts = np.vstack(curves)[rng.integers(0, sum(map(len, curves)), 400)]
        P = pts + rng.normal(0, 0.05, pts.shape)  # near the curve, where it is measured
        ref = np.full(len(P), np.inf)
        for c in curves:
            a, ab = c[:-1], c[1:] - c[:-1]
            for i, p in enumerate(P):
                s = np.clip(((p - a) * ab).sum(1) / (ab**2).sum(1), 0, 1)
                ref[i] = min(ref[i], np.sqrt((((a + s[:, None] * ab) - p) ** 2).sum(1)).min())
        np.testing.assert_allclose(distance_to_curve(P, curves), ref, rtol=0, atol=1e-12)
