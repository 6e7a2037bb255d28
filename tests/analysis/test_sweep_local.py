"""Issue 24: a small sweep runs in the command's own process, on threads, with the rows and the
files a sweep on Dask gives; one over the budget goes to Dask with its first row kept; an
explicit ``--workers`` always goes to Dask; the summary line and sweep.json say where it ran."""

import csv
import json
from pathlib import Path

import pytest

from vddo.analysis import sweep as sw
from vddo.cli import main

BASIN = Path(__file__).parents[2] / "docs" / "basin_1dof.toml"
TEXT = BASIN.read_text()
POINTS = [{"simulation.q0[0]": a / 4, "simulation.v0[0]": 2.0} for a in range(-4, 5)]
# a point that varies more than its start: built and run alone, not in the rollout
ALONE = [*POINTS[:3], {"law.K_omega": 150.0}]


def _csv(folder: Path) -> dict[int, dict]:
    with open(folder / "results.csv", newline="") as f:
        rows = {int(r["id"]): r for r in csv.DictReader(f)}
    for r in rows.values():
        r.pop("wall_seconds")  # the only column that is a time, not a result
    return rows


def _files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


@pytest.mark.parametrize("points", [POINTS, ALONE], ids=["shared_build", "one_alone"])
def test_a_small_sweep_runs_here_with_the_rows_and_files_of_dask(tmp_path, points):
    here, there = tmp_path / "here", tmp_path / "there"
    how: dict = {}
    rows = sw.sweep(TEXT, str(BASIN), points, here, t_final=0.5, execution=how)
    assert how["where"] == "this process"
    shared = points is POINTS
    assert how["threads"] == ((__import__("os").cpu_count() or 1) if shared else 1)
    assert [r["id"] for r in rows] == list(range(len(points)))
    sw.sweep(TEXT, str(BASIN), points, there, workers=1, t_final=0.5)
    assert _csv(here) == _csv(there)
    assert _files(here) == _files(there)
    assert json.loads((here / "sweep.json").read_text())["execution"] == how
    assert json.loads((there / "sweep.json").read_text())["execution"] == {
        "where": "dask",
        "workers": 1,
    }


def test_a_sweep_over_the_budget_goes_to_dask_keeping_its_first_row(tmp_path, monkeypatch):
    monkeypatch.setattr(sw, "LOCAL_SECONDS", 0.0)  # any sweep of two points or more is "large"
    how: dict = {}
    sw.sweep(TEXT, str(BASIN), POINTS, tmp_path / "s", t_final=0.5, execution=how)
    assert how == {"where": "dask", "workers": __import__("os").cpu_count() or 1}
    monkeypatch.undo()
    sw.sweep(TEXT, str(BASIN), POINTS, tmp_path / "here", t_final=0.5)
    assert _csv(tmp_path / "s") == _csv(tmp_path / "here")


def test_the_command_says_where_it_ran_and_honours_workers(tmp_path, capsys):
    argv = ["sweep", str(BASIN), "--vary", "simulation.q0[0]=-1:1:5", "--t-final", "0.5"]
    assert main([*argv, "--quiet", "--out", str(tmp_path / "a")]) == 0
    said = capsys.readouterr().out
    assert "5 points in" in said and "(in this process on" in said and "--workers N" in said
    assert main([*argv, "--quiet", "--workers", "1", "--out", str(tmp_path / "b")]) == 0
    said = capsys.readouterr().out
    assert "5 points in" in said and "in this process" not in said
    assert json.loads((tmp_path / "b" / "sweep.json").read_text())["execution"]["workers"] == 1
    assert _csv(tmp_path / "a") == _csv(tmp_path / "b")
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
