"""``vddo bench --only controller``: vddo.load_controller's ``compute`` on the Panda example
(panda_line_circle: five Cartesian rows and a joint, ZDA-VDDO on the hand height) over a bare
task-snapshot update (``TaskState.update`` on the same constraint map, compiled), both timed call
by call in the same run, interleaved in blocks so that load on the other core hits both alike.

Figures: the ratio of the medians (budget ≤ 1.3: a tick is the snapshot and a little algebra),
and the p99 of compute over its median (≤ 3: no allocation, no stall in the call)."""

from __future__ import annotations

import time

import numpy as np


def controller_figures(figs: dict, quick: bool = False) -> None:
    from vddo import scenario
    from vddo.scenario.controller import load_controller
    from vddo.task.state import TaskState

    sc = scenario.load("panda_line_circle")
    tr = sc.run(t_final=0.2)  # states on the way to the orbit, cycled through
    ctrl = load_controller("panda_line_circle")
    ts = TaskState(sc.cmap)
    Q, V = np.ascontiguousarray(tr.q[:-1]), np.ascontiguousarray(tr.v[:-1])
    n = 10_000 if quick else 100_000
    block = 1000
    t_c = np.empty(n)
    t_s = np.empty(n)
    clock = time.perf_counter_ns
    compute, update = ctrl.compute, ts.update
    for i in range(len(Q)):  # warm both
        compute(Q[i], V[i]), update(Q[i], V[i])
    ctrl.reset()
    K = len(Q)
    for b0 in range(0, n, block):
        for i in range(b0, b0 + block):
            q, v = Q[i % K], V[i % K]
            t0 = clock()
            compute(q, v)
            t_c[i] = clock() - t0
        for i in range(b0, b0 + block):
            q, v = Q[i % K], V[i % K]
            t0 = clock()
            update(q, v)
            t_s[i] = clock() - t0
    med_c, med_s = float(np.median(t_c)), float(np.median(t_s))
    figs["controller_compute_panda_us"] = {"value": med_c * 1e-3, "unit": "us"}
    figs["controller_snapshot_panda_us"] = {"value": med_s * 1e-3, "unit": "us"}
    figs["controller_compute_over_snapshot_panda"] = {"value": med_c / med_s, "unit": "ratio"}
    figs["controller_compute_p99_over_median_panda"] = {
        "value": float(np.percentile(t_c, 99)) / med_c,
        "unit": "ratio",
    }
    figs["controller_compute_compiled"] = {"value": float(ctrl.compiled), "unit": "bool"}
