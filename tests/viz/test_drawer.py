"""The drawing process (:class:`vddo.viz.drawer.Drawer`): what it draws is what this process
draws, byte for byte; what a job raises is raised here; it ignores SIGINT and is gone once
closed; and ``vddo run``, whose figures it draws, writes the figures ``vddo view`` draws here."""

import os
import signal
import sys

import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.viz.drawer import Drawer
from vddo.viz.figure_data import figure_data
from vddo.viz.figures import write_figures

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork")


@pytest.fixture(scope="module")
def run_data():
    sc = scenario.load("planar3_joint_spiric")
    tr = sc.run(t_final=2.0)
    return figure_data(tr, sc.orbits, sc.orbit_coordinates, (), sc, sc.summarize(tr))


def test_the_process_draws_what_this_process_draws(run_data, tmp_path):
    with Drawer() as d:
        assert not d.in_process
        # as vddo run asks: the figures side by side, each but the last in a forked process
        d.submit("vddo.viz.figures:write_figures", run_data, tmp_path / "there", True)
        there = d.result()
    here = write_figures(run_data, tmp_path / "here")
    assert (
        [p.name for p in there]
        == [p.name for p in here]
        == [
            "phase_portrait.png",
            "time_series.png",
        ]
    )
    for a, b in zip(there, here, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert not list((tmp_path / "there").glob("*.tmp.png"))


def test_a_jobs_error_is_raised_here_and_the_process_goes_on(tmp_path):
    with Drawer() as d:
        d.submit("vddo.viz.figures:write_figures", {"not": "figure data"}, tmp_path)
        with pytest.raises(KeyError, match="head"):
            d.result()
        d.submit("os.path:join", "a", "b")  # the next job is still served
        assert d.result() == os.path.join("a", "b")


def test_it_ignores_sigint_and_is_gone_once_closed():
    d = Drawer(preload=())
    proc = d._proc
    os.kill(proc.pid, signal.SIGINT)  # a Ctrl-C reaches the whole process group
    d.submit("os:getpid")
    assert d.result() == proc.pid  # still serving
    d.close()
    assert not proc.is_alive() and proc.exitcode is not None


def test_in_this_process_it_runs_the_job_when_asked(tmp_path):
    d = Drawer.in_this_process()
    assert d.in_process
    d.submit("os:getpid")
    assert d.result() == os.getpid()


def test_a_runs_figures_are_the_ones_view_draws_here(tmp_path):
    """``vddo run`` draws its figures in the drawing process, ``vddo view`` of its trajectory
    draws them in this one: the same PNG files."""
    out, view = tmp_path / "run", tmp_path / "view"
    argv = ["run", "planar3_joint_spiric", "--t-final", "2.0", "--quiet", "--no-record"]
    assert main([*argv, "--out", str(out)]) == 0
    assert main(["view", str(out / "trajectory.npz"), "--out", str(view), "--no-record"]) == 0
    for name in ("phase_portrait.png", "time_series.png"):
        assert (out / name).read_bytes() == (view / name).read_bytes(), name


def test_a_caller_killed_outright_leaves_no_drawing_process(tmp_path):
    """SIGKILL runs no cleanup: the process sees its caller's end of the pipe close (it holds
    no copy of it) and ends by itself."""
    import subprocess
    import time

    code = (
        "import os, sys, time\n"
        "from vddo.viz.drawer import Drawer\n"
        "d = Drawer(preload=())\n"
        "print(d._proc.pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        child = int(p.stdout.readline())
        p.kill()
        p.wait()
        t0 = time.monotonic()
        while os.path.exists(f"/proc/{child}") and time.monotonic() - t0 < 10:
            stat = open(f"/proc/{child}/stat").read().rsplit(")", 1)[-1].split()
            if stat[0] == "Z":  # ended, not yet reaped by init
                break
            time.sleep(0.01)
        alive = os.path.exists(f"/proc/{child}") and stat[0] != "Z"
        assert not alive, "the drawing process outlived its killed caller"
    finally:
        if p.poll() is None:
            p.kill()


# ---------------------------------------------------------------------------- Forked


def _sleep_then_write(path, seconds):
    import time

    time.sleep(seconds)
    path.write_text("late")
    return str(path)


def test_a_forked_call_returns_its_value_or_raises_its_error(tmp_path):
    from vddo.viz.drawer import Forked

    before = signal.getsignal(signal.SIGTERM)
    f = Forked(os.getpid)
    assert f.result() not in (os.getpid(), None)
    f = Forked(int, "not a number")
    with pytest.raises(ValueError, match="not a number"):
        f.result()
    assert Forked(_sleep_then_write, tmp_path / "a", 0.0).result() == str(tmp_path / "a")
    f = Forked(_sleep_then_write, tmp_path / "b", 30.0)
    f.kill()  # at once, and waited for
    assert not (tmp_path / "b").exists()
    assert signal.getsignal(signal.SIGTERM) is before  # put back once none is left


def _ps_children(pid: int) -> list[int]:
    from pathlib import Path

    out = []
    for f in Path(f"/proc/{pid}/task").glob("*/children"):
        out += [int(x) for x in f.read_text().split()]
    return out


def _gone(pid: int) -> bool:
    from pathlib import Path

    stat = Path(f"/proc/{pid}/stat")
    try:
        return stat.read_text().rsplit(")", 1)[-1].split()[0] == "Z"
    except FileNotFoundError:
        return True


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_forked_process_goes_with_the_one_that_forked_it(tmp_path, sig):
    """SIGTERM: the forked process is ended and waited for, then its parent ends as SIGTERM
    ends it; SIGKILL: the forked process gets SIGKILL too (Linux's parent-death signal).
    Either way the late file is never written."""
    import subprocess
    import time

    code = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "sys.path.insert(0, sys.argv[2])\n"
        "from test_drawer import _sleep_then_write\n"
        "from vddo.viz.drawer import Forked\n"
        "f = Forked(_sleep_then_write, Path(sys.argv[1]), 3.0)\n"
        "print(f.pid, flush=True)\n"
        "f.result()\n"
    )
    late = tmp_path / "late.txt"
    here = os.path.dirname(__file__)
    p = subprocess.Popen([sys.executable, "-c", code, str(late), here], stdout=subprocess.PIPE)
    try:
        child = int(p.stdout.readline())
        assert _ps_children(p.pid) == [child]
        p.send_signal(sig)
        assert p.wait(timeout=20) == -sig
        if sig == signal.SIGTERM:  # ended and waited for before its parent went
            assert not os.path.exists(f"/proc/{child}")
        t0 = time.monotonic()
        while not _gone(child) and time.monotonic() - t0 < 10:
            time.sleep(0.01)
        assert _gone(child), "the forked process outlived its parent"
        time.sleep(3.5)  # past the time it would have written
        assert not late.exists()
    finally:
        if p.poll() is None:
            p.kill()


@pytest.mark.parametrize("chosen", [None, "2"])
def test_the_drawing_process_runs_openblas_on_one_thread_unless_the_user_chose(chosen):
    """Forked before NumPy's import, it imports NumPy with OpenBLAS on one thread: its own
    threads (main thread only, after the preload) unless OPENBLAS_NUM_THREADS says otherwise."""
    import subprocess

    code = (
        "from vddo.viz.drawer import Drawer\n"
        "with Drawer() as d:\n"
        "    d.submit('os:listdir', '/proc/self/task')\n"
        "    print(len(d.result()))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if chosen is not None:
        env["OPENBLAS_NUM_THREADS"] = chosen
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) == (1 if chosen is None else int(chosen))
