"""``vddo view``: the figures and the recorded page of a saved run, re-rendered."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from vddo.cli.common import write_files
from vddo.exceptions import ConfigError


def cmd_view(a) -> int:
    from vddo import scenario
    from vddo.outputs import check_files_dir
    from vddo.sim.trajectory import Trajectory

    tr = Trajectory.load(a.run)
    out = Path(a.out) if a.out else Path(a.run).resolve().parent
    check_files_dir(out, "--out")
    overrides = tr.meta.get("overrides")
    if overrides is not None and not (
        isinstance(overrides, dict) and all(isinstance(k, str) for k in overrides)
    ):
        raise ConfigError(f"{a.run!r}: its meta's overrides are not a table of key paths")
    text = tr.meta.get("scenario_text")
    if isinstance(text, str) and text:  # the run carries its scenario: no path is re-read
        sc = scenario.loads(text, str(tr.meta.get("file", "<scenario>")), tr.meta.get("overrides"))
    elif isinstance(tr.meta.get("file"), str):  # written by an older vddo: its file, as it was
        sc = scenario.load(tr.meta.get("file"))
    else:
        raise ConfigError(f"{a.run!r} names no scenario (meta has no scenario_text or file)")
    tr.check_against(sc.robot.model.nq, sc.robot.model.nv, a.run)  # before anything is written
    _check_logs(tr, sc, a.run)
    if not a.no_record:
        for w in sc.robot.check_meshes(a.light):
            print(f"vddo: warning: {w}", file=sys.stderr)
    from vddo.viz.figures import run_figures
    from vddo.viz.meshcat_viz import record_html

    holds = [(h.t_start, h.t_end) for h in sc.simulator.plant.holds]

    beside = Path(a.run).with_name("summary.json")  # the run's verdict, for the titles
    try:
        summary = json.loads(beside.read_text(encoding="utf-8")) if beside.is_file() else None
    except (OSError, ValueError):
        summary = None

    def make(folder):
        paths = run_figures(tr, folder, sc.orbits, sc.orbit_coordinates, holds, sc, summary)
        if not a.no_record:
            paths.append(
                record_html(sc.robot, tr, folder / "recording.html", cmap=sc.cmap, light=a.light)
            )
        return paths

    write_files(out, "--out", make)
    return 0


def _check_logs(tr, sc, path) -> None:
    """The logs the figures read are there, with a column per orbit."""
    from vddo.control import logs

    if not sc.orbits:
        return
    K = len(tr.t_ticks)
    for key in (logs.S, logs.S_DOT):
        x = tr.logs.get(key)
        if x is None or x.size < K * len(sc.orbits):
            raise ConfigError(
                f"{str(path)!r}: the log {key!r} of the run's {len(sc.orbits)} orbit(s) is "
                "missing or too short; it was not written by vddo run for this scenario"
            )
