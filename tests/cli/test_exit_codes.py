"""What `vddo` answers a refused, diverged, unconverged or interrupted run with: one
line, its exit code (2, 3, 4, 130) and nothing written; the README's literal output."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vddo.cli.commands import main
from vddo.model import urdf_dir

from conftest import GOOD, one_error_line, snapshot, strict_load, variant


def test_options_are_checked_before_the_run(user_folder, capsys):
    for argv, needle in [
        (["--fps", "0", "--live"], "--fps"),
        (["--speed", "-1", "--live"], "--speed"),
        (["--t-final", "0"], "--t-final"),
        (["--t-final", "nan"], "--t-final"),
        (["--summary", "no/such/dir/s.json"], "does not exist"),
        (["--t-final", "0.0001"], "shorter than one control period"),
    ]:
        t0 = time.perf_counter()
        assert main(["run", "my.toml", "--quiet", *argv]) == 2
        assert needle in one_error_line(capsys)
        assert time.perf_counter() - t0 < 5.0  # refused up front, not after a 12 s run
    assert not (user_folder / "results").exists()


BAD_INPUTS = {
    "dt_above_t_final": ("dt = 0.001", "dt = 20.0", "shorter than one control period"),
    "dt_tiny": ("dt = 0.001", "dt = 1e-9", "GiB"),
    "formula_overflow": (
        'type = "spiric"\nC1 = 1.21\nC2 = 1.0\nC3 = 1.0',
        'type = "formula"\nformula = "tb**2 + wb**2 - 9**9**9"',
        "evaluates to inf",
    ),
    "spiric_no_curve": ("C1 = 1.21", "C1 = -5.0", "no solution"),
    "open_parabola": (
        'type = "spiric"\nC1 = 1.21\nC2 = 1.0\nC3 = 1.0',
        'type = "formula"\nformula = "omega_bar - theta_bar**2"',
        "not bounded",
    ),
    "circle_off_origin": (
        'type = "spiric"\nC1 = 1.21\nC2 = 1.0\nC3 = 1.0',
        'type = "formula"\nformula = "(theta_bar - 3)**2 + omega_bar**2 - 1"\nextent = 5.0',
        "does not go around",
    ),
    "circle_never_at_rest": (
        'type = "spiric"\nC1 = 1.21\nC2 = 1.0\nC3 = 1.0',
        'type = "circle"\nomega_c = 20.0',
        "does not cross ω = 0",
    ),
    "K_x_not_square": ("K_x = 16.0", "K_x = [[16.0, 0.0], [0.0]]", "square matrix"),
}


@pytest.mark.parametrize("kind", list(BAD_INPUTS))
def test_bad_input_is_one_line_and_writes_nothing(user_folder, capsys, kind):
    old, new, needle = BAD_INPUTS[kind]
    f = variant(user_folder, old, new)
    before = snapshot(user_folder)
    rc = main(["run", str(f), "--quiet"])
    assert rc == 2
    assert needle in one_error_line(capsys)
    assert snapshot(user_folder) == before and not (user_folder / "results").exists()


# ------------------------------------------------------------------ verdicts and exit codes
def test_diverged_run_is_exit_3_with_its_folder(user_folder, capsys):
    f = variant(user_folder, "t_final = 12.0", "t_final = 12.0\nsaturate = false")
    f.write_text(f.read_text().replace("K_x = 16.0", "K_x = 1e7"))
    rc = main(["run", str(f), "--out", "div", "--no-record"])
    assert rc == 3
    cap = capsys.readouterr()
    assert "vddo: warning: diverged" in cap.err and "Traceback" not in cap.err
    s = strict_load(user_folder / "div" / "summary.json")
    assert s["verdict"] == "diverged" and s["converged"] is False
    assert s["divergence"]["t"] > 0 and len(s["divergence"]["q"]) == 3
    from vddo.sim.trajectory import Trajectory

    tr = Trajectory.load(user_folder / "div" / "trajectory.npz")
    assert np.isfinite(tr.q).all() and tr.t[-1] == pytest.approx(s["sim_seconds"])


def test_strict_makes_a_non_converged_run_exit_4(user_folder):
    args = ["run", "my.toml", "--quiet", "--t-final", "0.5", "--no-record", "--no-figures"]
    assert main(args) == 0
    assert main([*args, "--strict"]) == 4
    assert strict_load(user_folder / "results/planar3_joint_spiric/summary.json")["verdict"] == (
        "not_converged"
    )


# ------------------------------------------------------------------ interruption
def test_ctrl_c_is_exit_130_and_writes_nothing(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vddo.cli",
            "run",
            "panda_line_circle",
            "--t-final",
            "60",
            "--out",
            "run",
            "--quiet",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    # the first note is printed once the scenario is built (a loaded machine can take longer
    # than a fixed sleep just to import); the run then goes on for 60 s of simulated time
    first = p.stdout.readline()
    assert first.startswith(b"vddo: "), first
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert b"interrupted" in err and b"Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("when", ["loading", "running"])
def test_a_signal_a_library_dropped_still_stops_the_run(user_folder, monkeypatch, capsys, when):
    """A library that imports an optional module inside ``try/except ImportError`` drops the
    KeyboardInterrupt an extension's C initialisation turned into an ImportError: the handler
    ran, its exception is gone. The run still stops before anything is put in place (exit
    130, one line, the user's folder as it was): dropped while the command's modules load
    (the nested install_signals must not forget it) or while the run goes on."""
    import vddo.cli as cli
    from vddo import scenario
    from vddo.cli import signals

    def dropped():
        try:
            signals._on_signal(signal.SIGINT, None)
        except KeyboardInterrupt:
            pass  # as `except ImportError` does with the ImportError it became

    if when == "loading":
        monkeypatch.setattr(cli, "_early_drawer", lambda args: dropped())
    else:
        load = scenario.load
        monkeypatch.setattr(scenario, "load", lambda *a, **k: (dropped(), load(*a, **k))[1])
    before = snapshot(user_folder)
    argv = ["run", "my.toml", "--t-final", "0.3", "--quiet", "--no-figures", "--no-record"]
    assert cli.main([*argv, "--out", "run"]) == 130
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "interrupted" in err, err
    assert snapshot(user_folder) == before
    assert signals.received == []  # forgotten once the command is over


def test_view_works_from_any_folder(tmp_path, monkeypatch):
    """The trajectory carries its scenario: re-rendering needs neither the scenario file nor
    the folder the run was made in."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "s.toml").write_text(GOOD.replace('name = "planar_3dof"', 'urdf = "arm.urdf"'))
    (a / "arm.urdf").write_text((urdf_dir() / "planar_3dof.urdf").read_text())
    monkeypatch.chdir(a)
    assert (
        main(["run", "s.toml", "--t-final", "0.3", "--quiet", "--no-record", "--out", "run"]) == 0
    )
    (a / "s.toml").unlink()
    monkeypatch.chdir(b)
    rc = main(["view", str(a / "run" / "trajectory.npz"), "--no-record"])
    assert rc == 0 and (a / "run" / "time_series.png").is_file()


@pytest.mark.core
def test_readme_shows_the_literal_output_of_vddo_run(tmp_path, monkeypatch, capsys):
    import re

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = readme.split("and prints the run's verdict:\n\n```\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--no-record", "--no-figures"]) == 0
    out = capsys.readouterr().out

    def mask(s):  # the wall time is the machine's
        return re.sub(r"simulated in [0-9.]+ s", "simulated in … s", s).strip()

    assert mask(out) == mask(block)
