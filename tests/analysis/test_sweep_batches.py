"""Issue 24: a sweep's points in batches — points that differ only in their start share one
build and run as one rollout, and every row is the one the point alone gives."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from vddo.analysis import sweep as sw
from vddo.analysis import sweep_points as sp
from vddo.exceptions import ConfigError

BASIN = Path(__file__).parents[2] / "docs" / "basin_1dof.toml"
TEXT = BASIN.read_text()


def _equal_rows(a, b):
    for k in sp.FIELDS:
        if k == "wall_seconds":
            continue
        x, y = a[k], b[k]
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (k, x, y)


def _points():
    pts = [
        {"simulation.q0[0]": float(a), "simulation.v0[0]": float(b)}
        for a in (-1.5, 0.0, 0.8)
        for b in (-6.0, 4.0)
    ]
    pts.append({"simulation.q0[0]": "x", "simulation.v0[0]": 1.0})  # refused by its build
    return pts


def test_batched_rows_equal_the_points_run_alone():
    pts = _points()
    batch = sp.run_points(TEXT, str(BASIN), pts, t_final=1.0)
    alone = [sp.run_point(TEXT, str(BASIN), p, t_final=1.0) for p in pts]
    for a, b in zip(batch, alone, strict=True):
        _equal_rows(a, b)
    assert batch[-1]["verdict"] == "error" and "simulation.q0" in batch[-1]["error"]
    assert len({r["orbit_rmse"] for r in batch[:-1]}) == len(pts) - 1  # six different runs


def test_points_that_vary_more_than_the_start_run_alone_and_equal():
    """A law gain varied with the start: one build per gain; a task-controller scenario (its
    gains are Λ_x at the projected start): every point its own build."""
    pts = [
        {"simulation.q0[0]": q, "joint_orbit[0].law.K_omega": k}
        for q in (0.5, -0.5)
        for k in (150.0, 250.0)
    ]
    batch = sp.run_points(TEXT, str(BASIN), pts, t_final=0.5)
    for p, r in zip(pts, batch, strict=True):
        _equal_rows(r, sp.run_point(TEXT, str(BASIN), p, t_final=0.5))
    from vddo import scenario

    sc = scenario.load(None)
    pts = [{"simulation.q0[0]": q} for q in (-0.1, 0.1)]
    for p, r in zip(pts, sp.run_points(sc.text, sc.file, pts, t_final=0.3), strict=True):
        _equal_rows(r, sp.run_point(sc.text, sc.file, p, t_final=0.3))


def test_validate_refuses_a_bad_start_among_shared_ones_as_its_build_does():
    pts = _points()
    with pytest.raises(ConfigError) as e:
        sw.validate(TEXT, str(BASIN), pts)
    assert str(e.value).startswith(f"sweep point {len(pts) - 1} ")
    assert "[simulation.q0] must be an array of numbers" in str(e.value)
    sw.validate(TEXT, str(BASIN), pts[:-1])  # the others build


@pytest.mark.parametrize("n, workers", [(10, 2), (41, 2), (1681, 2), (3, 8)])
def test_batches_cover_every_point_once(n, workers):
    rng = np.random.default_rng(n)
    pts = [
        {"simulation.q0[0]": float(x), "law.K_omega": float(rng.choice([1, 2]))} for x in range(n)
    ]
    todo = sorted(rng.choice(n, size=max(1, n - 3), replace=False).tolist())
    bs = sp.batches(pts, todo, workers)
    assert sorted(i for b in bs for i in b) == todo
    # about TASKS_PER_WORKER tasks per worker, none over BATCH_MAX points
    per_task = -(-len(todo) // (sp.TASKS_PER_WORKER * workers))
    assert max(map(len, bs)) == min(sp.BATCH_MAX, per_task) and min(map(len, bs)) >= 1
    # points of one gain (one build where the start is all that differs) lie together
    keys = [sp.group_key(pts[i]) for b in bs for i in b]
    assert keys == sorted(keys)


def test_a_basin_sweep_on_dask_gives_the_rows_of_the_points_alone(tmp_path):
    pts = [{"simulation.q0[0]": float(a), "simulation.v0[0]": 2.0} for a in np.linspace(-1, 1, 9)]
    rows = sw.sweep(TEXT, str(BASIN), pts, tmp_path / "s", workers=1, t_final=0.5)
    assert [r["id"] for r in rows] == list(range(9))
    with open(tmp_path / "s" / "results.csv", newline="") as f:
        got = {int(r["id"]): r for r in csv.DictReader(f)}
    for i, p in enumerate(pts):
        alone = sp.run_point(TEXT, str(BASIN), p, t_final=0.5)
        assert got[i]["verdict"] == alone["verdict"]
        assert float(got[i]["orbit_rmse"]) == alone["orbit_rmse"]
        assert float(got[i]["max_effort_ratio"]) == alone["max_effort_ratio"]


def test_a_sweep_over_mujoco_damping_creates_its_table_and_reports_contacts():
    """--vary simulation.mujoco.damping on a scenario without [simulation.mujoco]: the table of
    the scenario reference is created; the rows carry the MuJoCo engine's contact columns (the
    blocking table is touched whatever the damping); a typo in a table is still refused."""
    ex = Path(__file__).parents[2] / "examples" / "planar3_table_blocks.toml"
    text = ex.read_text()
    assert "[simulation.mujoco]" not in text
    pts = [{"simulation.mujoco.damping": d} for d in (0.0, 0.5)]
    rows = sp.run_points(text, str(ex), pts, t_final=3.0)
    assert [r["error"] for r in rows] == [None, None]
    assert all(r["contact_ticks"] > 0 and r["max_contact_force"] > 0 for r in rows)
    assert rows[0]["orbit_rmse"] != rows[1]["orbit_rmse"]  # the damping reached the engine
    with pytest.raises(ConfigError, match="no key 'simulaton'"):
        sp.validate(text, str(ex), [{"simulaton.mujoco.damping": 0.1}])


def test_a_one_key_map_of_equal_errors_shows_half_a_decade_without_an_offset(tmp_path):
    """Two engines whose orbit distances agree to 1e-13: the map's error axis and colour bar
    span half a decade with plain tick labels (not 1e-13 steps under an offset text)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from vddo.analysis import sweep_figures

    rows = [
        {"simulation.engine": e, "verdict": "converged", "orbit_distance_rms": d}
        for e, d in (("mujoco", 8.7e-4), ("pinocchio", 8.7e-4 * (1 + 1e-13)))
    ]
    seen = {}
    keep = plt.close
    try:
        plt.close = lambda fig=None: seen.setdefault("fig", fig)  # look before it is closed
        (path,) = sweep_figures.figures(rows, ["simulation.engine"], tmp_path, "t")
    finally:
        plt.close = keep
    fig = seen["fig"]
    fig.canvas.draw()
    for ax in fig.axes[:2]:
        lo, hi = ax.get_ylim()
        assert hi - lo >= 0.5 and ax.yaxis.get_offset_text().get_text() == ""
    assert fig.axes[2].yaxis.get_offset_text().get_text() == ""  # the colour bar
    assert path.is_file()
    plt.close(fig)
