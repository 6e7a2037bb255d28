"""A sweep's points: validating them, a point's row, and points in batches.

A Dask task runs a batch of points (:func:`run_points`). Points that differ only in their start
(``simulation.q0…``, ``simulation.v0…``) of a scenario whose build reads the start as nothing
but the start (:func:`vddo.scenario.rollout.start_only`: per-joint orbits with a given start)
are one build and many starts, run as one rollout; each of their rows is the one
:func:`run_point` gives (tested). Any other point is built and run alone.
"""

from __future__ import annotations

import copy
import json
import time
import tomllib

import numpy as np

from vddo.exceptions import ConfigError, DivergenceError, VddoError
from vddo.scenario.keypaths import apply

FIELDS = (
    "verdict",
    "converged",
    "orbit_rmse",
    "orbit_distance_rms",
    "constraint_error_final",
    "energy_error_relative",
    "max_effort_ratio",
    "incomputable_ticks",
    "stopped_incomputable_at",
    "state_moved",
    "integration_error_max",
    "contact_ticks",  # the MuJoCo engine's contacts (empty on the Pinocchio engine)
    "max_contact_force",
    "sim_seconds",
    "wall_seconds",
    "error",
)
BATCH_MAX = 64  # points per Dask task at most: what a killed worker loses, and rows arrive often
TASKS_PER_WORKER = 4  # a few tasks per worker, so that the slow ones do not end the sweep alone


def _point_raw(text: str, point: dict) -> dict:
    raw = tomllib.loads(text)
    for p, v in point.items():
        apply(raw, p, v)
    return raw


def _why(e: BaseException) -> str:
    """A failure as one line: a vddo error's own message; anything else as ``type: message``."""
    msg = str(e) if isinstance(e, VddoError) else f"{type(e).__name__}: {e}"
    return " ".join(msg.split())


def group_key(point: dict) -> str:
    """The point's values but for its start, and the names of its start keys: points of one
    key may share a build (where :func:`~vddo.scenario.rollout.start_only` holds)."""
    from vddo.scenario.rollout import is_start_key

    rest = sorted((p, v) for p, v in point.items() if not is_start_key(p))
    starts = sorted(p for p in point if is_start_key(p))
    return json.dumps([rest, starts], default=repr)


def _shared(raw: dict, point: dict) -> bool:
    from vddo.scenario.rollout import is_start_key, start_only

    return any(is_start_key(p) for p in point) and start_only(raw)


def validate(text: str, file: str, points: list[dict]) -> None:
    """Build every point's scenario (nothing is run); the first that fails is the error. A point
    that differs from an earlier one only in a start its build reads as nothing else has its
    start read (:func:`~vddo.scenario.rollout.start_of`) against that one's build."""
    from vddo.scenario.build import build
    from vddo.scenario.rollout import start_of

    built: dict[str, object] = {}
    for i, pt in enumerate(points):
        try:
            raw = _point_raw(text, pt)
            key = group_key(pt) if _shared(raw, pt) else None
            if key is not None and key in built:
                start_of(raw, file, built[key].robot)  # type: ignore[attr-defined]
            else:
                sc = build(raw, file)
                if key is not None:
                    built[key] = sc
        except Exception as e:  # a build that fails in any way is bad input, not a traceback
            raise ConfigError(f"sweep point {i} {pt}: {_why(e)}") from None


def _row(sc, res) -> dict:
    """The row of a run's outcome (a Trajectory or what it raised) on scenario ``sc``."""
    row = dict.fromkeys(FIELDS)
    try:
        if isinstance(res, DivergenceError):
            if res.trajectory is not None:
                s = sc.summarize(res.trajectory, res)
            else:
                s = {"verdict": "diverged"}
        elif isinstance(res, BaseException):
            raise res
        else:
            s = sc.summarize(res)
        for k in FIELDS:
            if k in s:
                row[k] = s[k]
    except Exception as e:  # one point's bug must not take the other points down with it
        row = dict.fromkeys(FIELDS)
        row["verdict"], row["error"] = "error", _why(e)
    return row


def run_point(
    text: str, file: str, point: dict, t_final: float | None = None, times: dict | None = None
) -> dict:
    """One point: its row (the varied values are added by the caller). Never raises for a
    point's own failure, whatever it raises: that is the row's verdict ``error`` and its error.
    ``times`` gets the seconds of its ``build``, ``run`` and ``summary``."""
    from vddo.scenario.build import build

    t0 = time.perf_counter()
    t1 = t2 = None
    try:
        sc = build(_point_raw(text, point), file)
    except Exception as e:
        row = {**dict.fromkeys(FIELDS), "verdict": "error", "error": _why(e)}
    else:
        t1 = time.perf_counter()
        try:
            res = sc.run(t_final=t_final)
        except Exception as e:  # a DivergenceError carries its trajectory; the row says
            res = e
        t2 = time.perf_counter()
        row = _row(sc, res)
    t3 = time.perf_counter()
    row["wall_seconds"] = t3 - t0
    if times is not None:
        t1, t2 = t1 or t3, t2 or t3
        times.update(build=t1 - t0, run=t2 - t1, summary=t3 - t2)
    return row


def run_points(
    text: str, file: str, points: list[dict], t_final: float | None = None, threads: int = 1
) -> list:
    """The rows of ``points`` (one Dask task, or a sweep run in its own process), each
    :func:`run_point`'s; the points of one :func:`group_key` whose build reads the start as
    nothing else share one build, their starts run as one rollout on ``threads`` threads (one
    on Dask: a worker is one process per core). A row's ``wall_seconds`` is its share of the
    build and of the batch, and its own summary."""
    rows: list = [None] * len(points)
    groups: dict[str, list[int]] = {}
    raws = []
    for j, pt in enumerate(points):
        try:
            raw = _point_raw(text, pt)
        except Exception:  # run_point says why, in the row
            raw = None
        raws.append(raw)
        key = group_key(pt) if raw is not None and _shared(raw, pt) else f"#{j}"
        groups.setdefault(key, []).append(j)
    for idx in groups.values():
        if len(idx) > 1:
            try:
                _run_group(file, [raws[j] for j in idx], t_final, idx, rows, threads)
            except Exception:  # whatever went wrong, each point alone says it in its row
                pass
        for j in idx:
            if rows[j] is None:
                rows[j] = run_point(text, file, points[j], t_final)
    return rows


def _run_group(
    file: str, raws: list[dict], t_final, idx: list[int], rows: list, threads: int = 1
) -> None:
    """Rows of points that differ only in a start (:func:`run_points`) into ``rows[idx]``."""
    from vddo.scenario.build import build
    from vddo.scenario.rollout import run_batch, start_of

    t0 = time.perf_counter()
    sc = build(copy.deepcopy(raws[0]), file)  # the first point's scenario, as run_point's
    starts, ok = [], []
    for j, raw in zip(idx, raws, strict=True):
        try:
            starts.append(start_of(raw, file, sc.robot))
            ok.append(j)
        except Exception as e:  # as its own build would refuse it
            rows[j] = {**dict.fromkeys(FIELDS), "verdict": "error", "error": _why(e)}
            rows[j]["wall_seconds"] = 0.0
    if not ok:
        return
    Q0 = np.array([q for q, _ in starts])
    V0 = np.array([v for _, v in starts])
    outs = run_batch(sc, Q0, V0, threads=threads, t_final=t_final)
    share = (time.perf_counter() - t0) / len(ok)
    for j, res in zip(ok, outs, strict=True):
        t1 = time.perf_counter()
        row = _row(sc, res)
        row["wall_seconds"] = share + time.perf_counter() - t1
        rows[j] = row


def batches(points: list[dict], todo: list[int], workers: int) -> list[list[int]]:
    """The point ids of each Dask task: ``todo`` in :func:`group_key` order, in runs of up to
    :data:`BATCH_MAX`, about :data:`TASKS_PER_WORKER` tasks per worker."""
    size = -(-len(todo) // (TASKS_PER_WORKER * max(1, workers)))
    size = max(1, min(BATCH_MAX, size))
    order = sorted(todo, key=lambda i: (group_key(points[i]), i))
    return [order[k : k + size] for k in range(0, len(order), size)]
