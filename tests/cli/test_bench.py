"""`vddo bench`: the budgets reported, checked and met."""

import json

import pytest


@pytest.mark.core
def test_bench_reports_budgets(tmp_path, capsys):
    """`vddo bench` prints each budgeted figure with its budget and verdict and writes them to
    the JSON (the budgets themselves are checked by `vddo bench --check`, not here: timings
    are not unit-test assertions)."""
    from vddo.cli.commands import main

    out = tmp_path / "b.json"
    assert main(["bench", "--quick", "--only", "task", "--json", str(out)]) == 0
    figs = json.loads(out.read_text())["figures"]
    assert figs["task_backend_compiled"]["value"] == 1.0
    b = figs["task_update_over_computeAllTerms"]["budget"]
    assert b["kind"] == "max" and b["bound"] == 6.0 and isinstance(b["met"], bool)
    assert "budget ≤ 6" in capsys.readouterr().out
    assert "rk4_step_over_4_aba" not in figs  # --only task


@pytest.mark.core
@pytest.mark.slow
def test_speed_budgets_of_the_compiled_paths():
    """The task snapshot and the RK4 step within their budgets (≤ 6 and ≤ 1.5 bare Pinocchio
    calls), and the NumPy reference several times slower than the compiled snapshot."""
    from vddo.cli.bench import run_bench, within_budget

    figs = run_bench(only=("task", "rk4"))
    for k in ("task_update_over_computeAllTerms", "rk4_step_over_4_aba"):
        assert within_budget(k, figs[k]["value"]), (k, figs[k]["value"])
    ratio = figs["task_update_over_computeAllTerms"]["value"]
    assert figs["task_update_numpy_over_computeAllTerms"]["value"] > 3 * ratio


def test_bench_check_fails_on_a_missed_budget(monkeypatch, capsys):
    from vddo.cli import bench
    from vddo.cli.commands import main

    monkeypatch.setitem(bench.BUDGETS, "task_update_over_computeAllTerms", ("max", 1e-3))
    # the other figure of the group cannot miss (timings are not unit-test assertions)
    monkeypatch.setitem(bench.BUDGETS, "task_update_over_computeAllTerms_chain20", ("max", 1e9))
    assert main(["bench", "--quick", "--only", "task", "--check"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["vddo: error: budget missed: task_update_over_computeAllTerms"]
