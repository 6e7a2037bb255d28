"""The ``vddo`` command: run, list, reproduce, view, bench.

Errors print one line on stderr and exit 2 (no traceback unless ``--debug``); outputs are written
into a temporary folder renamed in place, so a failed run leaves nothing half-written.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from vddo.exceptions import ConfigError, VddoError


def summary_of(tr, has_constraint: bool) -> dict:
    from vddo.metrics import orbit_rmse, window_max_abs, window_mean_abs

    t = tr.t_ticks
    out = {
        "orbit_rmse": orbit_rmse(t, tr.logs["xi"]) if "xi" in tr.logs and len(t) else None,
        "constraint_error_final": (
            window_max_abs(t, tr.logs["x"], 2.0) if has_constraint and "x" in tr.logs else 0.0
        ),
        "incomputable_ticks": int(tr.incomputable_ticks),
        "sim_seconds": float(tr.t[-1]),
        "wall_seconds": float(tr.wall_seconds),
    }
    if "H_tilde" in tr.logs:
        out["energy_error_final"] = window_mean_abs(t, tr.logs["H_tilde"], 2.0)
    return out


def _atomic_dir(out: Path):
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))


def _finish_dir(tmp: Path, out: Path):
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)


def write_outputs(
    sc, tr, out: Path, figures=True, record=True, summary_path=None, light=False
) -> dict:
    from vddo.viz.figures import run_figures

    summ = summary_of(tr, sc.cmap is not None)
    tmp = _atomic_dir(out)
    try:
        tr.save(tmp / "trajectory.npz")
        (tmp / "summary.json").write_text(json.dumps(summ, indent=2) + "\n")
        holds = [(h.t_start, h.t_end) for h in sc.simulator.plant.holds]
        if figures:
            run_figures(tr, tmp, sc.orbits, sc.orbit_coordinates, holds)
        if record:
            from vddo.viz.meshcat_viz import record_html

            record_html(sc.robot, tr, tmp / "recording.html", cmap=sc.cmap, light=light)
        _finish_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if summary_path:
        p = Path(summary_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(summ, indent=2) + "\n")
    return summ


def cmd_run(a) -> int:
    from vddo import scenario

    sc = scenario.load(a.scenario)
    out = Path(a.out) if a.out else Path("results") / sc.name
    t_final = a.t_final or sc.t_final
    tr = sc.run(progress=not a.quiet and t_final > 1.0, t_final=t_final)
    summ = write_outputs(
        sc,
        tr,
        out,
        figures=not a.no_figures,
        record=not a.no_record,
        summary_path=a.summary,
        light=a.light,
    )
    print(f"{sc.name}: {summ['sim_seconds']:.2f} s simulated in {summ['wall_seconds']:.2f} s")
    for k, v in summ.items():
        if k not in ("sim_seconds", "wall_seconds"):
            print(f"  {k:24s} {v if v is None or isinstance(v, int) else f'{v:.3e}'}")
    print(f"  outputs                  {out}/")
    if a.live:
        from vddo.viz.meshcat_viz import play_live

        def hold_viewer(url):
            print(f"meshcat: {url} (replayed; press Enter to close)", flush=True)
            if sys.stdin.isatty():
                input()

        info = play_live(
            sc.robot, tr, fps=a.fps, speed=a.speed, cmap=sc.cmap, light=a.light, on_done=hold_viewer
        )
        print(f"  streamed {info['frames']} frames in {info['seconds']:.2f} s")
    return 0


def cmd_list(a) -> int:
    from vddo import scenario
    from vddo.model import robot_names

    print("robots (robots/):", ", ".join(robot_names()))
    print("scenarios (examples/):", ", ".join(scenario.example_names()))
    print("reproductions: zda-letter, zda-interaction, garofalo")
    return 0


def cmd_view(a) -> int:
    from vddo import scenario
    from vddo.sim import Trajectory

    tr = Trajectory.load(a.run)
    sc = scenario.load(tr.meta.get("file"))
    out = Path(a.out) if a.out else Path(a.run).resolve().parent
    from vddo.viz.figures import run_figures
    from vddo.viz.meshcat_viz import record_html

    holds = [(h.t_start, h.t_end) for h in sc.simulator.plant.holds]
    paths = run_figures(tr, out, sc.orbits, sc.orbit_coordinates, holds)
    if not a.no_record:
        paths.append(record_html(sc.robot, tr, out / "recording.html", cmap=sc.cmap, light=a.light))
    for p in paths:
        print(p)
    return 0


def cmd_reproduce(a) -> int:
    if a.name == "zda-letter":
        from vddo.reproduce import zda_letter as z

        res, sec = z.timed_run()
        print(z.table(res))
        print(f"(375 trials in {sec:.2f} s)")
        if a.json:
            Path(a.json).write_text(json.dumps(z.as_json(res), indent=2) + "\n")
        if a.figures:
            from vddo.reproduce.zda_figures import letter_figures

            for p in letter_figures(res, Path(a.figures)):
                print(p)
    elif a.name == "zda-interaction":
        from vddo.reproduce import zda_interaction as zi

        res = zi.run()
        print(zi.table(res))
        if a.json:
            Path(a.json).write_text(
                json.dumps({k: zi.after_release(r) for k, r in res.items()}, indent=2) + "\n"
            )
        if a.figures:
            for p in zi.figures(res, Path(a.figures)):
                print(p)
    else:
        from vddo.reproduce import garofalo as g

        res = g.run_all(progress=not a.quiet)
        print(g.table(res))
        if a.json:
            Path(a.json).write_text(json.dumps(g.as_json(res), indent=2) + "\n")
        if a.figures:
            for p in g.figures(res, Path(a.figures)):
                print(p)
    return 0


def cmd_bench(a) -> int:
    from vddo.bench import BUDGETS, GROUPS, run_bench, within_budget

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
        Path(a.json).write_text(json.dumps({"figures": figs}, indent=2) + "\n")
    if a.check and missed:
        print(f"vddo: error: budget missed: {', '.join(missed)}", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="vddo", description="Clock-free orbital control of URDF robots."
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a scenario (default: the embedded planar 3-DOF demo)")
    r.add_argument("scenario", nargs="?", help="TOML file or example name")
    r.add_argument("--out", help="output folder (default results/<name>/)")
    r.add_argument("--summary", help="also write the summary JSON here")
    r.add_argument("--t-final", type=float, help="override the run length [s]")
    r.add_argument("--live", action="store_true", help="stream to a meshcat server on 127.0.0.1")
    r.add_argument("--fps", type=float, default=30.0)
    r.add_argument("--speed", type=float, default=1.0, help="live playback speed (× real time)")
    r.add_argument(
        "--light",
        action="store_true",
        help="record/stream collision meshes where the robot has them (small pages)",
    )
    r.add_argument("--no-figures", action="store_true")
    r.add_argument("--no-record", action="store_true")
    r.add_argument("--quiet", action="store_true")
    r.set_defaults(fn=cmd_run)
    s = sub.add_parser("list", help="robots and scenarios")
    s.set_defaults(fn=cmd_list)
    v = sub.add_parser("view", help="re-render figures and the recording of a saved run")
    v.add_argument("run")
    v.add_argument("--out")
    v.add_argument("--no-record", action="store_true")
    v.add_argument("--light", action="store_true")
    v.set_defaults(fn=cmd_view)
    rp = sub.add_parser("reproduce", help="paper reproductions")
    rp.add_argument("name", choices=("zda-letter", "zda-interaction", "garofalo"))
    rp.add_argument("--json")
    rp.add_argument("--figures")
    rp.add_argument("--quiet", action="store_true")
    rp.set_defaults(fn=cmd_reproduce)
    b = sub.add_parser("bench", help="speed figures (ratios against bare Pinocchio calls)")
    b.add_argument("--json")
    b.add_argument("--quick", action="store_true", help="fewer repetitions")
    b.add_argument(
        "--only", nargs="+", choices=["rk4", "task", "zda"], help="figure groups (default all)"
    )
    b.add_argument("--check", action="store_true", help="exit 1 if a budget is missed")
    b.set_defaults(fn=cmd_bench)
    return p


def _check_output_paths(a) -> None:
    """Refuse unwritable output files before any work is done."""
    for attr in ("json", "summary"):
        p = getattr(a, attr, None)
        if p and not Path(p).resolve().parent.is_dir():
            raise ConfigError(
                f"--{attr} {p!r}: folder {str(Path(p).resolve().parent)!r} does not exist"
            )


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    try:
        _check_output_paths(a)
        return a.fn(a)
    except VddoError as e:
        if a.debug:
            raise
        msg = " ".join(str(e).split())
        print(f"vddo: error: {msg}", file=sys.stderr)
        return 2
    except OSError as e:  # a file the user named could not be read or written
        if a.debug:
            raise
        print(f"vddo: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vddo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
