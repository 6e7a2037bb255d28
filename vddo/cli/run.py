"""``vddo run``: a scenario run and its folder (trajectory, summary, figures, recorded page).

The figures are drawn by a :class:`vddo.viz.drawer.Drawer` process, started before the scenario
is loaded: it imports matplotlib while this process builds and runs the scenario, and draws
while this one writes the page. Without that process (``--no-figures``), the page's modules
(meshcat, a quarter of a second) are imported by a thread of this process while the scenario
runs (:func:`import_behind`)."""

from __future__ import annotations

import importlib
import sys
import threading
from pathlib import Path

from vddo.cli.common import EXIT_DIVERGED, EXIT_NOT_CONVERGED, EXIT_OK, positive_option
from vddo.cli.signals import raise_received
from vddo.exceptions import ConfigError, DivergenceError
from vddo.outputs import GENERATOR, dumps


def write_run(
    sc,
    tr,
    summary: dict,
    out: Path,
    figures=True,
    record=True,
    light=False,
    summary_path=None,
    drawer=None,
) -> Path:
    """Write a run folder atomically (:class:`vddo.outputs.RunDir`): trajectory.npz,
    summary.json (strict JSON), the figures and the recorded page; with ``summary_path`` also
    that copy of the summary, staged beside its target and renamed in place only once the
    folder is in place (a failure of either leaves neither). With ``drawer``
    (:class:`vddo.viz.drawer.Drawer`) the figures are drawn by its process while this one
    writes the rest; it is ended before a failed folder is removed."""
    from vddo.outputs import RunDir, remove_run_dir, stage_json, write_text_atomic

    with RunDir(out) as rd:
        try:
            if figures and len(tr.t_ticks):
                from vddo.viz.drawer import Drawer
                from vddo.viz.figure_data import figure_data

                holds = [(h.t_start, h.t_end) for h in sc.simulator.plant.holds]
                data = figure_data(tr, sc.orbits, sc.orbit_coordinates, holds, sc, summary)
                drawer = drawer or Drawer.in_this_process()
                # a drawing process draws the figures side by side (forked from it)
                split = not drawer.in_process
                drawer.submit("vddo.viz.figures:write_figures", data, rd.tmp, split)
            tr.save(rd.tmp / "trajectory.npz")
            write_text_atomic(rd.tmp / "summary.json", dumps({"generator": GENERATOR, **summary}))
            if record and len(tr.q) > 1:
                from vddo.viz.meshcat_viz import record_html

                record_html(sc.robot, tr, rd.tmp / "recording.html", cmap=sc.cmap, light=light)
            if figures and len(tr.t_ticks):
                drawer.result()
        except BaseException:
            if drawer is not None:
                drawer.close()  # nothing more is written into the folder that goes now
            raise
        raise_received()  # a signal something dropped during the run: nothing put in place
        staged = stage_json(summary_path, summary, "--summary") if summary_path else None
        try:
            path = rd.commit()
        except BaseException:
            if staged is not None:
                staged.discard()
            raise
    if staged is not None:
        try:
            staged.commit()
        except BaseException:
            staged.discard()
            remove_run_dir(path)
            raise
    return path


def import_behind(module: str) -> threading.Thread:
    """Import ``module`` on a thread while this one goes on: the compiled loop releases the GIL,
    so the import runs beside it where a core is free (nothing else is imported between the
    scenario's load and its summary: no two imports wait on each other). What fails is left to
    the caller's own import of it, which then raises it."""

    def run() -> None:
        try:
            importlib.import_module(module)
        except BaseException:  # said again by the caller's own import
            pass

    t = threading.Thread(target=run, name=f"vddo-import-{module}", daemon=True)
    t.start()
    return t


def _print_summary(name: str, summ: dict, out: Path) -> None:
    loop = summ.get("loop")
    how = "compiled loop" if loop == "compiled" else f"Python loop: {summ.get('loop_note')}"
    print(f"{name}: {summ['sim_seconds']:.2f} s simulated in {summ['wall_seconds']:.2f} s ({how})")
    from vddo.sim.display import summary_rows

    for k, v in summary_rows(summ):
        print(f"  {k:26s} {v if v is None or isinstance(v, int) else f'{v:.3e}'}")
    print(f"  {'verdict':26s} {summ['verdict']}")
    print(f"  {'outputs':26s} {out}/")


def cmd_run(a) -> int:
    from vddo.outputs import check_output_file, check_run_dir

    # every option and output path is checked before the robot is even loaded
    positive_option(a, "t_final", "--t-final")
    positive_option(a, "fps", "--fps")
    positive_option(a, "speed", "--speed")
    if a.out:
        check_run_dir(a.out)
    if a.summary:
        check_output_file(a.summary, "--summary")
    drawer = getattr(a, "drawer", None)  # forked by vddo.cli.main, before NumPy's import
    if a.no_figures and drawer is not None:  # (an abbreviated --no-figures)
        drawer.close()
        drawer = None
    elif not a.no_figures and drawer is None:  # it imports matplotlib while the scenario runs
        from vddo.viz.drawer import Drawer

        drawer = Drawer()
    try:
        return _run(a, drawer)
    finally:
        if drawer is not None:
            drawer.close()


def _run(a, drawer) -> int:
    from vddo import scenario
    from vddo.outputs import check_run_dir

    sc = scenario.load(a.scenario)
    # the page's modules beside the run, where no drawing process is importing matplotlib on
    # the other core: there the figures end last, and the thread would only slow them
    if not a.no_record and not a.live and (drawer is None or drawer.in_process):
        import_behind("vddo.viz.meshcat_viz")  # (--live imports it at once)
    shown = Path(a.out) if a.out else Path("results") / sc.name  # as the user would type it
    out = check_run_dir(shown)
    if a.summary and Path(a.summary).resolve().is_relative_to(out):
        raise ConfigError(f"--summary {a.summary!r} lies inside the run folder {str(out)!r}")
    t_final = a.t_final or sc.t_final
    for note in sc.notes:  # what vddo chose for the user (gains, the projected start)
        print(f"vddo: {note}")
    sc.simulator.ticks(t_final)  # length and memory, before anything is allocated
    from vddo.scenario.preflight import preflight

    pf = preflight(sc, t_final)  # exactly what `vddo check` reports
    if pf.blocking:
        raise ConfigError(pf.blocking[0])
    warnings = list(pf.warnings)
    if not a.no_record or a.live:  # meshes that cannot be drawn, before the run
        warnings += sc.robot.check_meshes(a.light)
    if warnings and a.strict:
        raise ConfigError(f"--strict: {warnings[0]}")
    for w in warnings:
        print(f"vddo: warning: {w}", file=sys.stderr)
    analysis = pf.analysis
    live = None
    if a.live:
        from vddo.viz.meshcat_viz import LiveViewer

        live = LiveViewer(sc.robot, sc.q0, sc.simulator.dt, a.fps, a.speed, sc.cmap, light=a.light)
        print(f"meshcat: {live.url} (streaming while the run goes on)", flush=True)
    divergence = None
    try:
        try:
            tr = sc.run(
                progress=not a.quiet and t_final > 1.0 and sys.stderr.isatty(),
                t_final=t_final,
                observer=live.observe if live else None,
                observe_every=live.every if live else 1,
                analysis=analysis,
            )
        except DivergenceError as e:
            if e.trajectory is None:
                raise
            divergence, tr = e, e.trajectory
        summ = sc.summarize(tr, divergence)
        write_run(sc, tr, summ, out, not a.no_figures, not a.no_record, a.light, a.summary, drawer)
        _print_summary(sc.name, summ, shown)
        if summ["verdict"] != "converged":
            why = "; ".join(summ["reasons"]) or summ["verdict"]
            print(f"vddo: warning: {summ['verdict']}: {why}", file=sys.stderr)
        if live is not None:
            live.show_trace(tr)
            print(f"  streamed {live.frames} frames in {live.seconds:.2f} s")
            if sys.stdin.isatty():
                print(f"meshcat: {live.url} (press Enter to close)", flush=True)
                input()
    finally:
        if live is not None:
            live.close()
    if divergence is not None or summ["verdict"] == "diverged":  # a NaN, or a runaway
        return EXIT_DIVERGED
    if a.strict and summ["verdict"] != "converged":
        return EXIT_NOT_CONVERGED
    return EXIT_OK
