"""Nothing of the user's is touched (issue 11): --out and scenario names stay inside results/, a
folder is replaced only when it is a vddo run's, folders follow the umask, --summary/--json
never overwrite, every JSON written is strict."""

import os

import pytest

from vddo.cli.commands import main

from conftest import GOOD, one_error_line, snapshot, strict_load


@pytest.mark.parametrize(
    "out", [".", "..", "mine", "mine/", "notes.txt", "{tmp}", "{tmp}/mine", "{tmp}/.."]
)
def test_out_never_replaces_user_files(user_folder, capsys, out):
    before = snapshot(user_folder)
    rc = main(
        ["run", "my.toml", "--out", out.format(tmp=user_folder), "--quiet", "--t-final", "0.1"]
    )
    assert rc == 2
    err = one_error_line(capsys)
    assert "--out" in err
    assert snapshot(user_folder) == before
    assert sorted(p.name for p in user_folder.iterdir()) == ["mine", "my.toml", "notes.txt"]


@pytest.mark.parametrize("name", ["..", ".", "../../x", "a/b", "", "x" * 101, "sp ace"])
def test_scenario_names_stay_inside_results(user_folder, capsys, name):
    (user_folder / "bad.toml").write_text(
        GOOD.replace('name = "planar3_joint_spiric"', f"name = {name!r}")
    )
    before = snapshot(user_folder)
    rc = main(["run", "bad.toml", "--quiet", "--t-final", "0.1"])
    assert rc == 2 and "[name]" in one_error_line(capsys)
    assert snapshot(user_folder) == before and not (user_folder / "results").exists()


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
    before = snapshot(user_folder)
    rc = main(["run", "my.toml", "--quiet", "--t-final", "0.1", "--summary", "notes.txt"])
    assert rc == 2 and "--summary" in one_error_line(capsys)
    rc = main(["reproduce", "zda-letter", "--json", "notes.txt"])
    assert rc == 2 and "--json" in one_error_line(capsys)
    rc = main(["reproduce", "zda-letter", "--figures", "mine"])
    assert rc == 2 and "--figures" in one_error_line(capsys)
    assert snapshot(user_folder) == before and not (user_folder / "results").exists()
    # a summary vddo wrote may be replaced
    args = ["run", "my.toml", "--quiet", "--t-final", "0.1", "--no-record", "--no-figures"]
    assert main([*args, "--summary", "s.json"]) == 0
    assert main([*args, "--summary", "s.json"]) == 0
    assert strict_load("s.json")["generator"] == "vddo"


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
