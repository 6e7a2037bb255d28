"""Issue 21: first tries written from the README on robots no example uses — every joint held
but one, a circle on that joint, no gains, no postures, no start, no predict — converge; the
whole example-robot-data collection (slow) converges or is refused in one line."""

import pytest
from first_try import SCENARIO, free_joint, main

from vddo import scenario

ENERGY = """name = "first_try_energy_{name}"
[robot]
name = "{name}"
{fixed}
[[constraint]]
type = "joints"
joints = "*"
except = ["{joint}"]
[nullspace]
type = "energy"
potential = "joint"
period = 2.0
H_d = {H_d}
[simulation]
t_final = 8.0
"""

# kinova: gains shaped at the home posture, 1 rad from the orbit's start (Λ_x 18× apart there);
# tiago: the default orbit speed needed 1.04× an arm joint's effort limit
ROBOTS = [
    *("a1", "go1", "hyq", "allegro_right_hand", "icub", "so100", "ur3", "solo12", "borinot"),
    *("kinova", "tiago"),
]


@pytest.mark.parametrize("name", ROBOTS)
def test_a_first_try_with_a_phase_orbit_converges(name):
    joint, floating, why = free_joint(name)
    assert joint is not None, why
    text = SCENARIO.format(name=name, joint=joint, fixed="fixed_base = true" if floating else "")
    sc = scenario.loads(text, f"<{name}>")
    s = sc.summarize(sc.run())
    assert s["verdict"] == "converged", (name, s["reasons"])


@pytest.mark.parametrize(("name", "H_d"), [("ur3", 0.2), ("so101", 0.02), ("ur10_limited", 1.0)])
def test_a_first_try_with_the_energy_law_converges(name, H_d):
    """No predict given: the sampled energy law predicts by default and starts on its level."""
    joint, floating, why = free_joint(name)
    assert joint is not None, why
    fixed = "fixed_base = true" if floating else ""
    sc = scenario.loads(ENERGY.format(name=name, joint=joint, H_d=H_d, fixed=fixed), f"<{name}>")
    s = sc.summarize(sc.run())
    assert s["verdict"] == "converged", (name, s["reasons"])
    assert s["energy_error_relative"] < 1e-3


@pytest.mark.slow
def test_every_example_robot_data_robot_converges_or_is_refused():
    counts = main()
    assert counts.get("traceback", 0) == 0 and counts.get("bad_error", 0) == 0
    assert not any(k.startswith("silent_") for k in counts), counts
