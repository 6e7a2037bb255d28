"""Plant: effort saturation, holds, external torques."""

import numpy as np

from vddo import Hold, Plant, Simulator
from vddo.control.simple import ConstantTorque, ZeroTorque
from vddo.plant.interaction import ExternalTorque


def test_saturation_clips_at_effort_limit(robots):
    r = robots["vertical_1dof"]
    inertia = r.update(np.zeros(1), np.zeros(1)).M[0, 0]
    tr = Simulator(Plant(r), ConstantTorque([50.0]), dt=0.01).run(np.zeros(1), None, 1.0)
    np.testing.assert_allclose(tr.v[-1, 0], 5.0 / inertia * 1.0, rtol=1e-9)


def test_hold_stops_the_robot(robots):
    r = robots["vertical_1dof"]
    plant = Plant(r, holds=[Hold(0.5, 1.5)])
    tr = Simulator(plant, ConstantTorque([0.2]), dt=0.002).run(np.zeros(1), None, 2.0)
    k = (tr.t > 0.7) & (tr.t < 1.5)  # 0.2 s after the grab at 6.6 rad/s
    assert np.abs(tr.v[k]).max() < 1e-3
    assert tr.v[-1, 0] > 5.0  # released: accelerates again


def test_partial_hold_stops_only_the_held_joints(robots):
    r = robots["panda"]
    plant = Plant(r, holds=[Hold(0.2, 1.0, joints=["panda_joint2", "panda_joint4"])])
    tr = Simulator(plant, ZeroTorque(r), dt=0.001).run(r.q_default, None, 1.0)
    k = tr.t > 0.25
    held = [r.joint_v_index("panda_joint2"), r.joint_v_index("panda_joint4")]
    free = [i for i in range(r.nv) if i not in held]
    v_free = np.abs(tr.v[k][:, free]).max()
    assert v_free > 5.0  # the rest of the unpowered arm falls and whips
    # the held joints stay put against that coupling: < 1 % of the free speed, < 10 mrad drift
    assert np.abs(tr.v[k][:, held]).max() < 0.01 * v_free
    i0 = int(round(0.2 / 0.001))
    assert np.abs(tr.q[k][:, held] - tr.q[i0, held]).max() < 0.01


def test_external_torque_schedule(robots):
    r = robots["vertical_1dof"]
    inertia = r.update(np.zeros(1), np.zeros(1)).M[0, 0]
    plant = Plant(r, external=[ExternalTorque(0.5, 1.0, [0.03])])
    tr = Simulator(plant, ZeroTorque(r), dt=0.002).run(np.zeros(1), None, 1.5)
    on = (tr.t > 0.5) & (tr.t <= 1.0 + 1e-9)
    np.testing.assert_allclose(tr.v[tr.t <= 0.5, 0], 0.0)
    np.testing.assert_allclose(tr.v[on, 0], 0.03 / inertia * (tr.t[on] - 0.5), rtol=1e-9)
    np.testing.assert_allclose(tr.v[tr.t > 1.0, 0], 0.03 / inertia * 0.5, rtol=1e-9)


def test_plant_leaves_the_callers_external_torques_alone(robots):
    from vddo import ExternalTorque

    r = robots["planar_3dof"]
    e = ExternalTorque(0.0, 1.0, [1, 2, 3])
    Plant(r, external=[e])
    assert e.tau == [1, 2, 3]
