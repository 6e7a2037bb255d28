"""The vddo command end to end: malformed scenarios and command lines refused in one line, a
run's outputs, every example shortened, `vddo list` and the help."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from vddo import scenario
from vddo.cli.commands import main
from vddo.outputs import dumps

from conftest import GOOD, strict_json, strict_load

BAD = {
    "unknown_top_key": (GOOD + "\nbogus = 1\n", "bogus"),
    "bad_toml": (GOOD + "\n[[[\n", "not valid TOML"),
    "unknown_robot": (GOOD.replace('name = "planar_3dof"', 'name = "nope_bot"'), "nope_bot"),
    "unknown_joint": (GOOD.replace('joint = "joint2"', 'joint = "elbow"'), "elbow"),
    "negative_dt": (GOOD.replace("dt = 0.001", "dt = -0.001"), "dt"),
    "wrong_q0_size": (GOOD.replace("q0 = [0.0, 0.2, -0.15]", "q0 = [0.0, 0.2]"), "q0"),
    "q0_not_numbers": (GOOD.replace("q0 = [0.0, 0.2, -0.15]", 'q0 = ["a", 0, 0]'), "q0"),
    "unknown_orbit": (GOOD.replace('type = "spiric"', 'type = "heart"'), "heart"),
    "unknown_law": (GOOD.replace('type = "zda"', 'type = "pid"'), "pid"),
    "negative_gain": (GOOD.replace("K_omega = 100.0", "K_omega = -1.0"), "K_omega"),
    "not_pd_K_x": (GOOD.replace("K_x = 16.0", "K_x = [1.0, -2.0]"), "positive definite"),
    "unknown_law_key": (GOOD.replace("w_F = 0.01", "w_F = 0.01\nfoo = 2"), "foo"),
    "missing_t_final": (GOOD.replace("t_final = 12.0", ""), "t_final"),
    "unsafe_formula": (
        GOOD.replace(
            'type = "spiric"\nC1 = 1.21\nC2 = 1.0\nC3 = 1.0',
            'type = "formula"\nformula = "__import__(\'os\')"',
        ),
        "formula",
    ),
}


@pytest.mark.parametrize("kind", list(BAD))
def test_malformed_scenarios_one_line_error(tmp_path, kind, capsys):
    text, needle = BAD[kind]
    f = tmp_path / f"{kind}.toml"
    f.write_text(text)
    out = tmp_path / "out"
    rc = main(["run", str(f), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("vddo: error:") and err.count("\n") == 1, err
    assert needle in err
    assert str(f) in err or kind in ("unknown_robot",)
    assert not out.exists() and not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_run_writes_outputs_and_view(tmp_path, capsys):
    out = tmp_path / "res"
    s = tmp_path / "s.json"
    rc = main(
        [
            "run",
            "planar3_joint_spiric",
            "--t-final",
            "2.5",
            "--out",
            str(out),
            "--summary",
            str(s),
            "--quiet",
        ]
    )
    assert rc == 0
    summ = json.loads(s.read_text())
    assert set(summ) >= {
        "orbit_rmse",
        "constraint_error_final",
        "incomputable_ticks",
        "sim_seconds",
        "wall_seconds",
    }
    assert summ["verdict"] == "not_converged" and summ["converged"] is False  # 2.5 s is short
    assert any("constraint error" in r for r in summ["reasons"]), summ["reasons"]
    strict_load(out / "summary.json")
    for k in ("orbit_rmse", "orbit_distance_rms", "constraint_error_final", "max_effort_ratio"):
        assert np.isfinite(summ[k]), k
    for name in (
        "trajectory.npz",
        "summary.json",
        "phase_portrait.png",
        "time_series.png",
        "recording.html",
    ):
        assert (out / name).is_file(), name
    from PIL import Image

    for png in ("phase_portrait.png", "time_series.png"):
        im = np.asarray(Image.open(out / png).convert("L"), float)
        assert im.std() > 10 and (im < 128).mean() > 0.005  # not blank: lines drawn
    html = (out / "recording.html").read_text()
    assert "<html" in html.lower() and len(html) < 5_000_000
    rc = main(["view", str(out / "trajectory.npz"), "--out", str(tmp_path / "v"), "--no-record"])
    assert rc == 0 and (tmp_path / "v" / "time_series.png").is_file()


@pytest.mark.parametrize("name", scenario.example_names())
def test_every_example_runs_shortened(name):
    sc = scenario.load(name)
    tr = sc.run(t_final=0.5)
    assert np.all(np.isfinite(tr.q)) and np.all(np.isfinite(tr.tau))
    s = sc.summarize(tr)
    assert s["verdict"] in ("converged", "not_converged")
    strict_json(dumps(s))  # strict JSON


def test_cli_list_and_help(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "planar_3dof" in out and "panda_line_circle" in out
    r = subprocess.run(
        [sys.executable, "-m", "vddo.cli", "run", "nope"],
        capture_output=True,
        text=True,
        env={**os.environ},
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and "nope" in r.stderr


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["view", "{tmp}/missing.npz"], "cannot read trajectory"),
        (["view", "{tmp}/garbage.npz"], "cannot read trajectory"),
        (["bench", "--json", "{tmp}/no/such/dir/b.json"], "does not exist"),
        (["reproduce", "zda-letter", "--json", "{tmp}/no/such/dir/z.json"], "does not exist"),
        (["run", "planar3_joint_spiric", "--t-final", "-1", "--out", "{tmp}/o"], "--t-final"),
    ],
)
def test_bad_command_lines_one_line_error(tmp_path, capsys, argv, needle):
    (tmp_path / "garbage.npz").write_text("not a trajectory")
    rc = main([a.format(tmp=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("vddo: error:") and err.count("\n") == 1, err
    assert needle in err
    assert not (tmp_path / "o").exists()
