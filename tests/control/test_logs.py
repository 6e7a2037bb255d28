"""The controller's logs: taken at the measured state under prediction."""

import numpy as np

from vddo import scenario


def test_logs_are_taken_at_the_measured_state_under_prediction():
    """With predict = true the law runs at the predicted mid-interval state; x, ẋ, H, H̃ are
    logged at the measured one: x(q_k) recomputed from the stored q matches to round-off."""
    from vddo.task.state import TaskState

    sc = scenario.load("ur5_line_energy")
    assert sc.controller.predict_dt > 0
    tr = sc.run(t_final=0.2)
    ts = TaskState(sc.cmap)
    law = sc.controller.nullspace
    for k in (5, 77, 150):
        ts.update(tr.q[k], tr.v[k])
        assert np.allclose(tr.logs["x"][k], ts.x, rtol=0, atol=1e-13)
        assert np.allclose(tr.logs["x_dot"][k], ts.xd, rtol=0, atol=1e-12)
        H = law.energy(ts)[0]
        assert abs(tr.logs["H"][k] - H) < 1e-12 * max(1.0, abs(H))
    # and the law itself did use the prediction: it differs from the measured state (the
    # controller alone, holding tick 9's torque as the loop did)
    sc.controller.reset()
    sc.controller._tau_prev = tr.tau[9]
    sc.controller.compute(0.0, tr.q[10], tr.v[10])
    assert not np.allclose(sc.controller.ts.x, tr.logs["x"][10], rtol=0, atol=1e-12)
