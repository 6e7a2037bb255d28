"""vddo's controller in a loop of yours: a plain 1 kHz loop that owns the robot's state, steps
it with RK4 on vddo's model of the robot and calls ``compute`` once per tick, as a robot's
control callback would — and checks that it is ``vddo run`` of the same scenario.

    python examples/external_loop.py            # 1 s of panda_line_circle (ΔT = 1 ms)
"""

import sys
import time

import numpy as np

import vddo
from vddo.dynamics.rk4 import Held, integrator, rk4_step


def external_loop(name: str = "panda_line_circle", seconds: float = 1.0):
    """(states q, v per tick, torques, seconds per compute) of the loop below, and the same
    scenario's `vddo run` trajectory."""
    sc = vddo.load_scenario(name)
    ctrl = vddo.load_controller(name)  # its own controller, compiled where built in
    plant = sc.simulator.plant  # the simulated robot (in a real loop: the robot itself)
    dt = sc.simulator.dt
    substeps = sc.simulator.analyse(sc.q0, sc.v0).substeps  # as `vddo run` chooses them
    h = dt / substeps
    step = integrator(plant.model)
    K = round(seconds / dt)
    q, v = sc.q0.copy(), sc.v0.copy()
    Q, V, TAU, spent = [q], [v], [], []
    ctrl.reset()
    plant.reset()
    for k in range(K):  # the 1 kHz loop: measure, compute, apply for one period
        t = k * dt
        plant.begin_tick(t, q)
        t0 = time.perf_counter()
        tau = ctrl.compute(q, v).copy()  # the controller's array: copy to keep it
        spent.append(time.perf_counter() - t0)
        held = Held(plant.saturated(tau))
        for s in range(substeps):
            q, v = rk4_step(plant, t + s * h, q, v, h, held, step)
        Q.append(q), V.append(v), TAU.append(tau)
    ref = sc.run(t_final=K * dt)
    return np.array(Q), np.array(V), np.array(TAU), np.array(spent), ref


if __name__ == "__main__":
    Q, V, TAU, spent, ref = external_loop(*sys.argv[1:2])
    dq = float(np.abs(Q - ref.q).max())
    dtau = float(np.abs(TAU - ref.tau).max() / max(1.0, np.abs(ref.tau).max()))
    print(f"{len(TAU)} ticks; compute median {np.median(spent) * 1e6:.1f} us")
    print(f"max |q - q_run| = {dq:.2e} rad, max |tau - tau_run| / max |tau_run| = {dtau:.2e}")
