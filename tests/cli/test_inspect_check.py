"""`vddo inspect`, `vddo check` and the gains in a run's summary."""

import json

import pytest

from vddo import scenario
from vddo.cli import main
from vddo.control.gains import OMEGA_X_DT


def test_summary_reports_the_gains(tmp_path):
    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                "ur10_joint_circle",
                "--t-final",
                "0.2",
                "--quiet",
                "--no-record",
                "--no-figures",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert s["gains"]["mode"] == "auto" and s["gains"]["omega_x"] == pytest.approx(
        OMEGA_X_DT / 0.001
    )


def test_inspect_lists_joints_frames_and_gains(capsys):
    assert main(["inspect", "kinova"]) == 0
    out = capsys.readouterr().out
    assert "nq = 9, nv = 6" in out and "RUBZ" in out and "(cos, sin)" in out
    assert "likely end effectors first: j2s6s200_link_finger_tip_2" in out
    assert main(["inspect", "--scenario", "ur10_joint_circle"]) == 0
    out = capsys.readouterr().out
    assert f"automatic gains: ω_x = {OMEGA_X_DT / 0.001:g} rad/s" in out and "Λ_x diagonal" in out
    assert main(["inspect", "talos"]) == 2 and "fixed_base" in capsys.readouterr().err
    assert main(["inspect", "talos", "--fixed-base"]) == 0 and "nv = 32" in capsys.readouterr().out


def test_check_reports_or_blocks(tmp_path, capsys):
    assert main(["check", "ur10_joint_circle"]) == 0
    out = capsys.readouterr().out
    assert "ok: nothing blocks a run" in out and "along the orbit's range" in out
    # an orbit wider than the joint can go: the projection cannot reach it
    text = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
    f = tmp_path / "slow.toml"
    f.write_text(text.replace("dt = 0.001", "dt = 0.003"))
    assert main(["check", str(f)]) == 0
    assert "sampled constraint loop is unstable" in capsys.readouterr().err
    # a start the projection cannot reach (a joint offset outside what the robot's map allows:
    # two rows on one joint with different targets) blocks, exit 2 with one line
    h = tmp_path / "clash.toml"
    h.write_text(text.replace('joint = "joint3"\ntarget = 0.0', 'joint = "joint2"\ntarget = 0.5'))
    rc = main(["check", str(h)])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("vddo: error:") and err.count("\n") == 1, err
