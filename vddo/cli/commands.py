"""The ``vddo`` command: run, list, reproduce, view, video, bench.

Errors print one line on stderr and exit 2 (no traceback unless ``--debug``); every option and
output path is checked before any work; outputs are written into a staging folder renamed in
place (:mod:`vddo.outputs`), which never replaces a folder or file vddo did not write.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys

import numpy as np

from vddo.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_SIGNAL_BASE,
    write_files,
)
from vddo.cli.listing import VersionAction, cmd_list
from vddo.cli.orbit import add_orbit_parser
from vddo.cli.run import cmd_run
from vddo.cli.signals import (
    Terminated,
    install_signals,
    quiet_stdout,
    raise_received,
    restore_signals,
    signals_raised,
)
from vddo.cli.study import cmd_analyze, cmd_check, cmd_inspect, cmd_sweep, letter_sweep
from vddo.cli.video import add_video_parser
from vddo.cli.view import cmd_view
from vddo.exceptions import ConfigError, VddoError
from vddo.outputs import write_json


def cmd_reproduce(a) -> int:
    letter_only = [o for o in ("sweep", "basin", "workers", "scheduler", "out") if getattr(a, o)]
    if letter_only and a.name != "zda-letter":
        raise ConfigError(f"--{letter_only[0]} applies to zda-letter only")
    if a.basin is not None and (a.basin < 5 or (a.basin - 1) % 4 or not a.figures):
        raise ConfigError(
            f"--basin {a.basin}: give N ≥ 5 with N − 1 divisible by 4 (the grid then holds the "
            "letter's 25 starts), together with --figures DIR"
        )
    if a.name == "zda-letter":
        from vddo.reproduce import zda_letter as z

        if a.sweep:
            res, sec = letter_sweep(a)
            print(z.table(res))
            print(f"(375 runs in {sec:.1f} s, one scenario run per trial, on Dask)")
        else:
            res, sec = z.timed_run()
            print(z.table(res))
            print(f"(375 trials in {sec:.2f} s)")
        if a.json:
            write_json(a.json, z.as_json(res), "--json")
        if a.figures:
            from vddo.reproduce.zda_figures import letter_figures

            def make(fdir):
                paths = list(letter_figures(res, fdir))
                if a.basin:
                    from vddo.reproduce.zda_figures import basin_figure

                    paths.append(basin_figure(z.basins(a.basin), fdir))
                return paths

            write_files(a.figures, "--figures", make)
    elif a.name == "zda-interaction":
        from vddo.reproduce import zda_interaction as zi

        res = zi.run()
        print(zi.table(res))
        if a.json:
            write_json(a.json, {k: zi.after_release(r) for k, r in res.items()}, "--json")
        if a.figures:
            write_files(a.figures, "--figures", lambda d: zi.figures(res, d))
    else:
        from vddo.reproduce import garofalo as g

        res = g.run_all(progress=not a.quiet)
        print(g.table(res))
        if a.json:
            write_json(a.json, g.as_json(res), "--json")
        if a.figures:
            write_files(a.figures, "--figures", lambda d: g.figures(res, d))
    return 0


def cmd_bench(a) -> int:
    from vddo.cli.bench import cmd_bench as bench

    return bench(a)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="vddo", description="Clock-free orbital control of URDF robots."
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.add_argument("--version", action=VersionAction, help="show the version and exit")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a scenario (default: the embedded planar 3-DOF demo)")
    r.add_argument("scenario", nargs="?", help="TOML file or example name")
    r.add_argument("--out", help="output folder (default results/<name>/)")
    r.add_argument("--summary", help="also write the summary JSON here")
    r.add_argument("--t-final", type=float, help="override the run length [s]")
    r.add_argument("--live", action="store_true", help="stream to a meshcat server on 127.0.0.1")
    r.add_argument(
        "--fps", type=float, default=30.0, help="frames per second of the page or the live view"
    )
    r.add_argument("--speed", type=float, default=1.0, help="live playback speed (× real time)")
    r.add_argument(
        "--light",
        action="store_true",
        help="record/stream collision meshes where the robot has them (small pages)",
    )
    r.add_argument("--no-figures", action="store_true", help="write no PNG figures")
    r.add_argument("--no-record", action="store_true", help="write no recording.html")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--strict", action="store_true", help="exit 4 when the verdict is not 'converged'"
    )
    r.set_defaults(fn=cmd_run)
    ins = sub.add_parser("inspect", help="joints, frames, mass and gains of a robot")
    ins.add_argument("robot", nargs="?", help="robots/ or example-robot-data name, or a URDF")
    ins.add_argument("--q", help="configuration (nq numbers, comma separated)")
    ins.add_argument("--scenario", help="also Λ_x and the automatic gains of its constraints")
    ins.add_argument("--fixed-base", action="store_true", help="weld a floating base")
    ins.set_defaults(fn=cmd_inspect)
    ck = sub.add_parser("check", help="validate and analyse a scenario without running it")
    ck.add_argument("scenario", nargs="?", help="TOML file or example name")
    ck.set_defaults(fn=cmd_check)
    an = sub.add_parser("analyze", help="period, convergence and Floquet multipliers")
    an.add_argument("scenario", nargs="?", help="TOML file or example name")
    an.add_argument("--t-final", type=float, help="run length to steady state [s]")
    an.add_argument("--json", help="also write the analysis as strict JSON here")
    an.add_argument("--figures", help="write the analysis figures into this folder")
    an.set_defaults(fn=cmd_analyze)
    sp = sub.add_parser("sweep", help="a scenario at many points of its keys, on Dask")
    sp.add_argument("scenario", nargs="?", help="TOML file or example name")
    sp.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="PATH=SPEC",
        help="e.g. simulation.q0[0]=-0.5:0.5:11 or law.K_omega=50,100,200",
    )
    sp.add_argument("--samples", type=int, help="random points from the ranges instead of a grid")
    sp.add_argument("--seed", type=int, default=0, help="seed of --samples")
    sp.add_argument("--workers", type=int, help="LocalCluster worker processes (default: cores)")
    sp.add_argument("--scheduler", help="an existing Dask scheduler, tcp://HOST:PORT")
    sp.add_argument("--t-final", type=float, help="override each run's length [s]")
    sp.add_argument(
        "--out", help="output folder (default results/<name>_sweep/); resumed if vddo's"
    )
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(fn=cmd_sweep)
    s = sub.add_parser("list", help="robots and scenarios")
    s.add_argument(
        "--robots",
        action="store_true",
        help="every robot name vddo loads (robots/ and example-robot-data) with nq and nv",
    )
    s.set_defaults(fn=cmd_list)
    v = sub.add_parser("view", help="re-render figures and the recording of a saved run")
    v.add_argument("run", help="a trajectory.npz written by vddo run")
    v.add_argument("--out", help="folder for the figures and page (default: the run's own)")
    v.add_argument("--no-record", action="store_true", help="write no recording.html")
    v.add_argument("--light", action="store_true", help="collision meshes where the robot has them")
    v.set_defaults(fn=cmd_view)
    rp = sub.add_parser("reproduce", help="paper reproductions")
    rp.add_argument(
        "name", choices=("zda-letter", "zda-interaction", "garofalo"), help="which paper result"
    )
    rp.add_argument("--json", help="also write the table as strict JSON here")
    rp.add_argument("--figures", help="write the figures into this folder")
    rp.add_argument("--quiet", action="store_true", help="no progress bar")
    rp.add_argument(
        "--sweep",
        action="store_true",
        help="zda-letter: every trial a scenario run, on Dask (like vddo sweep)",
    )
    rp.add_argument(
        "--basin",
        type=int,
        metavar="N",
        help="zda-letter with --figures: also each set from N × N starts (zda_letter_basins.png)",
    )
    rp.add_argument("--workers", type=int, help="--sweep: local worker processes (default: cores)")
    rp.add_argument("--scheduler", help="--sweep: address of an existing Dask scheduler")
    rp.add_argument("--out", help="--sweep: keep the rows here (resumed by the same command)")
    rp.set_defaults(fn=cmd_reproduce)
    b = sub.add_parser("bench", help="speed figures (ratios against bare Pinocchio calls)")
    b.add_argument("--json", help="also write the figures as strict JSON here")
    b.add_argument("--quick", action="store_true", help="fewer repetitions")
    b.add_argument(
        "--only",
        nargs="+",
        choices=["rk4", "task", "zda", "monitor", "loop", "studies", "floor", "controller"],
        help="figure groups (default all)",
    )
    b.add_argument("--check", action="store_true", help="exit 1 if a budget is missed")
    b.set_defaults(fn=cmd_bench)
    add_orbit_parser(sub)
    add_video_parser(sub)
    return p


def _check_output_paths(a) -> None:
    """Refuse output paths vddo must not or cannot write, before any work is done."""
    from vddo.outputs import check_files_dir, check_output_file

    if getattr(a, "json", None):
        check_output_file(a.json, "--json")
    if getattr(a, "figures", None):
        check_files_dir(a.figures, "--figures")


def main(argv=None, drawer=None) -> int:
    """The ``vddo`` command. Exit codes: 0 done (whatever the verdict), 2 bad input (one
    ``vddo: error:`` line, nothing written), 3 the run diverged (its folder is written), 4 not
    converged under ``--strict``, 130 interrupted (SIGINT), 129 / 143 hung up / terminated
    (SIGHUP / SIGTERM); after a signal nothing is left behind. A closed stdout (``| head``)
    ends quietly with 0. ``drawer``: the drawing process :func:`vddo.cli.main` forked for a
    ``vddo run`` (:class:`vddo.viz.drawer.Drawer`)."""
    a = build_parser().parse_args(argv)
    if a.cmd == "run":
        a.drawer = drawer  # the figures' process vddo.cli.main forked already, if any
    old = install_signals()
    try:
        with signals_raised():  # a signal an extension's import turned into its own error
            raise_received()  # one a library's optional import dropped while this loaded
            _check_output_paths(a)
            return a.fn(a)
    except VddoError as e:
        if a.debug:
            raise
        _error(" ".join(str(e).split()))
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        quiet_stdout()
        return EXIT_OK
    except OSError as e:  # a file the user named could not be read or written
        if a.debug:
            raise
        _error(" ".join(str(e).split()))
        return EXIT_BAD_INPUT
    except (ArithmeticError, np.linalg.LinAlgError) as e:  # a number the checks let through
        # broke the numerics: one line, as for any bad input
        if a.debug:
            raise
        _error(
            f"a numerical failure ({type(e).__name__}: {e}): check the robot's inertias "
            "and the scenario's gains"
        )
        return EXIT_BAD_INPUT
    except MemoryError:
        _error("out of memory (use a larger dt or a shorter t_final)")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _error("interrupted (nothing written)", "")
        return EXIT_INTERRUPTED
    except Terminated as e:
        name = signal.Signals(e.signum).name
        _error(f"stopped by {name} (nothing written)", "")
        return EXIT_SIGNAL_BASE + e.signum
    finally:
        restore_signals(old)


def _error(msg: str, kind: str = "error: ") -> None:
    # a progress bar may hold the line: the message starts on a fresh one
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
    print(f"vddo: {kind}{msg}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
