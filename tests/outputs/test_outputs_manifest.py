"""Issue 20: vddo replaces only what it wrote (the manifest), signals and full disks leave
nothing behind, a closed stdout ends quietly, ``vddo view`` checks its npz before writing."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vddo.cli.commands import main
from vddo.cli.common import write_files
from vddo.outputs import MARKER, RunDir, foreign_files, read_manifest

from conftest import GOOD, one_error_line, snapshot

QUICK = ["--quiet", "--t-final", "0.1", "--no-record", "--no-figures"]


@pytest.fixture
def here(tmp_path, monkeypatch):
    (tmp_path / "my.toml").write_text(GOOD)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_manifest_lists_every_file_with_size_and_hash(here):
    assert main(["run", "my.toml", "--out", "run", "--quiet", "--t-final", "0.2"]) == 0
    man = read_manifest(here / "run")
    assert man["kind"] == "run"
    names = sorted(p.name for p in (here / "run").iterdir() if p.name != MARKER)
    assert sorted(man["files"]) == names
    assert {"trajectory.npz", "summary.json", "recording.html"} <= set(names)
    for name, e in man["files"].items():
        assert e["size"] == (here / "run" / name).stat().st_size and len(e["sha256"]) == 64
    assert foreign_files(here / "run") == []


def test_a_users_file_beside_the_outputs_is_never_replaced(here, capsys):
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 0
    (here / "run" / "draft.tex").write_text("\\section{my results}\n")
    (here / "run" / "notes").mkdir()
    (here / "run" / "notes" / "a.txt").write_text("mine\n")
    before = snapshot(here / "run")
    capsys.readouterr()
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 2
    err = one_error_line(capsys)
    assert "draft.tex" in err and "notes/a.txt" in err and "--out" in err
    assert snapshot(here / "run") == before
    # the way out the message names: move them away, and the folder is vddo's again
    (here / "run" / "draft.tex").unlink()
    (here / "run" / "notes" / "a.txt").unlink()
    (here / "run" / "notes").rmdir()
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 0


def test_an_output_changed_since_is_never_replaced(here, capsys):
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 0
    s = here / "run" / "summary.json"
    s.write_text(s.read_text().replace('"verdict"', '"my_verdict"'))
    before = snapshot(here / "run")
    capsys.readouterr()
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 2
    assert "summary.json (changed)" in one_error_line(capsys)
    assert snapshot(here / "run") == before


def test_an_unchanged_run_folder_is_replaced_without_leftovers(here):
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 0
    first = read_manifest(here / "run")["files"]["trajectory.npz"]
    assert main(["run", "my.toml", "--out", "run", "--quiet", "--t-final", "0.2"]) == 0
    assert read_manifest(here / "run")["files"]["trajectory.npz"] != first
    assert [p.name for p in here.iterdir() if p.name.startswith(".")] == []


def test_a_marker_without_manifest_or_of_another_kind_is_refused(here, capsys):
    old = here / "old"
    old.mkdir()
    (old / MARKER).write_text("a run folder written by vddo; vddo may replace it\n")
    (old / "results.csv").write_text("id,verdict\n0,converged\n")
    assert main(["run", "my.toml", "--out", "old", *QUICK]) == 2
    assert "no manifest" in one_error_line(capsys)
    assert (old / "results.csv").read_text().count("\n") == 2
    with RunDir(here / "sw", kind="sweep") as rd:
        (rd.tmp / "results.csv").write_text("id,verdict\n0,converged\n")
        rd.commit()
    assert main(["run", "my.toml", "--out", "sw", *QUICK]) == 2
    assert "sweep" in one_error_line(capsys) and (here / "sw" / "results.csv").is_file()


def test_view_adds_to_its_manifest_and_refuses_foreign_folders(here, capsys):
    assert (
        main(["run", "my.toml", "--out", "run", "--quiet", "--t-final", "0.2", "--no-figures"]) == 0
    )
    assert main(["view", "run/trajectory.npz", "--no-record"]) == 0  # into the run's folder
    assert "time_series.png" in read_manifest(here / "run")["files"]
    assert main(["run", "my.toml", "--out", "run", *QUICK]) == 0  # still only vddo's files
    (here / "figs").mkdir()
    (here / "figs" / "mine.png").write_bytes(b"\x89PNG user")
    capsys.readouterr()
    assert main(["view", "run/trajectory.npz", "--no-record", "--out", "figs"]) == 2
    assert "mine.png" in one_error_line(capsys)
    assert sorted(p.name for p in (here / "figs").iterdir()) == ["mine.png"]


def test_a_failed_files_folder_write_takes_back_what_it_added(here):
    def make(folder):
        (folder / "a.png").write_bytes(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_files(here / "new" / "figs", "--figures", make)
    assert not (here / "new").exists()  # the folders it made are gone too


def _size_limited(limit: int):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return pre


def test_a_write_that_fails_leaves_nothing_not_even_parent_folders(here):
    """The kernel refuses any write past 64 kB (RLIMIT_FSIZE): the trajectory cannot be written.
    Nothing is left, including the folders a/ and a/b/ vddo made and the --summary file (staged,
    renamed only once the run folder is in place), and the message names --out."""
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "vddo.cli",
            "run",
            "my.toml",
            "--out",
            "a/b/run",
            "--quiet",
            "--summary",
            "s.json",
        ],
        cwd=here,
        capture_output=True,
        text=True,
        preexec_fn=_size_limited(64_000),
        timeout=120,
    )
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("vddo: error:") and p.stderr.count("\n") == 1, p.stderr
    assert "a/b/run" in p.stderr and "Traceback" not in p.stderr
    assert sorted(x.name for x in here.iterdir()) == ["my.toml"]


def _staging(folder: Path) -> list[Path]:
    return list(folder.glob(".run.*.staging"))


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_while_the_folder_is_written_leaves_nothing(here, sig, code):
    """The signal arrives while the staging folder is being filled (seen on disk)."""
    p = subprocess.Popen(
        [sys.executable, "-m", "vddo.cli", "run", "my.toml", "--out", "run", "--quiet"],
        cwd=here,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    t0 = time.perf_counter()
    while not _staging(here) and p.poll() is None and time.perf_counter() - t0 < 60:
        time.sleep(0.005)
    assert _staging(here), "the run ended before its folder was staged"
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert b"Traceback" not in err and signal.Signals(sig).name.encode() in err
    assert sorted(x.name for x in here.iterdir()) == ["my.toml"]


def test_a_closed_stdout_ends_quietly(here):
    p = subprocess.Popen(
        [sys.executable, "-m", "vddo.cli", "run", "my.toml", "--out", "run", *QUICK],
        cwd=here,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    p.stdout.close()  # as `| head -0` does: the reader is gone before vddo prints
    err = p.stderr.read()
    assert p.wait(timeout=60) == 0, err
    assert err == b"", err


def _npz(path: Path, **arrays):
    np.savez(path, **arrays)
    return path


def test_view_checks_the_npz_before_writing_anything(here, capsys):
    assert (
        main(["run", "my.toml", "--out", "run", "--quiet", "--t-final", "0.2", "--no-figures"]) == 0
    )
    good = np.load(here / "run" / "trajectory.npz")
    meta = str(good["meta"])
    full = (here / "run" / "trajectory.npz").read_bytes()
    cases = {
        "empty.npz": b"",
        "truncated.npz": full[: len(full) // 2],
        "text.npz": b"version https://git-lfs.github.com/spec/v1\n",
    }
    for name, data in cases.items():
        (here / name).write_bytes(data)
    _npz(here / "nometa.npz", t=good["t"], q=good["q"], v=good["v"], tau=good["tau"])
    _npz(
        here / "wide.npz",
        t=good["t"],
        q=np.hstack([good["q"], good["q"]]),
        v=np.hstack([good["v"], good["v"]]),
        tau=good["tau"],
        meta=meta,
    )
    _npz(here / "short.npz", t=good["t"][:3], q=good["q"], v=good["v"], tau=good["tau"], meta=meta)
    _npz(here / "badmeta.npz", t=good["t"], q=good["q"], v=good["v"], tau=good["tau"], meta="[1]")
    m = json.loads(meta)
    m["dt"] = "fast"
    _npz(
        here / "baddt.npz",
        t=good["t"],
        q=good["q"],
        v=good["v"],
        tau=good["tau"],
        meta=json.dumps(m),
    )
    names = [*cases, "nometa.npz", "wide.npz", "short.npz", "badmeta.npz", "baddt.npz"]
    for name in names:
        capsys.readouterr()
        assert main(["view", name, "--out", f"out_{name}"]) == 2, name
        err = one_error_line(capsys)
        assert name in err, err
        assert not (here / f"out_{name}").exists(), name
    assert not list(here.glob("*.png"))
    os.sync()
