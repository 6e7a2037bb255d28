"""``vddo sweep``: a scenario run at many points of its keys, on Dask distributed.

A point assigns values to key paths of the parsed scenario (``simulation.q0[0]``,
``law.K_omega``, ``constraint[1].target``); every point is validated (built, not run) before any
runs. Workers receive the scenario's text and a batch of points (a few tasks per worker,
:func:`~vddo.analysis.sweep_points.run_points`: points that differ only in their start share one
build where that is exact) and build the robot themselves (nothing unpicklable is shipped).
Rows are appended to ``results.csv`` as they arrive, so a re-run of the same command skips the
points already there (resume) — only if nothing that decides a row has changed
(:mod:`vddo.analysis.sweep_store`); a worker that dies mid-batch has its batch rescheduled by
Dask, and rows are keyed by point id, so none is lost or duplicated. A point that fails in any
way is a row with the verdict ``error``; the sweep goes on.

The folder is created only once the scheduler has answered, so a wrong ``--scheduler`` leaves
nothing behind.
"""

from __future__ import annotations

import math
import os
import tomllib
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vddo.analysis import sweep_store as store
from vddo.analysis.sweep_points import (
    FIELDS,
    _shared,
    _why,
    batches,
    group_key,
    run_points,
)
from vddo.analysis.sweep_points import _point_raw as _point_raw
from vddo.analysis.sweep_points import run_point as run_point
from vddo.analysis.sweep_points import validate as validate
from vddo.exceptions import ConfigError
from vddo.scenario.keypaths import apply as apply
from vddo.scenario.keypaths import parse_path

_EXAMPLE = "tcp://10.0.0.5:8786"  # a scheduler address, for the messages


def parse_spec(text: str) -> list:
    """``a:b:n`` (n points from a to b inclusive), ``a,b,c``, or a TOML array of any values
    (``[{type = "zda"}, {type = "vddo"}]``, ``["stop", "hold"]``)."""
    if text.lstrip().startswith("["):
        try:
            vals = tomllib.loads(f"v = {text}")["v"]
        except (tomllib.TOMLDecodeError, RecursionError, ValueError) as e:
            why = "nested too deeply" if isinstance(e, RecursionError) else " ".join(str(e).split())
            raise ConfigError(f"--vary: bad TOML array {text[:60]!r}: {why}") from None
        if not vals:
            raise ConfigError(f"--vary: the array {text!r} is empty")
        return vals
    try:
        if ":" in text:
            a, b, n = text.split(":")
            n = int(n)
            if n < 1:
                raise ValueError
            vals = np.linspace(float(a), float(b), n).tolist()
        else:
            vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--vary: bad values {text!r}: give a:b:n or a,b,c") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"--vary: values {text!r} must be finite numbers")
    return vals


def parse_vary(items: list[str]) -> list[tuple[str, list[float]]]:
    out = []
    for item in items:
        path, eq, spec = item.partition("=")
        if not eq:
            raise ConfigError(f"--vary {item!r}: give PATH=SPEC, e.g. law.K_omega=50:200:4")
        parse_path(path)
        out.append((path, parse_spec(spec)))
    return out


def grid(varies, samples: int | None = None, seed: int = 0) -> list[dict[str, float]]:
    """The points: the full grid of the values, or ``samples`` random points drawn uniformly
    from each key's range [min, max] (from its list, for keys given as a TOML array)."""
    if samples is not None:
        rng = np.random.default_rng(seed)

        def draw(v):
            if all(isinstance(x, float) for x in v):
                return float(rng.uniform(min(v), max(v)))
            return v[int(rng.integers(len(v)))]

        return [{p: draw(v) for p, v in varies} for _ in range(samples)]
    pts = [{}]
    for p, vals in varies:
        pts = [{**q, p: v} for q in pts for v in vals]
    return pts


def columns(points: list[dict]) -> list[str]:
    return ["id", *(points[0] if points else []), *FIELDS]


def check(
    out,
    text: str,
    points: list[dict],
    t_final: float | None = None,
    vary=None,
    samples: int | None = None,
    seed: int | None = None,
    flag: str = "--out",
) -> tuple[Path, dict, bool]:
    """Before any work: the absolute sweep folder, its provenance, and whether it resumes one
    begun with the same inputs (:class:`vddo.exceptions.OutputError` if it may not be written,
    holds a sweep of other inputs, or rows vddo did not write). Nothing is created."""
    from vddo.outputs import check_run_dir

    out = check_run_dir(out, flag, "sweep")
    prov = store.provenance(text, points, t_final, vary, samples, seed)
    return out, prov, store.check_resume(out, prov, columns(points), flag)


def connect(scheduler: str | None, workers: int | None = None, timeout: float = 5.0):
    """(client, cluster): a client of the scheduler at ``scheduler`` (checked, and reached
    within ``timeout`` seconds, or a :class:`ConfigError` naming it), else of a new
    LocalCluster of ``workers`` processes (cluster is then that cluster, to close)."""
    from dask.distributed import Client, LocalCluster

    if not scheduler:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=50,
        )
        return Client(cluster), cluster
    check_scheduler(scheduler, timeout)
    try:
        _hello(scheduler, timeout)
        return Client(scheduler, timeout=timeout), None
    except Exception as e:  # dask raises OSError, ValueError, TypeError, TimeoutError …
        why = _why(e) if str(e) else f"nothing within {timeout:g} s"
        raise ConfigError(
            f"--scheduler {scheduler!r}: no Dask scheduler answered there ({why}); give the "
            f"address of a running one, e.g. {_EXAMPLE}"
        ) from None


def _hello(scheduler: str, timeout: float) -> None:
    """Dask's own handshake, bounded: ``Client`` waits forever on a server that accepts the
    connection but never answers the handshake (any other program on that port)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    from distributed.comm import connect

    async def hello():
        comm = await asyncio.wait_for(connect(scheduler, timeout=timeout), timeout)
        comm.abort()

    with ThreadPoolExecutor(1) as ex:  # a loop of its own, whatever the caller runs
        ex.submit(asyncio.run, hello()).result()


def check_scheduler(scheduler: str, timeout: float = 5.0) -> None:
    """A malformed address, or a TCP one where nothing listens, fails at once, not after
    dask's connection timeout."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    what = f"--scheduler {scheduler!r}"
    try:
        scheme, loc = parse_address(scheduler)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{what}: {_why(e)}; give tcp://HOST:PORT, e.g. {_EXAMPLE}") from None
    if host is None:  # ucx:// and the like: dask's own connect
        return
    if not host or not 0 < port < 65536:
        raise ConfigError(f"{what}: give a host and a port in 1 … 65535, e.g. {_EXAMPLE}")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as e:
        raise ConfigError(
            f"{what}: nothing answers there ({e.strerror or type(e).__name__}); start a "
            "scheduler (dask scheduler) or give the address of a running one"
        ) from None


def sweep(
    text: str,
    file: str,
    points: list[dict],
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    t_final: float | None = None,
    progress=None,
    *,
    vary=None,
    samples: int | None = None,
    seed: int | None = None,
    command: list[str] | None = None,
    flag: str = "--out",
    execution: dict | None = None,
    finished: Callable[[list[dict]], None] | None = None,
) -> list[dict]:
    """Run every point not yet in ``out/results.csv``; return all rows by id. ``out`` is a new
    sweep folder or one begun with the same inputs (:func:`check`); ``vary``, ``samples`` and
    ``seed`` say where the points came from (recorded in sweep.json).

    On Dask where ``workers`` or ``scheduler`` is given; otherwise a small sweep (its points,
    at the pace of the first, would take at most :data:`LOCAL_SECONDS` on this machine's
    cores) runs in this process, on threads (:func:`local_threads`), with the same rows and
    files, and a larger one on a LocalCluster of one worker per core. How it ran is put into
    ``execution`` (and into sweep.json's ``execution`` when it begins the folder).
    ``finished`` is called with the rows once every point has its row, before results.parquet
    is written and the cluster closed (about a second on two cores)."""
    from vddo.outputs import record

    out, prov, resume = check(out, text, points, t_final, vary, samples, seed, flag)
    cols = columns(points)
    done, cut = store.read_rows(out / store.RESULTS_CSV, cols, len(points), flag)
    todo = [i for i in range(len(points)) if i not in done]
    how = execution if execution is not None else {}
    early: dict[int, dict] = {}  # rows run before the folder is written (the first point)
    threads = None
    if todo and workers is None and not scheduler:
        threads, early = local_threads(text, file, points, todo, t_final)
    how.update(_how(threads, workers, scheduler))
    client = cluster = None
    try:
        if threads is None and (todo or not resume):
            client, cluster = connect(scheduler, workers)
        if not resume:
            _create(out, command or [], text, prov, cols, flag, how)
        rows = store.Rows(out, cols, cut)
        try:
            _keep(rows, points, early, done, progress)
            todo = [i for i in todo if i not in done]
            if todo and threads is not None:
                got = run_points(text, file, [points[i] for i in todo], t_final, threads)
                _keep(rows, points, dict(zip(todo, got, strict=True)), done, progress)
            elif todo:
                _run(client, text, file, points, t_final, todo, done, rows, progress)
        finally:
            rows.close()
        result = [done[i] for i in sorted(done)]
        if finished is not None:  # (a figure drawn elsewhere while the cluster closes)
            finished(result)
        parquet = store.write_parquet(out)
        if parquet is not None:
            record(out, parquet)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return result


LOCAL_SECONDS = 3.0  # a sweep at most this long here runs in this process: a LocalCluster's
# start, its workers' imports and its close cost about that (2–4 s measured on two cores), so
# below it processes cannot win back what they cost


def local_threads(
    text: str, file: str, points: list[dict], todo: list[int], t_final
) -> tuple[int | None, dict[int, dict]]:
    """(threads, {id: row}): the first two points of ``todo`` run here, the second timed
    (build, run, summary: the first pays what a process does once, the orbit's contour among
    it), and their rows; threads (one per core where every point shares its build with the
    others of its key, and so runs in a rollout; else one) where the rest at that pace would
    take at most :data:`LOCAL_SECONDS` here, else None (the sweep is to go to processes; the
    rows are kept)."""
    t: dict[str, float] = {}
    rows = {i: run_point(text, file, points[i], t_final, times=t) for i in todo[:2]}
    try:
        shared = all(_shared(_point_raw(text, points[i]), points[i]) for i in todo)
    except Exception:  # a point whose TOML does not apply: its own row says so
        shared = False
    n = len(todo) - len(rows)
    if shared:  # a build per key and thread (the rollout's copies), the runs on the threads
        threads = os.cpu_count() or 1
        keys = len({group_key(points[i]) for i in todo})
        seconds = keys * threads * t["build"] + n * (t["run"] / threads + t["summary"])
    else:
        threads, seconds = 1, n * sum(t.values())
    return (threads if seconds <= LOCAL_SECONDS else None), rows


def _how(threads: int | None, workers: int | None, scheduler: str | None) -> dict:
    if threads is not None:
        return {"where": "this process", "threads": threads}
    if scheduler:
        return {"where": "dask", "scheduler": scheduler}
    return {"where": "dask", "workers": workers or os.cpu_count() or 1}


def _keep(rows, points: list[dict], got: dict[int, dict], done: dict, progress) -> None:
    """Append the rows ``got`` (by id) not yet ``done``, in one write."""
    new = [{"id": i, **points[i], **res} for i, res in sorted(got.items()) if i not in done]
    rows.extend(new)
    for row in new:
        done[row["id"]] = row
    if new and progress is not None:
        progress(len(done), len(points))


def _create(
    out: Path, command, text: str, prov: dict, cols: list[str], flag: str, how: dict
) -> None:
    from vddo.outputs import RunDir, write_text_atomic

    with RunDir(out, flag, "sweep") as rd:
        js = store.sweep_json(command, text, prov, cols, how)
        write_text_atomic(rd.tmp / store.SWEEP_JSON, js)
        # the header is in place from the start: a crash never leaves a results.csv unrecorded
        (rd.tmp / store.RESULTS_CSV).write_bytes(store.header(cols))
        rd.commit()


def _run(client, text, file, points, t_final, todo, done, rows, progress) -> None:
    from dask.distributed import as_completed

    # keys unique to this run: a shared scheduler must not hand back another sweep's results
    tag = uuid.uuid4().hex[:12]
    workers = sum(client.nthreads().values()) or 1
    futs = {
        client.submit(
            run_points,
            text,
            file,
            [points[i] for i in ids],
            t_final,
            key=f"vddo-points-{ids[0]}-{tag}",
            pure=False,
            retries=2,
        ): ids
        for ids in batches(points, todo, workers)
    }
    for fut in as_completed(futs):
        ids = futs[fut]
        try:
            got = fut.result()
        except Exception as e:  # lost past its retries (KilledWorker), or not unpicklable
            got = [{**dict.fromkeys(FIELDS), "verdict": "error", "error": _why(e)}] * len(ids)
        # a task's rows in one write and one fsync (never twice: _keep skips the done)
        _keep(rows, points, dict(zip(ids, got, strict=True)), done, progress)
