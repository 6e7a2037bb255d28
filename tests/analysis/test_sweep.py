"""Issue 15, part 2: sweeps on a real Dask LocalCluster — equal to serial, resumable, surviving
a killed worker, rows equal to vddo run."""

import csv
import os
import signal

import numpy as np
import pytest

from vddo import scenario
from vddo.analysis import sweep as sw
from vddo.analysis import sweep_store as store
from vddo.analysis.sweep_figures import figures
from vddo.cli import main
from vddo.exceptions import ConfigError
from vddo.outputs import record

SCEN = scenario.load("planar3_joint_spiric")
VARY = [("simulation.q0[0]", [-0.2, 0.0, 0.2]), ("law.K_omega", [50.0, 100.0])]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "bad",
    ["simulation..q0", "law.K omega", "0law", "simulation.q0[x]", ""],
)
def test_key_path_parser_errors(bad):
    with pytest.raises(ConfigError, match="key path"):
        sw.parse_path(bad)


@pytest.mark.parametrize("bad", ["1:2", "a,b", "1:2:0", "nan,1", ""])
def test_spec_parser_errors(bad):
    with pytest.raises(ConfigError, match="--vary"):
        sw.parse_spec(bad)


def test_paths_and_points():
    assert sw.parse_path("constraint[1].target") == ["constraint", 1, "target"]
    assert sw.parse_spec("0:1:3") == [0.0, 0.5, 1.0] and sw.parse_spec("1,2") == [1.0, 2.0]
    assert len(sw.grid(VARY)) == 6 and len(sw.grid(VARY, samples=5, seed=1)) == 5
    with pytest.raises(ConfigError, match="no entry"):
        sw.validate(SCEN.text, SCEN.file, [{"simulation.q0[7]": 1.0}])


def test_two_workers_equal_serial_and_rows_equal_vddo_run(tmp_path):
    pts = sw.grid(VARY)
    one = sw.sweep(SCEN.text, SCEN.file, pts, tmp_path / "one", workers=1, t_final=0.5)
    two = sw.sweep(SCEN.text, SCEN.file, pts, tmp_path / "two", workers=2, t_final=0.5)
    assert len(one) == len(two) == 6
    by_id = {int(r["id"]): r for r in _rows(tmp_path / "two" / "results.csv")}
    for r in _rows(tmp_path / "one" / "results.csv"):
        s = by_id[int(r["id"])]
        for k in ("verdict", "orbit_rmse", "constraint_error_final", "max_effort_ratio"):
            assert r[k] == s[k], (k, r[k], s[k])
    # a row is what vddo run gives for the same modified scenario
    raw = sw._point_raw(SCEN.text, pts[4])
    import tomli_w

    f = tmp_path / "p.toml"
    f.write_text(tomli_w.dumps(raw))
    sc = scenario.load(f)
    summ = sc.summarize(sc.run(t_final=0.5))
    r4 = by_id[4]
    assert r4["verdict"] == summ["verdict"]
    assert float(r4["orbit_rmse"]) == pytest.approx(summ["orbit_rmse"], rel=1e-12)
    assert (tmp_path / "two" / "results.parquet").is_file()


def test_resume_skips_the_points_already_done(tmp_path, capsys):
    argv = [
        "sweep",
        "planar3_joint_spiric",
        "--vary",
        "simulation.q0[0]=-0.2:0.2:3",
        "--vary",
        "law.K_omega=50,100",
        "--workers",
        "2",
        "--t-final",
        "0.5",
        "--out",
        str(tmp_path / "s"),
        "--quiet",
    ]
    assert main(argv) == 0
    rows = _rows(tmp_path / "s" / "results.csv")
    assert len(rows) == 6
    # a crash after 4 points: the last two rows gone, the manifest as the killed sweep left it
    # (its rows entry refreshed after the 4th), then the same command again
    with open(tmp_path / "s" / "results.csv", newline="") as f:
        lines = f.readlines()
    (tmp_path / "s" / "results.csv").write_text("".join(lines[:5]))
    record(tmp_path / "s", tmp_path / "s" / "results.csv", append=True)
    kept = {r["id"]: r["wall_seconds"] for r in _rows(tmp_path / "s" / "results.csv")}
    assert main(argv) == 0
    rows = _rows(tmp_path / "s" / "results.csv")
    assert sorted(int(r["id"]) for r in rows) == list(range(6))  # none lost, none twice
    for r in rows:
        if r["id"] in kept:
            assert r["wall_seconds"] == kept[r["id"]]  # not run again
    assert "6 points" in capsys.readouterr().out


def test_a_killed_worker_loses_no_point(tmp_path):
    """A real LocalCluster of two worker processes; when the first row arrives one worker is
    killed (SIGKILL) with points still running: Dask reschedules its point, and every point has
    exactly one row."""
    from dask.distributed import Client, LocalCluster

    pts = [{"simulation.q0[0]": float(x)} for x in np.linspace(-0.3, 0.3, 10)]
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
    )
    client = Client(cluster)
    pids = list(client.run(os.getpid).values())
    killed = {}

    def on_row(done, total):
        if not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed["done_then"] = done

    try:
        rows = sw.sweep(
            SCEN.text,
            SCEN.file,
            pts,
            tmp_path / "k",
            scheduler=cluster.scheduler_address,
            t_final=3.0,
            progress=on_row,
        )
    finally:
        client.close()
        cluster.close()
    assert killed["done_then"] < 10  # the kill came mid-sweep
    ids = sorted(int(r["id"]) for r in _rows(tmp_path / "k" / "results.csv"))
    assert ids == list(range(10)) and len(rows) == 10


def test_toml_array_values_vary_tables_and_names(tmp_path):
    laws = sw.parse_spec('[{type = "zda", K_omega = 100.0}, {type = "vddo", K_omega = 100.0}]')
    assert laws == [{"type": "zda", "K_omega": 100.0}, {"type": "vddo", "K_omega": 100.0}]
    assert sw.parse_spec('["hold", "stop"]') == ["hold", "stop"]
    for bad in ("[]", "[1, "):
        with pytest.raises(ConfigError, match="--vary"):
            sw.parse_spec(bad)
    pts = sw.grid([("law", laws), ("simulation.incomputable", ["hold", "stop"])])
    assert len(pts) == 4
    rows = sw.sweep(SCEN.text, SCEN.file, pts, tmp_path / "s", workers=1, t_final=0.2)
    got = _rows(tmp_path / "s" / "results.csv")
    assert {r["law"] for r in got} == {store._cell(v) for v in laws}  # a table is one JSON cell
    assert all(r["verdict"] != "error" for r in rows)
    # a random draw from a list keeps its values
    drawn = sw.grid([("law", laws), ("law.K_omega", [10.0, 20.0])], samples=6, seed=3)
    assert all(p["law"] in laws and 10.0 <= p["law.K_omega"] <= 20.0 for p in drawn)


def test_three_keys_draw_parallel_coordinates(tmp_path):
    rows = [
        {
            "a": float(i),
            "b": float(i % 2),
            "c": "x" if i % 3 else "y",
            "verdict": v,
            "orbit_distance_rms": 10.0**-i,
        }
        for i, v in enumerate(["converged", "not_converged", "diverged", "converged"])
    ]
    (p,) = figures(rows, ["a", "b", "c"], tmp_path)
    assert p.name == "sweep_parallel.png" and p.stat().st_size > 10_000


@pytest.mark.parametrize("spec", ["[" * 600 + "]" * 600, "[" + "9" * 5000 + "]", "[1, 2", "[]"])
def test_a_hostile_vary_array_is_one_error(spec):
    with pytest.raises(ConfigError) as e:
        sw.parse_spec(spec)
    assert "--vary" in str(e.value) and len(str(e.value)) < 400
