"""The study commands: ``vddo inspect``, ``check``, ``analyze`` and ``sweep``."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from vddo.cli.common import EXIT_OK, positive_option, write_files
from vddo.exceptions import ConfigError
from vddo.outputs import write_json


def cmd_inspect(a) -> int:
    from vddo import scenario
    from vddo.cli.inspect import inspect_robot, parse_q
    from vddo.model import Robot

    sc = scenario.load(a.scenario) if a.scenario else None
    robot = sc.robot if sc is not None else Robot.load(a.robot, fixed_base=a.fixed_base)
    print(inspect_robot(robot, parse_q(a.q), sc))
    return EXIT_OK


def cmd_check(a) -> int:
    from vddo import scenario
    from vddo.cli.inspect import check_scenario

    sc = scenario.load(a.scenario)
    lines, blocking, warns = check_scenario(sc)
    for line in lines:
        print(line)
    for w in warns:
        print(f"vddo: warning: {w}", file=sys.stderr)
    if blocking:
        raise ConfigError(blocking[0])
    print("  ok: nothing blocks a run" + (f" ({len(warns)} warning(s))" if warns else ""))
    return EXIT_OK


def cmd_analyze(a) -> int:
    from vddo import scenario
    from vddo.analysis.analyze import analyze, figures

    positive_option(a, "t_final", "--t-final")
    sc = scenario.load(a.scenario)
    res = analyze(sc, a.t_final)
    public = {k: v for k, v in res.items() if not k.startswith("_")}
    print(
        f"{sc.name}: verdict {public['verdict']}, period {_g(public['period'])} s, "
        f"convergence time {_g(public['convergence_time'])} s"
    )
    if public.get("multipliers"):
        mods = ", ".join(f"{abs(complex(*m)):.4g}" for m in public["multipliers"])
        print(f"  Floquet multipliers |λ| ({public['map']}): {mods}")
        print(
            f"  max nontrivial |λ| = {public['max_nontrivial_modulus']:.4g}, stable = "
            f"{public['stable']}, trivial |λ − 1| = {public['trivial_multiplier_error']:.2e}, "
            f"step sizes agree to {public['step_agreement']:.1e}"
        )
    if a.json:
        write_json(a.json, public, "--json")
    if a.figures:
        write_files(a.figures, "--figures", lambda d: figures(res, sc, d))
    return EXIT_OK


def cmd_sweep(a) -> int:
    from vddo.viz.drawer import Drawer

    positive_option(a, "t_final", "--t-final")
    if a.workers is not None and a.workers < 1:
        raise ConfigError(f"--workers must be ≥ 1, got {a.workers}")
    if a.samples is not None and a.samples < 1:
        raise ConfigError(f"--samples must be ≥ 1, got {a.samples}")
    import vddo.analysis.sweep  # noqa: F401  (and with it vddo.analysis, Pinocchio, the core)

    # the figure's process, forked once this one has imported those, imports only matplotlib
    # while the points are built and run
    with Drawer(("vddo.analysis.sweep_figures", "vddo.viz.figures")) as drawer:
        return _sweep(a, drawer)


def _sweep(a, drawer) -> int:
    from vddo import scenario
    from vddo.analysis import sweep as sw
    from vddo.outputs import record

    varies = sw.parse_vary(a.vary)
    sc = scenario.load(a.scenario)
    out = Path(a.out) if a.out else Path("results") / f"{sc.name}_sweep"
    points = sw.grid(varies, a.samples, a.seed)
    provenance = {"vary": varies, "samples": a.samples, "seed": a.seed}
    # a folder of another sweep is refused before every point is built, then again by sw.sweep
    out = sw.check(out, sc.text, points, a.t_final, **provenance)[0]
    if a.scheduler:
        sw.check_scheduler(a.scheduler)  # a typo, or nothing there, before every point is built
    sw.validate(sc.text, sc.file, points)  # every point before any runs
    bar = None
    if not a.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(points), unit="point", leave=False)

    def progress(done, total):
        if bar is not None:
            bar.n = done
            bar.refresh()

    t0 = time.perf_counter()
    how: dict = {}

    def finished(rows) -> None:  # the figure drawn while the cluster closes
        if bar is not None:
            bar.close()
        counts: dict[str, int] = {}
        for r in rows:
            counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
        print(
            f"{sc.name}: {len(rows)} points in {time.perf_counter() - t0:.1f} s{_where(how)}: "
            + ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
            + (" (why: the error column of results.csv)" if counts.get("error") else ""),
            flush=True,
        )
        keys = [p for p, _ in varies]
        drawer.submit("vddo.analysis.sweep_figures:figures", rows, keys, out, sc.name)

    try:
        sw.sweep(
            sc.text,
            sc.file,
            points,
            out,
            a.workers,
            a.scheduler,
            a.t_final,
            progress,
            command=sys.argv,
            execution=how,
            finished=finished,
            **provenance,
        )
        paths = drawer.result()
    except BaseException:
        drawer.close()
        for p in out.glob("sweep_*.tmp.png"):  # a figure cut short, in the finished folder
            p.unlink(missing_ok=True)
        raise
    finally:
        if bar is not None:
            bar.close()
    record(out, paths)
    for p in paths:
        print(p)
    print(f"  outputs {out}/")
    return EXIT_OK


def _where(how: dict) -> str:
    """How the sweep ran, for its summary line: said where it ran in this process."""
    if how.get("where") != "this process":
        return ""
    n = how.get("threads", 1)
    threads = f"{n} thread{'s' if n != 1 else ''}"
    return f" (in this process on {threads}: a small sweep; --workers N for Dask)"


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def letter_sweep(a):
    """Table II with every trial a scenario run, through ``vddo sweep``'s machinery."""
    import tempfile
    import time

    from vddo.analysis.sweep import sweep
    from vddo.reproduce import zda_letter_sweep as zs

    if a.workers is not None and a.workers < 1:
        raise ConfigError(f"--workers must be ≥ 1, got {a.workers}")
    pts, sets = zs.points()
    t0 = time.perf_counter()
    # kept with --out, and resumed by the same command (refused if sweep.json says the
    # trials, their scenario or the vddo version changed since)
    run = {"workers": a.workers, "scheduler": a.scheduler, "command": sys.argv}
    if a.out:
        rows = sweep(zs.SCENARIO, "<zda-letter>", pts, Path(a.out), **run)
    else:
        with tempfile.TemporaryDirectory(prefix="vddo-letter-") as tmp:
            rows = sweep(zs.SCENARIO, "<zda-letter>", pts, Path(tmp), **run)
    return zs.table_from_rows(rows, sets), time.perf_counter() - t0
