"""Issue 11: nothing of the user's is touched, every run carries its verdict, every JSON is strict,
bad input is one line with nothing written, the viewer listens on 127.0.0.1 only."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.model import urdf_dir

GOOD = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()


def _refuse(name):
    raise ValueError(f"non-standard JSON constant {name}")


def strict_load(path) -> dict:
    return json.loads(Path(path).read_text(), parse_constant=_refuse)


def _snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes and mode (to prove nothing changed)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mode)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def user_folder(tmp_path, monkeypatch):
    """A working folder holding a user's scenario, notes and a folder of their own."""
    (tmp_path / "my.toml").write_text(GOOD)
    (tmp_path / "notes.txt").write_text("my notes\n")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "data.csv").write_text("1,2,3\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("vddo: error:") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "out", [".", "..", "mine", "mine/", "notes.txt", "{tmp}", "{tmp}/mine", "{tmp}/.."]
)
def test_out_never_replaces_user_files(user_folder, capsys, out):
    before = _snapshot(user_folder)
    rc = main(
        ["run", "my.toml", "--out", out.format(tmp=user_folder), "--quiet", "--t-final", "0.1"]
    )
    assert rc == 2
    err = _one_error_line(capsys)
    assert "--out" in err
    assert _snapshot(user_folder) == before
    assert sorted(p.name for p in user_folder.iterdir()) == ["mine", "my.toml", "notes.txt"]


@pytest.mark.parametrize("name", ["..", ".", "../../x", "a/b", "", "x" * 101, "sp ace"])
def test_scenario_names_stay_inside_results(user_folder, capsys, name):
    (user_folder / "bad.toml").write_text(
        GOOD.replace('name = "planar3_joint_spiric"', f"name = {name!r}")
    )
    before = _snapshot(user_folder.parent) if False else _snapshot(user_folder)
    rc = main(["run", "bad.toml", "--quiet", "--t-final", "0.1"])
    assert rc == 2 and "[name]" in _one_error_line(capsys)
    assert _snapshot(user_folder) == before and not (user_folder / "results").exists()


def test_a_vddo_run_folder_is_replaced_an_empty_one_is_used(user_folder, capsys):
    args = ["run", "my.toml", "--quiet", "--t-final", "0.1", "--no-record", "--no-figures"]
    assert main(args) == 0  # default results/<name>/
    run = user_folder / "results" / "planar3_joint_spiric"
    assert (run / ".vddo-run").is_file() and (run / "summary.json").is_file()
    assert main(args) == 0 and (run / "trajectory.npz").is_file()  # only vddo's files: replaced
    (run / "stale.txt").write_text("from an earlier run")  # a file vddo did not write
    assert main(args) == 2 and (run / "stale.txt").read_text() == "from an earlier run"
    (run / "stale.txt").unlink()
    (user_folder / "empty").mkdir()
    assert (
        main([*args, "--out", "empty"]) == 0 and (user_folder / "empty" / "summary.json").is_file()
    )
    leftovers = [p.name for p in user_folder.rglob(".*") if p.name != ".vddo-run"]
    assert leftovers == [], leftovers  # no staging folder or temporary file is left behind


def test_folders_follow_the_umask(user_folder):
    old = os.umask(0o027)
    try:
        assert (
            main(
                [
                    "run",
                    "my.toml",
                    "--quiet",
                    "--t-final",
                    "0.1",
                    "--no-record",
                    "--out",
                    "deep/er/run",
                ]
            )
            == 0
        )
    finally:
        os.umask(old)
    for p in ("deep", "deep/er", "deep/er/run"):
        assert (user_folder / p).stat().st_mode & 0o777 == 0o750, p
    for f in (user_folder / "deep/er/run").iterdir():
        assert f.stat().st_mode & 0o777 == 0o640, f


def test_summary_and_json_files_never_overwrite_user_files(user_folder, capsys):
    before = _snapshot(user_folder)
    rc = main(["run", "my.toml", "--quiet", "--t-final", "0.1", "--summary", "notes.txt"])
    assert rc == 2 and "--summary" in _one_error_line(capsys)
    rc = main(["reproduce", "zda-letter", "--json", "notes.txt"])
    assert rc == 2 and "--json" in _one_error_line(capsys)
    rc = main(["reproduce", "zda-letter", "--figures", "mine"])
    assert rc == 2 and "--figures" in _one_error_line(capsys)
    assert _snapshot(user_folder) == before and not (user_folder / "results").exists()
    # a summary vddo wrote may be replaced
    args = ["run", "my.toml", "--quiet", "--t-final", "0.1", "--no-record", "--no-figures"]
    assert main([*args, "--summary", "s.json"]) == 0
    assert main([*args, "--summary", "s.json"]) == 0
    assert strict_load("s.json")["generator"] == "vddo"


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
        assert needle in _one_error_line(capsys)
        assert time.perf_counter() - t0 < 5.0  # refused up front, not after a 12 s run
    assert not (user_folder / "results").exists()


def _variant(tmp_path, old, new, name="v.toml"):
    assert old in GOOD, old
    f = tmp_path / name
    f.write_text(GOOD.replace(old, new))
    return f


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
    f = _variant(user_folder, old, new)
    before = _snapshot(user_folder)
    rc = main(["run", str(f), "--quiet"])
    assert rc == 2
    assert needle in _one_error_line(capsys)
    assert _snapshot(user_folder) == before and not (user_folder / "results").exists()


def test_K_x_as_a_matrix(tmp_path):
    f = _variant(tmp_path, "K_x = 16.0", "K_x = [[16.0, 1.0], [1.0, 16.0]]")
    sc = scenario.load(f)
    assert np.array_equal(sc.controller.constraint.K_x, [[16.0, 1.0], [1.0, 16.0]])


def test_an_ambiguous_frame_name_means_the_body_frame(tmp_path):
    urdf = (urdf_dir() / "planar_3dof.urdf").read_text()
    # a joint and a link both named "link3" make two frames with one name
    urdf = urdf.replace('<joint name="joint3"', '<joint name="link3"')
    f = tmp_path / "dup.urdf"
    f.write_text(urdf)
    sc = tmp_path / "s.toml"
    sc.write_text(
        GOOD.replace('name = "planar_3dof"', f'urdf = "{f}"')
        .replace('joint = "joint3"', 'joint = "link3"')
        .replace(
            '[[constraint]]\ntype = "joint"\njoint = "joint2"',
            '[[constraint]]\ntype = "position"\nframe = "link3"\naxis = "x"',
        )
    )
    loaded = scenario.load(sc)
    robot = loaded.robot
    fid = robot.frame_id("link3")
    assert robot.model.frames[fid].type == pin.FrameType.BODY
    assert {t for _, t in robot.frame_choices("link3")} >= {"JOINT", "BODY"}
    pos = [t for t in loaded.cmap.terms if hasattr(t, "fid")]
    assert pos and pos[0].fid == fid


# ------------------------------------------------------------------ verdicts and exit codes
def test_diverged_run_is_exit_3_with_its_folder(user_folder, capsys):
    f = _variant(user_folder, "t_final = 12.0", "t_final = 12.0\nsaturate = false")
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


INCOMPUTABLE = """
name = "inc"
[robot]
name = "vertical_1dof"
[[joint_orbit]]
joint = "joint1"
orbit = { type = "spiric", alpha_theta = 1.0, alpha_omega = 0.2 }
law = { type = "vddo", K_omega = 200.0, gain = "constant" }
[simulation]
dt = 0.002
t_final = 3.0
q0 = [0.0]
incomputable = "hold"
"""


def test_incomputable_everywhere_is_its_verdict_with_nulls(user_folder):
    """VDDO at rest at the bottom: a = ξ_ω = 0 while ξ ≠ 0 at every tick (the held torque is
    zero and the pendulum stays): verdict "incomputable", NaN-marked logs, null metrics."""
    (user_folder / "inc.toml").write_text(INCOMPUTABLE)
    assert main(["run", "inc.toml", "--quiet", "--out", "inc", "--no-record"]) == 0
    s = strict_load(user_folder / "inc" / "summary.json")
    assert s["verdict"] == "incomputable" and s["incomputable_ticks"] == 1500
    assert s["orbit_rmse"] is None and s["orbit_distance_rms"] is None
    assert s["constraint_error_final"] is None  # per-joint: no constraint


def test_incomputable_ticks_are_nan_in_the_logs():
    kick = "\n[[simulation.external]]\nt_start = 0.02\nt_end = 0.04\ntau = [0.5]\n"
    sc = scenario.loads(INCOMPUTABLE.replace("t_final = 3.0", "t_final = 0.2") + kick)
    tr = sc.run()  # at rest (incomputable) until the kick at 20 ms sets it moving
    xi = tr.logs["xi"][:, 0]
    assert tr.incomputable_ticks >= 10 and np.isnan(xi[: tr.incomputable_ticks]).all()
    assert np.isnan(xi).sum() == tr.incomputable_ticks and np.isfinite(xi[-1])


def test_logs_are_taken_at_the_measured_state_under_prediction():
    """With predict = true the law runs at the predicted mid-interval state; x, ẋ, H, H̃ are
    logged at the measured one: x(q_k) recomputed from the stored q matches to round-off."""
    from vddo.task.state import TaskState

    sc = scenario.load("ur5_line_energy")
    assert sc.controller.predict_dt > 0
    tr = sc.run(t_final=0.2)
    ts = TaskState(sc.cmap)
    law = sc.controller.nullspace
    for k in (5, 77, 150):
        ts.update(tr.q[k], tr.v[k])
        assert np.allclose(tr.logs["x"][k], ts.x, rtol=0, atol=1e-13)
        assert np.allclose(tr.logs["x_dot"][k], ts.xd, rtol=0, atol=1e-12)
        H = law.energy(ts)[0]
        assert abs(tr.logs["H"][k] - H) < 1e-12 * max(1.0, abs(H))
    # and the law itself did use the prediction: it differs from the measured state (the
    # controller alone, holding tick 9's torque as the loop did)
    sc.controller.reset()
    sc.controller._tau_prev = tr.tau[9]
    sc.controller.compute(0.0, tr.q[10], tr.v[10])
    assert not np.allclose(sc.controller.ts.x, tr.logs["x"][10], rtol=0, atol=1e-12)


def test_every_json_is_strict(tmp_path):
    for argv, name in [
        (["reproduce", "zda-letter", "--json", str(tmp_path / "z.json")], "z.json"),
        (
            [
                "run",
                "planar3_joint_spiric",
                "--t-final",
                "0.2",
                "--quiet",
                "--no-record",
                "--out",
                str(tmp_path / "r"),
            ],
            "r/summary.json",
        ),
    ]:
        assert main(argv) == 0
        d = strict_load(tmp_path / name)
        assert d["generator"] == "vddo"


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


# ------------------------------------------------------------------ viewer
def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) with a LISTEN socket on ``port``."""
    found = []
    for f in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(f).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:
                found.append(addr)
    return found


def test_meshcat_server_listens_on_loopback_only():
    from urllib.parse import urlparse

    from vddo.viz.meshcat_viz import start_server

    proc, zmq_url, web_url = start_server()
    try:
        for url in (zmq_url, web_url):
            port = urlparse(url).port
            addrs = _listening(port)
            assert addrs, (url, addrs)
            assert all(a in ("0100007F", "00000000000000000000000001000000") for a in addrs), addrs
    finally:
        proc.kill()
        proc.wait()


def test_live_streams_while_the_run_goes_on(tmp_path, monkeypatch, capsys):
    """--live: frames go out during the simulation, paced at --speed (here 4× real time at
    20 fps: 2 s of run is ≥ 0.5 s of wall time and 11 frames)."""
    from vddo.viz import meshcat_viz

    seen = []
    real = meshcat_viz.LiveViewer.observe

    def spy(self, t, q):
        seen.append((t, time.perf_counter()))
        return real(self, t, q)

    monkeypatch.setattr(meshcat_viz.LiveViewer, "observe", spy)
    monkeypatch.chdir(tmp_path)
    rc = main(
        [
            "run",
            "planar3_joint_spiric",
            "--t-final",
            "2",
            "--live",
            "--fps",
            "20",
            "--speed",
            "4",
            "--quiet",
            "--no-record",
            "--no-figures",
        ]
    )
    assert rc == 0
    assert "streamed 11 frames" in capsys.readouterr().out
    ts = np.array(seen)
    assert len(ts) == 11 and ts[-1, 0] == pytest.approx(2.0)
    # paced: wall time between first and last frame ≈ 2 s / 4
    assert 0.45 < ts[-1, 1] - ts[0, 1] < 1.5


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


@pytest.mark.parametrize("name", [None, "vertical1_human_interaction"])
def test_default_and_interaction_example_earn_converged(name):
    """The other shipped examples are run in full, with the same assertion, in
    test_phase_multibody.py and test_controllers.py."""
    sc = scenario.load(name)
    s = sc.summarize(sc.run())
    assert s["verdict"] == "converged", s["reasons"]
    assert s["max_effort_ratio"] <= 1.0


@pytest.mark.core
def test_readme_shows_the_literal_output_of_vddo_run(tmp_path, monkeypatch, capsys):
    import re

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = readme.split("and prints the run's verdict:\n\n```\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--no-record", "--no-figures"]) == 0
    out = capsys.readouterr().out

    def mask(s):  # the wall time is the machine's
        return re.sub(r"simulated in [0-9.]+ s", "simulated in … s", s).strip()

    assert mask(out) == mask(block)


def test_orbit_distance_equals_the_distance_to_every_segment():
    from vddo.phase.orbits import Ellipse, SpiricSection, SuperEllipse
    from vddo.sim.metrics import distance_to_curve

    rng = np.random.default_rng(5)
    for o in (SpiricSection(), Ellipse(1.0, 0.5), SuperEllipse(4.0)):
        curves = o.curve_bar(2000)
        pts = np.vstack(curves)[rng.integers(0, sum(map(len, curves)), 400)]
        P = pts + rng.normal(0, 0.05, pts.shape)  # near the curve, where it is measured
        ref = np.full(len(P), np.inf)
        for c in curves:
            a, ab = c[:-1], c[1:] - c[:-1]
            for i, p in enumerate(P):
                s = np.clip(((p - a) * ab).sum(1) / (ab**2).sum(1), 0, 1)
                ref[i] = min(ref[i], np.sqrt((((a + s[:, None] * ab) - p) ** 2).sum(1)).min())
        np.testing.assert_allclose(distance_to_curve(P, curves), ref, rtol=0, atol=1e-12)
