"""Issue 20, part 3: sweeps with provenance. A resume is refused when anything that decides a row
changed (the scenario text, --vary, --samples/--seed, --t-final, the vddo version, the letter's
trials), rows are whole lines (a torn last one is dropped and its point run again), a point
that raises anything is an error row, and a wrong --scheduler leaves nothing behind.

One LocalCluster (one worker process) serves every sweep here; runs are 0.1 s long."""

import csv
import json
import shutil
import socket
import time

import pyarrow.parquet as pq
import pytest

from vddo import scenario
from vddo.analysis import sweep as sw
from vddo.analysis import sweep_store as store
from vddo.cli import main
from vddo.exceptions import ConfigError, OutputError
from vddo.outputs import foreign_files, record

from conftest import one_error_line, snapshot

SCEN = scenario.load("planar3_joint_spiric")
BAD = "constraint_controller.K_x"


@pytest.fixture(scope="module")
def scheduler():
    from dask.distributed import LocalCluster

    cluster = LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
    )
    yield cluster.scheduler_address
    cluster.close()


def _argv(toml, out, scheduler, *extra, vary=("simulation.q0[0]=-0.1,0.1",), t_final="0.1"):
    argv = ["sweep", str(toml), "--t-final", t_final, "--out", str(out), "--quiet"]
    for v in vary:
        argv += ["--vary", v]
    return [*argv, "--scheduler", scheduler, *extra]


def _ids(path):
    with open(path, newline="") as f:
        return [int(r["id"]) for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def base(scheduler, tmp_path_factory):
    """A finished two-point sweep of a scenario file of its own (copied per test)."""
    root = tmp_path_factory.mktemp("base")
    toml = root / "s.toml"
    toml.write_text(SCEN.text)
    assert main(_argv(toml, root / "sweep", scheduler)) == 0
    return root


@pytest.fixture
def copy(base, tmp_path):
    shutil.copytree(base, tmp_path, dirs_exist_ok=True)
    return tmp_path / "s.toml", tmp_path / "sweep"


def test_sweep_json_records_what_decides_the_rows(copy):
    out = copy[1]
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["scenario_sha256"] == store._sha256(SCEN.text)
    assert meta["vary"] == [["simulation.q0[0]", [-0.1, 0.1]]] and meta["points"] == 2
    assert meta["t_final"] == 0.1 and meta["samples"] is None
    assert meta["vddo_version"] == store._vddo_version() != "unknown"
    assert meta["columns"][:2] == ["id", "simulation.q0[0]"]
    assert not foreign_files(out)  # every file in it recorded in the manifest


def test_resume_after_editing_the_scenario_is_one_error_line(copy, scheduler, capsys):
    toml, out = copy
    before = snapshot(out)
    capsys.readouterr()
    toml.write_text(SCEN.text.replace("K_omega = 100.0", "K_omega = 120.0"))
    assert main(_argv(toml, out, scheduler)) == 2
    line = one_error_line(capsys)
    assert "the scenario text changed since this sweep began" in line
    assert "give another --out" in line
    assert snapshot(out) == before  # rows and all untouched


@pytest.mark.parametrize(
    ("change", "why"),
    [
        (
            {"vary": ("simulation.q0[0]=-0.1,0.2",)},
            "--vary differs: it began with simulation.q0[0]",
        ),
        ({"vary": ("law.K_omega=50,100",)}, "--vary differs"),
        ({"t_final": "0.2"}, "--t-final differs: it began with 0.1, now 0.2"),
    ],
)
def test_resume_with_other_inputs_is_refused(copy, scheduler, capsys, change, why):
    toml, out = copy
    before = snapshot(out)
    capsys.readouterr()
    assert main(_argv(toml, out, scheduler, **change)) == 2
    line = one_error_line(capsys)
    assert why in line and "another --out" in line
    assert snapshot(out) == before


def test_other_samples_seed_and_vddo_version_are_named():
    pts = [{"a": 1.0}]
    old = store.provenance("x", pts, None, [("a", [0.0, 2.0])], samples=1, seed=0)
    new = store.provenance("x", pts, None, [("a", [0.0, 2.0])], samples=1, seed=1)
    assert store.differences(old, new) == [
        "--samples/--seed differ: it began with --samples 1 --seed 0, now --samples 1 --seed 1"
    ]
    assert store.differences(old, old) == []
    assert store.differences({**old, "vddo_version": "0.0.1"}, old) == [
        f"the vddo version differs: it began with 0.0.1, now {old['vddo_version']}"
    ]


def test_a_foreign_file_or_a_run_folder_is_refused(copy, scheduler, capsys, tmp_path):
    toml, out = copy
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(_argv(toml, out, scheduler)) == 2
    assert "notes.txt" in one_error_line(capsys)
    (out / "notes.txt").unlink()
    # a sweep folder is never replaced by a run, nor a run folder resumed as a sweep
    assert main(["run", str(toml), "--t-final", "0.05", "--out", str(out), "--no-record"]) == 2
    assert "not a vddo run folder" in one_error_line(capsys)
    run = tmp_path / "run"
    assert (
        main(
            [
                "run",
                str(toml),
                "--t-final",
                "0.05",
                "--out",
                str(run),
                "--no-record",
                "--no-figures",
                "--quiet",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(_argv(toml, run, scheduler)) == 2
    assert "holds a vddo run, not a vddo sweep folder" in one_error_line(capsys)


@pytest.mark.parametrize("torn", ["no newline", "too few fields"])
def test_a_torn_last_row_is_dropped_and_its_point_run_again(scheduler, tmp_path, torn):
    pts = [{"simulation.q0[0]": x} for x in (-0.1, 0.0, 0.1)]
    out = tmp_path / "s"
    sw.sweep(SCEN.text, SCEN.file, pts, out, scheduler=scheduler, t_final=0.1)
    path = out / "results.csv"
    lines = path.read_bytes().splitlines(keepends=True)
    last = lines[-1]
    # the sweep killed after its 2nd row was recorded, while writing its 3rd
    path.write_bytes(b"".join(lines[:-1]))
    record(out, path, append=True)
    with open(path, "ab") as f:
        f.write(last[: len(last) // 2] if torn == "no newline" else b"2,0.1,converged\n")
    assert not foreign_files(out)  # bytes appended after the last record are accepted
    rows = sw.sweep(SCEN.text, SCEN.file, pts, out, scheduler=scheduler, t_final=0.1)
    assert sorted(_ids(path)) == [0, 1, 2] and len(rows) == 3
    assert path.read_bytes().startswith(b"".join(lines[:-1])) and path.read_bytes().endswith(b"\n")
    assert pq.read_table(out / "results.parquet").num_rows == 3
    assert not foreign_files(out)
    # every point done: nothing to run, so no scheduler is even asked (none listens on port 1)
    again = sw.sweep(SCEN.text, SCEN.file, pts, out, scheduler="tcp://127.0.0.1:1", t_final=0.1)
    assert [r["id"] for r in again] == [str(i) for i in range(3)]


def test_a_damaged_row_or_header_is_refused(tmp_path):
    cols = sw.columns([{"a": 1.0}])
    path = tmp_path / "results.csv"
    row = store._line(cols, {"id": 0, "a": 1.0, "verdict": "converged"})
    path.write_bytes(store.header(cols) + row)
    assert store.read_rows(path, cols, 2)[0][0]["verdict"] == "converged"
    path.write_bytes(store.header(cols) + b"0,1\n" + row)
    with pytest.raises(OutputError, match="line 2 has 2 fields"):
        store.read_rows(path, cols, 2)
    path.write_bytes(store.header(cols) + row + row)
    with pytest.raises(OutputError, match="repeats the id 0"):
        store.read_rows(path, cols, 2)
    path.write_bytes(store.header(["id", "b", *sw.FIELDS]) + row)
    with pytest.raises(OutputError, match="has the columns id,b,verdict"):
        store.read_rows(path, cols, 2)


def test_a_point_that_raises_anything_is_an_error_row(scheduler, tmp_path, capsys):
    # K_x = 1e308 builds, then numpy's LinAlgError (no VddoError) is raised deep in the run
    row = sw.run_point(SCEN.text, SCEN.file, {BAD: 1e308}, 0.1)
    assert row["verdict"] == "error" and row["error"].startswith("LinAlgError: ")
    row = sw.run_point("name = ", "x.toml", {}, 0.1)  # tomllib's own error, before any build
    assert row["verdict"] == "error" and row["error"].startswith("TOMLDecodeError: ")
    with pytest.raises(ConfigError, match=r"sweep point 0 \{\}: TOMLDecodeError: "):
        sw.validate("name = ", "x.toml", [{}])
    pts = [{BAD: x} for x in (16.0, 1e308, 20.0)]
    rows = sw.sweep(SCEN.text, SCEN.file, pts, tmp_path / "s", scheduler=scheduler, t_final=0.1)
    assert [r["verdict"] == "error" for r in rows] == [False, True, False]
    assert sorted(_ids(tmp_path / "s" / "results.csv")) == [0, 1, 2]
    assert pq.read_table(tmp_path / "s" / "results.parquet").num_rows == 3
    # on the command line the sweep goes on, and its summary line counts the error
    toml = tmp_path / "s.toml"
    toml.write_text(SCEN.text)
    capsys.readouterr()
    assert main(_argv(toml, tmp_path / "c", scheduler, vary=(f"{BAD}=16,1e308",))) == 0
    out = capsys.readouterr().out
    assert "2 points" in out and "1 error" in out and "1 not_converged" in out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("addr", ["garbage", "tcp://nohost:-3", "free port"])
def test_a_wrong_scheduler_is_one_line_and_leaves_nothing(tmp_path, capsys, addr):
    addr = f"tcp://127.0.0.1:{_free_port()}" if addr == "free port" else addr
    toml = tmp_path / "s.toml"
    toml.write_text(SCEN.text)
    t0 = time.perf_counter()
    assert main(_argv(toml, tmp_path / "s", addr)) == 2
    assert time.perf_counter() - t0 < 5.0
    assert one_error_line(capsys).startswith(f"vddo: error: --scheduler {addr!r}: ")
    assert not (tmp_path / "s").exists()
    argv = ["reproduce", "zda-letter", "--sweep", "--scheduler", addr, "--out", str(tmp_path / "z")]
    assert main(argv) == 2
    assert one_error_line(capsys).startswith(f"vddo: error: --scheduler {addr!r}: ")
    assert not (tmp_path / "z").exists()


def test_a_port_that_never_answers_the_handshake_is_refused_in_time(tmp_path, capsys):
    """Something listens (the kernel accepts the connection) but never speaks Dask: the
    handshake is bounded, where dask's Client would wait forever."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        addr = f"tcp://127.0.0.1:{s.getsockname()[1]}"
        toml = tmp_path / "s.toml"
        toml.write_text(SCEN.text)
        t0 = time.perf_counter()
        assert main(_argv(toml, tmp_path / "s", addr)) == 2
        assert time.perf_counter() - t0 < 8.0
    assert "no Dask scheduler answered there" in one_error_line(capsys)
    assert not (tmp_path / "s").exists()


def test_the_letter_sweep_refuses_a_folder_of_other_trials(scheduler, tmp_path, capsys):
    from vddo.reproduce import zda_letter_sweep as zs

    pts, _ = zs.points()
    out = tmp_path / "z"
    sw.sweep(zs.SCENARIO, "<zda-letter>", pts[:1], out, scheduler=scheduler)
    before = snapshot(out)
    capsys.readouterr()
    assert (
        main(["reproduce", "zda-letter", "--sweep", "--scheduler", scheduler, "--out", str(out)])
        == 2
    )
    line = one_error_line(capsys)
    assert "its points differ (1 then, 375 now)" in line and "another --out" in line
    assert snapshot(out) == before
