"""Automatic constraint gains and the phase law's defaults."""

import numpy as np

from vddo import scenario


def test_automatic_gains_settle_each_row_like_the_chosen_pair():
    """At q* the linearised constraint dynamics are Λ_x⁻¹K_x = ω²I, Λ_x⁻¹D_x = 2ζωI."""
    from vddo.task import TaskState

    sc = scenario.load("ur10_joint_circle")
    L = TaskState(sc.cmap).update(sc.q0, np.zeros(sc.robot.nv)).Lambda_x
    w = sc.gains["omega_x"]
    c = sc.controller.constraint
    assert np.allclose(np.linalg.solve(L, c.K_x), w**2 * np.eye(sc.cmap.m))
    assert np.allclose(np.linalg.solve(L, c.D_x), 2 * w * np.eye(sc.cmap.m))


def test_phase_law_defaults_scale_with_the_orbit():
    from vddo.phase.laws import default_K_omega, orbit_acceleration

    sc = scenario.load("ur10_joint_circle")
    law = sc.controller.nullspace.law
    orbit = law.orbit
    assert law.gain.K_omega == default_K_omega(orbit) == 20 * 2.0 / 1.0
    assert law.u0 == orbit_acceleration(orbit) == 2.0  # α_θ/α_ω² [rad/s²]
