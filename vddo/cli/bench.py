"""``vddo bench``: speed figures, each with a ratio against a bare Pinocchio call measured in
the same run (absolute times vary between machines, ratios much less)."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from vddo.cli.bench_robots import chain_robot, chain_scenario, chain_urdf

__all__ = ["BUDGETS", "chain_robot", "chain_scenario", "chain_urdf", "run_bench", "within_budget"]


def _per_call(fn, reps: int) -> float:
    fn()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def _ratio(fn, ref, reps: int, rounds: int = 7) -> tuple[float, float]:
    """Best per-call times of ``fn`` and ``ref``, timed in alternation so that a change of clock
    speed or load on the other core hits both alike."""
    t_fn, t_ref = np.inf, np.inf
    for _ in range(rounds):
        t_fn = min(t_fn, _per_call(fn, reps))
        t_ref = min(t_ref, _per_call(ref, reps))
    return t_fn, t_ref


GROUPS = ("rk4", "task", "zda", "monitor", "loop", "studies", "floor", "controller")

# the issues' speed budgets: (figure, "max" or "min", bound)
BUDGETS = {
    "rk4_step_over_4_aba": ("max", 1.5),
    "task_update_over_computeAllTerms": ("max", 6.0),
    "task_update_over_computeAllTerms_chain20": ("max", 4.0),
    "zda_letter_batch_speedup": ("min", 30.0),
    "loop_tick_over_cpp_floor_planar": ("max", 1.0),
    "loop_tick_over_cpp_floor_panda": ("max", 1.0),
    "loop_tick_over_cpp_floor_chain60": ("max", 1.5),
    "continuous_tick_over_cpp_floor_planar": ("max", 2.0),
    "threads2_over_threads1_throughput": ("min", 1.7),
    "rollout_threads2_over_threads1": ("min", 1.7),
    "summarize_over_run_default": ("max", 0.2),
    "e2e_bare_over_import_pinocchio": ("max", 2.5),
    "e2e_default_over_import_pinocchio": ("max", 5.0),
    "controller_compute_over_snapshot_panda": ("max", 1.3),
    "controller_compute_p99_over_median_panda": ("max", 3.0),
}


def within_budget(name: str, value: float) -> bool | None:
    """True/False against the figure's budget, None where it has none."""
    if name not in BUDGETS:
        return None
    kind, bound = BUDGETS[name]
    return value <= bound if kind == "max" else value >= bound


def run_bench(quick: bool = False, only: tuple[str, ...] = GROUPS) -> dict:
    """Speed figures {name: {"value", "unit"}}; ``only`` picks groups of them from GROUPS."""
    from vddo.exceptions import ConfigError

    bad = sorted(set(only) - set(GROUPS))
    if bad:
        raise ConfigError(f"unknown bench groups {bad}; choices: {list(GROUPS)}")
    reps = 300 if quick else 2000
    figs: dict[str, dict] = {}
    for group, fn in (
        ("rk4", _rk4_figures),
        ("task", _task_figures),
        ("zda", _zda_figures),
        ("monitor", _monitor_figures),
        ("loop", _loop_figures),
        ("studies", _studies_figures),
        ("floor", _floor_figures),
        ("controller", _controller_figures),
    ):
        if group in only:
            fn(figs, reps, quick)
    return figs


def _studies_figures(figs: dict, reps: int, quick: bool) -> None:
    from vddo.cli.bench_studies import studies_figures

    studies_figures(figs, reps, quick)


def _rk4_figures(figs: dict, reps: int, quick: bool) -> None:
    from vddo.control.simple import ZeroTorque
    from vddo.dynamics.rk4 import Held, rk4_step
    from vddo.model import Robot
    from vddo.plant.plant import Plant
    from vddo.sim.simulator import Simulator

    rng = np.random.default_rng(0)
    for name in ("planar_3dof", "panda"):
        r = Robot.load(name)
        plant = Plant(r, saturate=False)
        sim = Simulator(plant, ZeroTorque(r))
        q, v = r.random_state(rng)
        tau = np.zeros(r.nv)
        d = r.model.createData()
        t_rk4, t_aba = _ratio(
            lambda: rk4_step(plant, 0.0, q, v, 1e-3, Held(tau), sim._integrate),
            lambda: pin.aba(r.model, d, q, v, tau),
            reps,
        )
        figs[f"rk4_steps_per_second_{name}"] = {"value": 1.0 / t_rk4, "unit": "1/s"}
        figs[f"rk4_step_over_4_aba_{name}"] = {"value": t_rk4 / (4 * t_aba), "unit": "ratio"}
    figs["rk4_step_over_4_aba"] = dict(figs["rk4_step_over_4_aba_panda"])


def _task_figures(figs: dict, reps: int, quick: bool) -> None:
    from vddo import scenario
    from vddo.task.state import TaskState

    # the example's constraint set: hand on a vertical line, orientation fixed, joint 3 held
    cm = scenario.load("panda_line_circle").cmap
    r = cm.robot
    d = r.model.createData()
    rng = np.random.default_rng(0)
    q, v = r.q_default.copy(), 0.3 * rng.standard_normal(r.nv)
    # the default (compiled where built) and the NumPy reference path
    for suffix, backend in (("", "auto"), ("_numpy", "numpy")):
        ts = TaskState(cm, backend=backend)
        t_task, t_all = _ratio(
            lambda: ts.update(q, v), lambda: pin.computeAllTerms(r.model, d, q, v), reps
        )
        figs[f"task_update{suffix}_panda_us"] = {"value": t_task * 1e6, "unit": "us"}
        figs[f"task_update{suffix}_over_computeAllTerms"] = {
            "value": t_task / t_all,
            "unit": "ratio",
        }
    compiled = TaskState(cm).backend == "compiled"
    figs["task_backend_compiled"] = {"value": float(compiled), "unit": "bool"}
    # a 20-DOF chain, 19 constraints (tip x and z, joints 3 … 19 held)
    from vddo.task.state import ConstraintMap
    from vddo.task.terms import FramePosition, JointOffset

    r = chain_robot(20)
    terms = [FramePosition(r, "tip", "x", 0.5), FramePosition(r, "tip", "z", 0.5)]
    cm = ConstraintMap(r, terms + [JointOffset(r, f"j{i}", 0.1) for i in range(3, 20)])
    d = r.model.createData()
    q, v = r.random_state(rng)
    ts = TaskState(cm)
    t_task, t_all = _ratio(
        lambda: ts.update(q, v), lambda: pin.computeAllTerms(r.model, d, q, v), reps
    )
    figs["task_update_chain20_us"] = {"value": t_task * 1e6, "unit": "us"}
    figs["task_update_over_computeAllTerms_chain20"] = {"value": t_task / t_all, "unit": "ratio"}


def _zda_figures(figs: dict, reps: int, quick: bool) -> None:
    from vddo.reproduce import zda_letter

    t_loop_one = min(zda_letter.loop_reference()[0] for _ in range(1 if quick else 3))
    # the default (compiled where built) and the NumPy array loop
    for suffix, backend in (("", "auto"), ("_numpy", "numpy")):
        t_batch = min(zda_letter.timed_run(backend)[1] for _ in range(2 if quick else 5))
        figs[f"zda_letter{suffix}_seconds"] = {"value": t_batch, "unit": "s"}
        # the loop baseline runs one set of 25 trials; the reproduction has 15 such sets
        speedup = 15 * t_loop_one / t_batch
        figs[f"zda_letter{suffix}_batch_speedup"] = {"value": speedup, "unit": "ratio"}


def _monitor_figures(figs: dict, reps: int, quick: bool) -> None:
    """Cost of the integration monitor on the default scenario: the step-doubling check (2 ×
    substeps RK4 steps of half the length, on one tick in CHECK_EVERY) amortised per tick, over
    the whole closed-loop tick; and the start-state analysis."""
    from vddo import scenario
    from vddo.dynamics.rk4 import Held, integrator, rk4_step

    sc = scenario.load(None)
    sim, plant = sc.simulator, sc.simulator.plant
    analysis = sim.analyse(sc.q0, sc.v0)
    ticks = 1000 if quick else 3000
    t_final = ticks * sim.dt
    tau = np.zeros(plant.model.nv)
    integrate = integrator(plant.model)
    q, v, h = sc.q0.copy(), np.zeros(plant.model.nv), sim.dt / analysis.substeps

    def check():
        qq, vv = q, v
        for s in range(2 * analysis.substeps):
            qq, vv = rk4_step(plant, 0.5 * s * h, qq, vv, 0.5 * h, Held(tau), integrate)

    def tick():
        sim.run(sc.q0, sc.v0, t_final, analysis=analysis)

    plant.reset()
    t_check = _per_call(check, reps)
    t_run = min(_time(tick) for _ in range(2 if quick else 3)) / ticks
    per_tick = t_check / sim.check_every
    t0 = time.perf_counter()
    sim.analyse(sc.q0, sc.v0)
    t_analysis = time.perf_counter() - t0
    figs["monitor_overhead_per_tick_us"] = {"value": 1e6 * per_tick, "unit": "us"}
    figs["monitor_overhead_fraction"] = {"value": per_tick / t_run, "unit": "ratio"}
    figs["stability_analysis_ms"] = {"value": 1e3 * t_analysis, "unit": "ms"}


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _controller_figures(figs: dict, reps: int, quick: bool) -> None:
    """vddo.load_controller's compute on the Panda example over a bare task snapshot
    (vddo.cli.bench_controller)."""
    from vddo.cli.bench_controller import controller_figures

    controller_figures(figs, quick)


def _floor_figures(figs: dict, reps: int, quick: bool) -> None:
    """The closed-loop tick of the two benchmarked examples and of a 60-link chain over its C++
    floor (vddo.cli.bench_floor)."""
    from vddo.cli.bench_floor import floor_figures

    floor_figures(figs, quick)


def _loop_figures(figs: dict, reps: int, quick: bool) -> None:
    """The throughput of 8 default-scenario runs on 2 threads over 1."""
    from concurrent.futures import ThreadPoolExecutor

    from vddo import scenario

    scs = [scenario.load(None) for _ in range(8)]
    for sc in scs:  # warm: the first run builds what a run builds once
        sc.run(t_final=0.1)

    def batch(threads: int) -> float:
        t0 = time.perf_counter()
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(lambda sc: sc.run(), scs))
        return time.perf_counter() - t0

    t1, t2 = np.inf, np.inf
    for _ in range(2 if quick else 3):
        t1 = min(t1, batch(1))
        t2 = min(t2, batch(2))
    figs["runs_per_second_threads1"] = {"value": 8 / t1, "unit": "1/s"}
    figs["runs_per_second_threads2"] = {"value": 8 / t2, "unit": "1/s"}
    figs["threads2_over_threads1_throughput"] = {"value": t1 / t2, "unit": "ratio"}


def cmd_bench(a) -> int:
    """``vddo bench``: print each figure with its budget; ``--check`` exits 1 on a miss."""
    import sys

    from vddo.outputs import write_json

    figs = run_bench(quick=a.quick, only=tuple(a.only) if a.only else GROUPS)
    w = max(len(k) for k in figs)
    missed = []
    for k, f in figs.items():
        ok = within_budget(k, f["value"])
        budget = ""
        if ok is not None:
            kind, bound = BUDGETS[k]
            f["budget"] = {"kind": kind, "bound": bound, "met": ok}
            budget = (
                f"  budget {'≤' if kind == 'max' else '≥'} {bound:g}: {'met' if ok else 'MISSED'}"
            )
            if not ok:
                missed.append(k)
        print(f"{k:{w}s}  {f['value']:12.4g}  {f['unit']:5s}{budget}".rstrip())
    if a.json:
        write_json(a.json, {"figures": figs}, "--json")
    if a.check and missed:
        print(f"vddo: error: budget missed: {', '.join(missed)}", file=sys.stderr)
        return 1
    return 0
