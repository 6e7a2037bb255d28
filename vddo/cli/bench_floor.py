"""``vddo bench``'s loop figures against the C++ floor: the compiled closed loop's tick over the
bare Pinocchio work of one tick timed in C++ (``_core.floor_tick``, vddo/core/floor.hpp: crba,
nonLinearEffects, the constrained frames' J and J̇, 4 aba) on the same model and the run's own
states, the two timed in alternation in one run."""

from __future__ import annotations

import time
from functools import partial

import numpy as np

from vddo.cli.bench_robots import CHAIN_LINKS, chain_scenario, continuous_scenario


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def floor_figures(figs: dict, quick: bool) -> None:
    """``loop_tick_{key}_us``, ``cpp_floor_{key}_us`` and ``loop_tick_over_cpp_floor_{key}``
    for planar3_joint_spiric, panda_line_circle and the 60-link chain, and
    ``continuous_tick_over_cpp_floor_planar`` for the continuous energy case of
    :func:`~vddo.cli.bench_robots.continuous_scenario` (its law at every RK4 stage, over the
    same floor of one tick's Pinocchio work): the best of 3 (quick) or
    5 alternations of one whole compiled run (1 ms ticks, 1 substep, logging and step doubling
    on) per tick and of the floor's median per tick over 3 rounds of as many ticks, on the
    run's states and torques.

    Beside each sampled loop's ratio, ``loop_calls_over_cpp_floor_{key}``: the Pinocchio calls
    the loop's tick itself makes (``floor_tick(..., loop_calls=True)``: computeCoriolisMatrix and
    computeGeneralizedGravity where the floor has nonLinearEffects, since the laws need C Zᵀ;
    an LLᵀ solve where it has the first stage's aba) over the floor, the least the loop's ratio
    can be with its own algebra free; and ``loop_tick_over_loop_calls_{key}``, what that algebra,
    the laws, the logs and the integration add on top."""
    from vddo import scenario
    from vddo.core import core

    ticks = 2000 if quick else 5000
    cases = (  # (key, the ratio's name, the scenario)
        ("planar", None, lambda: scenario.load("planar3_joint_spiric")),
        ("panda", None, lambda: scenario.load("panda_line_circle")),
        (f"chain{CHAIN_LINKS}", None, chain_scenario),
        # named for what runs (the law at every stage), over the same floor
        ("continuous_planar", "continuous_tick_over_cpp_floor_planar", continuous_scenario),
    )
    for key, ratio, make in cases:
        sc = make()
        sim = sc.simulator
        analysis = sim.analyse(sc.q0, sc.v0)
        assert analysis.substeps == 1, analysis.substeps
        run = partial(sim.run, sc.q0, sc.v0, ticks * sim.dt, analysis=analysis)
        tr = run()
        assert tr.meta["loop"] == "compiled", sim.loop_note
        k = len(tr.tau)
        Q, V, TAU = (np.ascontiguousarray(a[:k]) for a in (tr.q, tr.v, tr.tau))
        frames = sorted({t.fid for t in sc.cmap.terms if hasattr(t, "fid")})
        model = sim.plant.model
        t_tick, t_floor, t_calls = np.inf, np.inf, np.inf
        for _ in range(3 if quick else 5):  # in alternation
            t_tick = min(t_tick, _time(run) / ticks)
            t_floor = min(t_floor, core.floor_tick(model, Q, V, TAU, frames, k, 3))
            if ratio is None:
                t_calls = min(t_calls, core.floor_tick(model, Q, V, TAU, frames, k, 3, True))
        figs[f"loop_tick_{key}_us"] = {"value": 1e6 * t_tick, "unit": "us"}
        figs[f"cpp_floor_{key}_us"] = {"value": 1e6 * t_floor, "unit": "us"}
        figs[ratio or f"loop_tick_over_cpp_floor_{key}"] = {
            "value": t_tick / t_floor,
            "unit": "ratio",
        }
        if ratio is None:  # the sampled loops: the floor of the calls the loop itself makes
            figs[f"loop_calls_over_cpp_floor_{key}"] = {"value": t_calls / t_floor, "unit": "ratio"}
            figs[f"loop_tick_over_loop_calls_{key}"] = {"value": t_tick / t_calls, "unit": "ratio"}
