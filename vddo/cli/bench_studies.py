"""``vddo bench --only studies``: what a study pays around the compiled loop, each as a ratio
measured in the same run — the whole ``vddo run`` process over a bare ``import pinocchio``
process, ``summarize`` over the compiled run it summarises, ``vddo.rollout`` on two threads
over one, and a sweep's wall time per point over the compiled run of one point."""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def vddo_command() -> list[str]:
    """The installed ``vddo`` console script beside this interpreter (what a user runs, its
    start-up included), else ``python -m vddo.cli``."""
    script = Path(sys.executable).with_name("vddo")
    return [str(script)] if script.exists() else [sys.executable, "-m", "vddo.cli"]


# the timed processes may write .pyc files, as Python does by default: with
# PYTHONDONTWRITEBYTECODE set (some CI images set it), an editable install would compile every
# vddo module in every timed process (about 0.1 s of a bare run), which no user's run pays twice
_BYTECODE_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _process_seconds(cmd: list[str], out: Path | None = None) -> tuple[float, float]:
    """(wall, CPU) time [s] of one whole process, interpreter start to exit (CPU: user + system
    of all its threads, which a machine loaded by others inflates much less than the wall
    time); its run folder removed."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_BYTECODE_ENV
    )
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out is not None:
        shutil.rmtree(out, ignore_errors=True)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def e2e_figures(figs: dict, rounds: int) -> None:
    """``vddo run`` of the default scenario as a whole process, bare (``--no-record
    --no-figures``) and as by default (figures and page), over ``python -c "import
    pinocchio"``: the three in alternation (a change of load hits all alike), ``rounds`` ≥ 5
    times, medians of the wall times (the budgets) and of the CPU times (``_cpu``, for a
    loaded machine)."""
    rounds = max(5, rounds)
    with tempfile.TemporaryDirectory(prefix="vddo-bench-") as tmp:
        out = Path(tmp) / "run"
        run = [*vddo_command(), "run", "--quiet", "--out", str(out)]
        cmds = {
            "import_pinocchio": ([sys.executable, "-c", "import pinocchio"], None),
            "e2e_bare": ([*run, "--no-record", "--no-figures"], out),
            "e2e_default": (run, out),
        }
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
        _process_seconds(cmds["e2e_bare"][0], out)  # warm: the OS file cache, .pyc files
        for _ in range(rounds):
            for k, (cmd, folder) in cmds.items():
                times[k].append(_process_seconds(cmd, folder))
    for i, suffix in ((0, ""), (1, "_cpu")):
        med = {k: statistics.median(x[i] for x in v) for k, v in times.items()}
        for k, v in med.items():
            figs[f"{k}{suffix}_seconds"] = {"value": v, "unit": "s"}
        for k in ("e2e_bare", "e2e_default"):
            figs[f"{k}_over_import_pinocchio{suffix}"] = {
                "value": med[k] / med["import_pinocchio"],
                "unit": "ratio",
            }


def summarize_figures(figs: dict, rounds: int) -> None:
    """``Scenario.summarize`` of the default scenario's run over that compiled run (the
    pre-run analysis given, as ``vddo run`` does): best of ``rounds``, in alternation. The
    summary keeps what it computes once per orbit (its curve's point cloud), as a sweep worker
    does between points; the first call, which builds it, is timed apart."""
    from vddo import scenario
    from vddo.scenario.preflight import preflight

    sc = scenario.load(None)
    analysis = preflight(sc, sc.t_final).analysis
    tr = sc.run(analysis=analysis)
    assert tr.meta["loop"] == "compiled", sc.simulator.loop_note
    t0 = time.perf_counter()
    sc.summarize(tr)
    first = time.perf_counter() - t0
    t_run, t_sum = float("inf"), float("inf")
    for _ in range(max(3, rounds)):
        t0 = time.perf_counter()
        tr = sc.run(analysis=analysis)
        t1 = time.perf_counter()
        sc.summarize(tr)
        t2 = time.perf_counter()
        t_run, t_sum = min(t_run, t1 - t0), min(t_sum, t2 - t1)
    figs["run_default_ms"] = {"value": 1e3 * t_run, "unit": "ms"}
    figs["summarize_default_ms"] = {"value": 1e3 * t_sum, "unit": "ms"}
    figs["summarize_default_first_ms"] = {"value": 1e3 * first, "unit": "ms"}
    figs["summarize_over_run_default"] = {"value": t_sum / t_run, "unit": "ratio"}


def rollout_figures(figs: dict, rounds: int) -> None:
    """:func:`vddo.rollout` of 64 starts of the default scenario (its q0 moved by up to ≈ 0.1
    rad, seeded) with ``threads=2`` over ``threads=1``: whole calls (the copy the second thread
    builds included), best of ``rounds``, in alternation."""
    import numpy as np

    from vddo import scenario
    from vddo.scenario.rollout import rollout

    sc = scenario.load(None)
    Q = sc.q0 + 0.05 * np.random.default_rng(0).standard_normal((64, sc.robot.nq))
    rollout(sc, Q[:2], threads=2, t_final=0.1)  # warm: what a first run builds once
    t1, t2 = float("inf"), float("inf")
    for _ in range(rounds):
        for threads in (1, 2):
            t0 = time.perf_counter()
            rollout(sc, Q, threads=threads)
            dt = time.perf_counter() - t0
            t1, t2 = (min(t1, dt), t2) if threads == 1 else (t1, min(t2, dt))
    figs["rollout_runs_per_second_threads1"] = {"value": 64 / t1, "unit": "1/s"}
    figs["rollout_runs_per_second_threads2"] = {"value": 64 / t2, "unit": "1/s"}
    figs["rollout_threads2_over_threads1"] = {"value": t1 / t2, "unit": "ratio"}


BASIN = Path(__file__).resolve().parents[2] / "docs" / "basin_1dof.toml"  # in a checkout


def sweep_figures(figs: dict, rounds: int) -> None:
    """``vddo sweep`` of ``docs/basin_1dof.toml`` over 41 values of ``simulation.q0[0]`` on 2
    workers, the whole command (its cluster's start included): its wall time per point over the
    compiled run of one such point (best of ``rounds`` each; where the checkout's docs/ is).
    ``sweep_default_…``: the same command without ``--workers``, as vddo chooses to run it (in
    its own process on threads, for a sweep this small), in alternation with it."""
    from vddo import scenario

    if not BASIN.is_file():
        return
    sc = scenario.load(BASIN)
    t_run = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        tr = sc.run()
        t_run = min(t_run, time.perf_counter() - t0)
    assert tr.meta["loop"] == "compiled", sc.simulator.loop_note
    walls: dict[str, list[float]] = {"sweep": [], "sweep_default": []}
    with tempfile.TemporaryDirectory(prefix="vddo-bench-") as tmp:
        out = Path(tmp) / "sweep"
        cmd = [*vddo_command(), "sweep", str(BASIN), "--vary", "simulation.q0[0]=-2:2:41"]
        cmd += ["--quiet", "--out", str(out)]
        for _ in range(rounds):
            walls["sweep"].append(_process_seconds([*cmd, "--workers", "2"], out)[0])
            walls["sweep_default"].append(_process_seconds(cmd, out)[0])
    for name, w in walls.items():
        per_point = min(w) / 41
        figs[f"{name}_point_ms"] = {"value": 1e3 * per_point, "unit": "ms"}
        figs[f"{name}_point_over_run"] = {"value": per_point / t_run, "unit": "ratio"}


def studies_figures(figs: dict, reps: int, quick: bool) -> None:
    """The ``studies`` group of ``vddo bench`` (see the module docstring)."""
    summarize_figures(figs, 3 if quick else 5)
    e2e_figures(figs, 5 if quick else 7)
    rollout_figures(figs, 1 if quick else 2)
    sweep_figures(figs, 1 if quick else 2)
