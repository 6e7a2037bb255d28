"""``vddo bench --only studies``: what a study pays around the compiled loop, each as a ratio
measured in the same run — the whole ``vddo run`` process over a bare ``import pinocchio``
process, and ``summarize`` over the compiled run it summarises."""

from __future__ import annotations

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


def _process_seconds(cmd: list[str], out: Path | None = None) -> tuple[float, float]:
    """(wall, CPU) time [s] of one whole process, interpreter start to exit (CPU: user + system
    of all its threads, which a machine loaded by others inflates much less than the wall
    time); its run folder removed."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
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


def studies_figures(figs: dict, reps: int, quick: bool) -> None:
    """The ``studies`` group of ``vddo bench`` (see the module docstring)."""
    summarize_figures(figs, 3 if quick else 5)
    e2e_figures(figs, 5 if quick else 7)
