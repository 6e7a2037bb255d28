"""``vddo run`` forks its figures' drawing process before NumPy is imported (only where the run
draws figures), and a signal while both processes work still ends with one line, nothing
written and no drawing process left behind."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vddo.cli import _early_drawer

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork, /proc")


@pytest.mark.parametrize(
    "args, forks",
    [
        (["run"], True),
        (["--debug", "run", "planar3_joint_spiric", "--quiet"], True),
        (["run", "--no-figures"], False),
        (["run", "--help"], False),
        (["sweep", "x.toml", "--vary", "a=1,2"], False),
        ([], False),
    ],
)
def test_only_a_run_that_draws_forks_early(args, forks):
    d = _early_drawer(args)
    try:
        assert (d is not None) == forks
        if d is not None:
            d.submit("os:getpid")
            assert d.result() != os.getpid()
    finally:
        if d is not None:
            d.close()


def _children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (Linux: /proc/<pid>/task/*/children)."""
    out = []
    for f in Path(f"/proc/{pid}/task").glob("*/children"):
        out += [int(x) for x in f.read_text().split()]
    return out


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_figures_process_works_is_one_line(tmp_path, sig, code):
    out = tmp_path / "run"
    script = Path(sys.executable).with_name("vddo")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "vddo.cli"]
    p = subprocess.Popen(
        [*cmd, "run", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        t0 = time.monotonic()
        while not (kids := _children(p.pid)):  # the drawing process is up
            assert p.poll() is None, p.communicate()
            assert time.monotonic() - t0 < 60
            time.sleep(0.005)
        time.sleep(0.3)  # both at work: imports, the scenario
        assert p.poll() is None, "the run ended before the signal"
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == code, err
    assert len(err.splitlines()) == 1 and "nothing written" in err, err
    assert not out.exists()
    for k in kids:  # the drawing process went with it
        assert not Path(f"/proc/{k}").exists() or "Z" in Path(f"/proc/{k}/stat").read_text()


def test_a_module_imported_behind_is_there_after_and_its_failure_is_said_by_the_caller(
    tmp_path, monkeypatch
):
    """``import_behind``: the module imported on a thread; one that fails leaves nothing
    behind, and the caller's own import raises its error."""
    import importlib

    from vddo.cli.run import import_behind

    (tmp_path / "vddo_behind_ok.py").write_text("VALUE = 41 + 1\n")
    (tmp_path / "vddo_behind_bad.py").write_text("raise ValueError('broken module')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import_behind("vddo_behind_ok").join(10)
    assert sys.modules["vddo_behind_ok"].VALUE == 42
    import_behind("vddo_behind_bad").join(10)  # (the thread says nothing)
    assert "vddo_behind_bad" not in sys.modules
    with pytest.raises(ValueError, match="broken module"):
        importlib.import_module("vddo_behind_bad")
    for m in ("vddo_behind_ok", "vddo_behind_bad"):
        sys.modules.pop(m, None)


@pytest.mark.parametrize("chosen", [None, "20"])
def test_a_run_that_draws_lets_openblas_threads_sleep_unless_the_user_chose(monkeypatch, chosen):
    if chosen is None:
        monkeypatch.delenv("OPENBLAS_THREAD_TIMEOUT", raising=False)
    else:
        monkeypatch.setenv("OPENBLAS_THREAD_TIMEOUT", chosen)
    d = _early_drawer(["run", "--quiet"])
    try:
        assert os.environ["OPENBLAS_THREAD_TIMEOUT"] == (chosen or "4")
    finally:
        d.close()
